"""The ``armgen`` command line. Exit codes: 0 success, 2 bad input, 1 failure (Ctrl-C and SIGTERM included).

Each subcommand lives in its own module here (``cmd_<command>.py``, importing nothing of armgen's but the public
API, ``import armgen``) and registers itself through ``add_parser(subparsers)`` and a ``run(args) -> int``
function; this file only wires them together, maps errors to exit codes,
shows the ``armgen`` logger's records on stderr and turns signals into one line and exit code 1.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys

from armgen.derive import __version__
from armgen.derive.errors import ArmgenError, InputError, shown
from armgen.derive.files import parse_integer, parse_number

#: the commands that write figures (their painter's child is started before the arguments are parsed)
DRAWING_COMMANDS = ("simulate", "table1")
# subcommand name -> module (in armgen.runtime.cli) holding add_parser() and run()
COMMANDS = {
    "check": "cmd_check",
    "generate": "cmd_generate",
    "simulate": "cmd_simulate",
    "table1": "cmd_table1",
    "export": "cmd_export",
    "sweep": "cmd_sweep",
    "robots": "cmd_robots",
    "identify": "cmd_identify",
    "excite": "cmd_excite",
}


# the Python API's argument names, as the command line spells them (an API InputError names the argument)
_OPTIONS = {"horizon": "--horizon", "out": "--out", "json": "--json", "jobs": "--jobs", "scheme": "--scheme",
            "study": "--study", "timeout": "--timeout", "workers": "--workers", "scheduler": "--scheduler",
            "controller": "--controller", "precision": "--precision", "sample_time": "--sample-time",
            "verify_horizon": "--verify-horizon", "plant_integrator": "--plant-integrator",
            "target": "--target", "fmi": "--fmi", "robot": "ROBOT",
            "name_or_path": "FILE", "data": "--data", "validate": "--validate", "cutoff": "--cutoff", "payload": "--payload",
            "torque": "--torque",
            "period": "--period", "harmonics": "--harmonics", "max_acceleration": "--max-acceleration",
            "max_velocity": "--max-velocity", "margin": "--margin", "seed": "--seed"}


def _as_option(exc: InputError) -> InputError:
    """``exc`` naming the command-line option where it names an API argument (``horizon`` → ``--horizon``)."""
    if exc.field in _OPTIONS and exc.file is None:
        return InputError(exc.reason, file=exc.file, where=exc.where, field=_OPTIONS[exc.field])
    return exc


def add_run_options(p) -> None:
    """Options of the commands that run a study's schemes (simulate, table1)."""
    p.add_argument("--study", default="paper",
                   help="study TOML file, or the name of a shipped study (default: paper, the paper's study)")
    p.add_argument("--horizon", type=float, metavar="SECONDS",
                   help="simulated time in s (default: the study's, 20 periods = 40 pi s for the paper); "
                        "the evaluation window is then the last period")
    p.add_argument("--out", default="armgen-out", metavar="DIR",
                   help="folder for CSV and PNG files (default: armgen-out); a run that fails writes "
                        "<scheme>.partial.csv/.png there and never replaces a good <scheme>.csv")
    p.add_argument("--interpreted", action="store_true",
                   help="integrate the in-memory CasADi functions instead of the compiled generated C")
    p.add_argument("--strict", action="store_true", help="treat robot-file warnings as errors")
    p.add_argument("--quiet", action="store_true", help="no progress or notices on stderr (warnings still)")


def add_sampling_options(p) -> None:
    """The sampled-run options (each overrides the study's [sampling] table; without either, continuous)."""
    import armgen
    g = p.add_argument_group("sampled-data runs (default: the study's [sampling] table, else continuous)")
    g.add_argument("--sample-time", type=float, metavar="H",
                   help="run the exported discrete law every H seconds (zero-order hold) on the continuous plant; "
                        "H must divide the output step dt and be at most a tenth of the trajectory period")
    g.add_argument("--continuous", action="store_true", help="continuous-time controller, even if the study samples")
    g.add_argument("--precision", choices=armgen.PRECISIONS,
                   help="scalar type of the sampled controller; float runs the exported C's float build")
    g.add_argument("--plant-integrator", choices=armgen.PLANT_INTEGRATORS,
                   help="how the plant crosses a sample: radau (compiled fixed-step Radau IIA, default) or cvodes "
                        "(CVODES at the study's tolerances restarted every sample, the reference)")


#: option groups a command module asks for with ``OPTIONS = (...)``
SHARED_OPTIONS = {"run": add_run_options, "sampling": add_sampling_options}


def number(text: str) -> float:
    """An option's number (declared ``type=float``), read by :func:`armgen.derive.files.parse_number`: ASCII
    digits, no ``_``, ``inf`` or ``nan`` (its range is the API's to check)."""
    try:
        return parse_number(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a plain decimal number (ASCII digits, e.g. 0.25 or 1e-3; got "
                                         f"{shown(text)})") from None


def integer(text: str) -> int:
    """An option's whole number (declared ``type=int``): ASCII digits and an optional sign."""
    try:
        return parse_integer(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number in ASCII digits (got {shown(text)})") from None


def _plain_numbers(parser: argparse.ArgumentParser) -> None:
    """Options declared ``type=float`` / ``type=int`` read by :func:`number` / :func:`integer` (Python's float()
    and int() take ``1_0``, other scripts' digits, ``inf`` and ``nan``)."""
    for action in parser._actions:
        if action.type is float:
            action.type = number
        elif action.type is int:
            action.type = integer


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``armgen`` with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="armgen",
        description="Symbolic derivation and code generation for robust control of robot manipulators "
                    "(Chen et al.: computed torque + adaptive fuzzy + nonlinear H-infinity compensation).",
        epilog="Exit codes: 0 success, 2 bad input, 1 failure. 'armgen COMMAND --help' explains each command.")
    parser.add_argument("--version", action="version", version=f"armgen {__version__}",
                        help="print armgen's version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module in COMMANDS.items():
        mod = importlib.import_module(f"armgen.runtime.cli.{module}")
        p = mod.add_parser(sub)
        for group in getattr(mod, "OPTIONS", ()):
            SHARED_OPTIONS[group](p)
        _plain_numbers(p)
        p.set_defaults(_run=mod.run)
    return parser


class _StderrHandler(logging.Handler):
    """``armgen: warning: …`` on the stderr of the moment (tests swap sys.stderr)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            level = "" if record.levelno < logging.WARNING else f"{record.levelname.lower()}: "
            print(f"armgen: {level}{record.getMessage()}", file=sys.stderr, flush=True)
        except Exception:  # noqa: BLE001 - logging must never fail a run
            self.handleError(record)


@contextlib.contextmanager
def _armgen_logs_on_stderr():
    """Show the ``armgen`` logger's records (INFO and above) on stderr while the command runs."""
    log = logging.getLogger("armgen")
    handler, level = _StderrHandler(), log.level
    log.addHandler(handler)
    if log.getEffectiveLevel() > logging.INFO:
        log.setLevel(logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)


_interrupted = False  # set by main(): the run ended on a signal


def main(argv: list[str] | None = None) -> int:
    """Run ``armgen`` with ``argv`` and return the exit code (the console script: :func:`entry`).

    Ctrl-C (anywhere, argument parsing and imports included), SIGTERM and SIGHUP print one line and give
    exit code 1, after every cleanup has run (temporary files removed, a running compiler killed)."""
    global _interrupted
    from armgen.runtime import interrupts
    _interrupted = False
    from armgen.runtime import figure_process
    use, figure_process.USE = figure_process.USE, True  # the runs' figures drawn by a child process
    defer, figure_process.DEFER = figure_process.DEFER, True  # ... and waited for once the results are printed
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] and argv[0] in DRAWING_COMMANDS and not {"-h", "--help"} & set(argv):
        figure_process.prestart()  # its matplotlib imports overlap this process's imports, loading and integration
    try:
        with interrupts.converting(), _armgen_logs_on_stderr():
            args = build_parser().parse_args(argv)
            try:
                code = int(args._run(args) or 0)
            except KeyboardInterrupt:
                figure_process.abandon_pending()
                raise
            except BaseException:
                figure_process.finish()  # the figures of the runs that ended: a failure loses no result
                raise
            figure_process.finish()  # the results are printed: now wait for the figures
            return code
    except InputError as exc:
        print(f"armgen: error: {_as_option(exc)}", file=sys.stderr)
        return 2
    except ArmgenError as exc:
        print(f"armgen: failed: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0
    except OSError as exc:  # the file system failed under a command (disk full, I/O error): one line, not a traceback
        print(f"armgen: failed: {exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else ""),
              file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        _interrupted = True
        print(f"armgen: {'terminated' if isinstance(exc, interrupts.Terminated) else 'interrupted'}",
              file=sys.stderr)
        return 1
    finally:
        figure_process.abandon_pending()  # only when waiting for the figures was interrupted
        figure_process.discard()
        figure_process.USE, figure_process.DEFER = use, defer


def entry() -> None:
    """The ``armgen`` console script: :func:`main`, then exit. Ctrl-C is ignored from then on (a late one
    cannot print a traceback from interpreter shutdown); after an interrupt the process exits at once
    (``os._exit`` after flushing), without waiting for a thread still finishing a CVODES run."""
    global _interrupted
    try:
        code = main()
    except KeyboardInterrupt:  # a Ctrl-C that arrived between main's handler and here
        print("armgen: interrupted", file=sys.stderr)
        code, _interrupted = 1, True
    from armgen.runtime import interrupts
    interrupts.ignore(signal.SIGINT)
    if _interrupted:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)
    sys.exit(code)

