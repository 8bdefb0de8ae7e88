"""Helpers of the hostile file-system tests: folder snapshots, armgen in a subprocess (also without root's
power to write anywhere), a compiler that hangs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

#: run a command as root without CAP_DAC_OVERRIDE/CAP_DAC_READ_SEARCH: file permissions then apply to it
DROP_DAC = ["setpriv", "--inh-caps=-dac_override,-dac_read_search", "--bounding-set=-dac_override,-dac_read_search"]


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder`` (hidden ones too): file → bytes, folder → "dir", link → "-> target"."""
    out: dict[str, bytes | str] = {}
    for p in sorted(Path(folder).rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = f"-> {os.readlink(p)}"
        elif p.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = p.read_bytes()
    return out


def unprivileged_prefix() -> list[str]:
    """What makes a subprocess subject to file permissions: nothing for a normal user, setpriv for root."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.fail("running as root needs setpriv (util-linux) to test read-only folders; .ci/run installs it")
    return DROP_DAC


def armgen(args, *, cwd, env=None, unprivileged=False, timeout=300, memory_mb=None,
           stdin=None) -> subprocess.CompletedProcess:
    """``armgen ARGS`` through its console entry point in a subprocess (``memory_mb``: its address space limit,
    so that a runaway read fails fast instead of filling the machine's memory; ``stdin``: its standard input)."""
    cmd = [*(unprivileged_prefix() if unprivileged else []), sys.executable, "-c",
           "import sys; from armgen.runtime.cli import entry; sys.argv[0] = 'armgen'; entry()", *args]

    def limit():
        import resource
        size = memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (size, size))

    return subprocess.run(cmd, cwd=cwd, env={**os.environ, **(env or {})}, capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit if memory_mb else None,
                          stdin=stdin if stdin is not None else subprocess.DEVNULL)


def one_line(stderr: str) -> str:
    """The last line of stderr, after checking that there is no traceback."""
    assert "Traceback" not in stderr, stderr
    return stderr.strip().splitlines()[-1]


def hanging_compiler(folder: Path) -> tuple[Path, Path]:
    """A "compiler" that records its pid and a child's, then waits for the child (300 s): (script, pid file)."""
    pids = folder / "compiler.pids"
    cc = folder / "hangcc"
    cc.write_text("#!/bin/sh\nif [ \"$1\" = --version ]; then echo hangcc 1.0; exit 0; fi\n"
                  f"echo $$ >> {pids}\nsleep 300 &\necho $! >> {pids}\nwait\n")
    cc.chmod(0o755)
    return cc, pids


def running(pid: int) -> bool:
    """True if ``pid`` is alive and not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
