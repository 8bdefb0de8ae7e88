"""Cross-cutting helpers exist once: atomic writes (:mod:`armgen.derive.atomic`), the Jinja2 environment
(:mod:`armgen.derive.codegen.templating`), the CVODES options, signal handlers (:mod:`armgen.runtime.interrupts`)
and the progress line. Each has a behaviour test and a grep of derive/ and runtime/ that fails when a second
copy appears."""

import os
import re
from pathlib import Path

import pytest

from armgen.derive import atomic

ROOT = Path(__file__).resolve().parents[1]


def sources():
    files = sorted((ROOT / "derive").rglob("*.py")) + sorted((ROOT / "runtime").rglob("*.py"))
    assert len(files) > 40   # the subpackages are searched too
    return {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8") for p in files}


def users_of(pattern: str) -> set[str]:
    rx = re.compile(pattern)
    return {rel for rel, text in sources().items() if rx.search(text)}


# ---------------------------------------------------------------------------------------------- atomic writes
class Interrupted(BaseException):
    pass


def half_then_raise(exc):
    def write_all(fd, data):
        os.write(fd, data[: len(data) // 2])
        raise exc
    return write_all


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt(), Interrupted()])
def test_a_write_that_fails_midway_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, exc):
    target = tmp_path / "out.csv"
    target.write_bytes(b"old contents\n")
    monkeypatch.setattr(atomic, "_write_all", half_then_raise(exc))
    with pytest.raises(type(exc)):
        atomic.write_bytes(target, b"new contents, long enough to be cut in half\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    assert target.read_bytes() == b"old contents\n"


def test_a_new_file_that_fails_midway_is_not_created(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "_write_all", half_then_raise(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        atomic.write_text(tmp_path / "new.json", "{}\n")
    assert list(tmp_path.iterdir()) == []


def test_a_failing_fsync_leaves_no_temporary(tmp_path, monkeypatch):
    def fsync(fd):
        raise OSError(5, "Input/output error")
    monkeypatch.setattr(atomic.os, "fsync", fsync)
    with pytest.raises(OSError, match="Input/output"):
        atomic.write_bytes(tmp_path / "x.bin", b"data")
    assert list(tmp_path.iterdir()) == []


def test_atomic_path_renames_on_success_and_removes_on_failure(tmp_path):
    target = tmp_path / "sub" / "t.parquet"
    with atomic.atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(".t.parquet.") and tmp.name.endswith(".tmp")
        assert len(tmp.name) - len(target.name) == atomic.TEMPORARY_OVERHEAD
        tmp.write_bytes(b"first")
    assert target.read_bytes() == b"first"
    with pytest.raises(KeyboardInterrupt):
        with atomic.atomic_path(target) as tmp:
            tmp.write_bytes(b"second, cut short")
            raise KeyboardInterrupt
    assert sorted(p.name for p in target.parent.iterdir()) == ["t.parquet"] and target.read_bytes() == b"first"


def test_atomic_path_without_reserving_leaves_the_name_to_the_writer(tmp_path):
    with atomic.atomic_path(tmp_path / "lib.so", reserve=False) as tmp:
        assert not os.path.lexists(tmp)
        tmp.write_bytes(b"\x7fELF")
    assert (tmp_path / "lib.so").read_bytes() == b"\x7fELF"


def test_the_mode_is_the_requested_one_minus_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic.write_bytes(tmp_path / "cache", b"x", mode=0o644)
        atomic.write_bytes(tmp_path / "result", b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "cache").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "result").stat().st_mode & 0o777 == 0o644


def test_results_still_refuse_to_replace_a_symbolic_link(tmp_path):
    from armgen.derive.errors import InputError
    from armgen.runtime import results
    (tmp_path / "real.json").write_text("mine")
    (tmp_path / "link.json").symlink_to(tmp_path / "real.json")
    with pytest.raises(InputError, match="not a regular file"):
        results.write_text(tmp_path / "link.json", "{}")
    assert (tmp_path / "real.json").read_text() == "mine" and (tmp_path / "link.json").is_symlink()


def test_only_the_atomic_module_renames_files():
    assert users_of(r"\bos\.replace\(|\bos\.rename\(|\.rename\(|mkstemp|NamedTemporaryFile") == {"derive/atomic.py"}


# ---------------------------------------------------------------------------------------------- Jinja2
def test_one_jinja2_environment_renders_every_template():
    from armgen.derive.codegen import templating
    assert users_of(r"jinja2\.Environment\(|\bEnvironment\(") == {"derive/codegen/templating.py"}
    env = templating.environment()
    assert env is templating.environment()
    names = sorted(p.name for p in (ROOT / "templates").glob("*.j2"))
    assert len(names) >= 12
    for name in names:   # every shipped template compiles in it
        env.get_template(name)


def test_the_environment_is_strict_and_trims_block_lines():
    import jinja2
    from armgen.derive.codegen import templating
    from armgen.derive.errors import ArmgenError
    env = templating.environment()
    with pytest.raises(jinja2.UndefinedError):
        env.from_string("{{ missing }}").render()
    assert env.from_string("a\n{% for x in [1, 2] %}\n  {{ x }}<\n{% endfor %}\nb\n").render() == "a\n  1<\n  2<\nb\n"
    assert env.from_string("{{ 0.1 | pyrepr }}").render() == "0.1"
    with pytest.raises(ArmgenError, match="'nope.j2' not found in armgen.templates"):
        templating.render("nope.j2")


# ---------------------------------------------------------------------------------------------- CVODES options
def captured_integrator_options(monkeypatch):
    import casadi as ca
    real, seen = ca.integrator, []

    def integrator(name, plugin, *args):
        seen.append((plugin, args[-1]))
        return real(name, plugin, *args)
    monkeypatch.setattr(ca, "integrator", integrator)
    return seen


def test_every_cvodes_integrator_takes_the_one_options(monkeypatch):
    import casadi as ca
    from dataclasses import replace
    from armgen.derive.study import load_study
    from armgen.runtime import simulate
    from armgen.runtime.sampled.plant_step import CvodesStep
    study = replace(load_study("paper"), rtol=2e-7, atol=3e-9)
    seen = captured_integrator_options(monkeypatch)
    CvodesStep(study, "uncompensated", compiled=False, max_steps=1234)
    x, t, p = ca.MX.sym("x"), ca.MX.sym("t"), ca.MX.sym("p")
    simulate.cvodes_integrator(ca.Function("f", [t, x, p], [-x]), 1, 1, 3, 0.1, 2e-7, 3e-9, 1234)
    assert [plugin for plugin, _ in seen] == ["cvodes", "cvodes"]
    one = simulate.cvodes_options(2e-7, 3e-9, 1234)
    assert one["reltol"] == 2e-7 and one["abstol"] == 3e-9 and one["max_num_steps"] == 1234
    assert one["max_order"] == simulate.MAX_ORDER == 4 and one["regularity_check"] is True
    assert seen[0][1] == one and seen[1][1] == one
    assert simulate.cvodes_options(1e-6, 1e-8, 10, max_order=5)["max_order"] == 5   # a caller's extra wins


def test_the_cvodes_options_are_written_once():
    assert users_of(r'"max_num_steps"|"abstol"|"reltol"') == {"runtime/simulate.py"}


# ---------------------------------------------------------------------------------------------- signal handlers
def test_handlers_are_set_for_the_block_and_put_back(monkeypatch):
    import signal
    from armgen.derive import signals
    seen = []
    mine = lambda signum, frame: seen.append(signum)  # noqa: E731
    before = signal.signal(signal.SIGUSR1, mine)
    try:
        with signals.handlers([signal.SIGUSR1, signal.SIGUSR2], lambda sig, h: signal.SIG_IGN if h is mine else None):
            assert signal.getsignal(signal.SIGUSR1) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGUSR2) is signal.SIG_DFL   # None: left as it was
            signal.raise_signal(signal.SIGUSR1)
        assert signal.getsignal(signal.SIGUSR1) is mine and seen == []
        with pytest.raises(RuntimeError):
            with signals.handlers([signal.SIGUSR1], lambda sig, h: signal.SIG_IGN):
                raise RuntimeError
        assert signal.getsignal(signal.SIGUSR1) is mine
        with signals.handlers([signal.SIGUSR1], lambda sig, h: signal.SIG_IGN, keep_own=True):
            signal.signal(signal.SIGUSR1, signal.SIG_DFL)   # the block's own handler stays
        assert signal.getsignal(signal.SIGUSR1) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGUSR1, before)


def test_held_signals_are_delivered_once_after_the_block():
    import signal
    from armgen.derive import signals
    seen = []
    before = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with signals.held():
            signal.raise_signal(signal.SIGTERM)
            signal.raise_signal(signal.SIGTERM)
            assert seen == []
        assert seen == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, before)


def test_only_the_signals_module_sets_handlers():
    assert users_of(r"\bsignal\.signal\(") == {"derive/signals.py"}


# ---------------------------------------------------------------------------------------------- progress lines
class Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_a_progress_line_is_rewritten_on_a_terminal():
    from armgen.runtime.progress import ProgressLine, reached_line
    s = Stream(tty=True)
    line = ProgressLine(True, s, every=3600)
    line.show("  a: integrating 2.00 s ...")
    line.show("half")                      # a terminal is never throttled
    line.show(reached_line("a", 2, 2, 0.25), always=True, end=True)
    assert s.text == "\r  a: integrating 2.00 s ...\rhalf\r  a: t = 2.00 / 2.00 s (0.25 s)\n"
    line.close()
    assert s.text.endswith("s)\n\n")
    # two decimals under 10 s, one from there: a time that rounds to 10 s reads as the times above it
    shown = [reached_line("a", 2, 2, w).split("s ")[-1] for w in (9.994, 9.996, 12.34)]
    assert shown == ["(9.99 s)", "(10.0 s)", "(12.3 s)"]


def test_a_progress_line_in_a_log_is_throttled_except_the_last():
    from armgen.runtime.progress import ProgressLine
    s = Stream(tty=False)
    line = ProgressLine(True, s, every=3600)
    line.show("1/3")
    line.show("2/3")                       # within the hour: skipped
    line.show("3/3", always=True)
    line.close()                           # nothing to end in a log
    assert s.text == "1/3\n3/3\n"
    off = Stream(tty=True)
    ProgressLine(False, off).show("x", always=True)
    assert off.text == ""


def test_the_sweep_bar_uses_the_one_progress_line():
    from armgen.runtime.sweep.run import Progress
    s = Stream(tty=False)
    bar = Progress(3, enabled=True, stream=s)
    bar.update(1, 0)
    bar.update(1, 1)                       # within 2 s of the last line: skipped in a log
    bar.update(1, 0)                       # the last: always shown
    lines = s.text.splitlines()
    assert len(lines) == 2 and lines[0].startswith("sweep [##########--------------------] 1/3 runs, 0 failed")
    assert lines[1].startswith("sweep [##############################] 3/3 runs, 1 failed")


def test_progress_lines_are_written_once():
    assert users_of(r"\.isatty\(\)") == {"runtime/progress.py"}
    assert users_of(r"t = \{[^}]*\} / \{") == {"runtime/progress.py"}   # the "t = reached / horizon s" line
