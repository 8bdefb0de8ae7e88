"""The ``armgen`` command line. Exit codes: 0 success, 2 bad input, 1 failure.

Each subcommand lives in its own module and registers itself through ``add_parser(subparsers)``
and a ``run(args) -> int`` function; this file only wires them together and maps errors to exit codes.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from armgen.derive.errors import ArmgenError, InputError

# subcommand name -> module (relative to armgen.runtime) holding add_parser() and run()
COMMANDS = {
    "check": "cmd_check",
    "generate": "cmd_generate",
    "simulate": "cmd_simulate",
    "table1": "cmd_table1",
    "export": "cmd_export",
    "sweep": "cmd_sweep",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``armgen`` with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="armgen",
        description="Symbolic derivation and code generation for robust control of robot manipulators "
                    "(Chen et al.: computed torque + adaptive fuzzy + nonlinear H-infinity compensation).",
        epilog="Exit codes: 0 success, 2 bad input, 1 failure. 'armgen COMMAND --help' explains each command.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module in COMMANDS.items():
        mod = importlib.import_module(f"armgen.runtime.{module}")
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``armgen`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"armgen: error: {exc}", file=sys.stderr)
        return 2
    except ArmgenError as exc:
        print(f"armgen: failed: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        print("armgen: interrupted", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
