"""``python -m armgen.runtime.cli``: the ``armgen`` command (the console script's entry point)."""

from armgen.runtime.cli import entry

entry()
