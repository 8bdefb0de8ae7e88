"""Checking what a user gives armgen (``armgen.check`` and ``armgen check``): a robot or study file, or a folder
written by ``armgen generate`` or ``armgen export`` (checked file by file against its manifest)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from armgen.derive.errors import InputError, shown
from armgen.derive.files import is_study_file

if TYPE_CHECKING:  # pragma: no cover
    from armgen.runtime.api.robot_model import Robot
    from armgen.runtime.api.study_model import Study


@dataclass
class CheckedFolder:
    """A generated or exported folder whose every listed file matches its ``manifest.json``."""

    path: Path
    manifest: dict = field(repr=False)

    def describe(self) -> str:
        """One line: how many files match, what generated them."""
        from armgen.derive.codegen.folder import MANIFEST
        m = self.manifest
        return (f"{self.path}: {len(m['files'])} files match {MANIFEST} ({m.get('generator', 'armgen')}, "
                f"{m.get('name', '?')}); other files in the folder are not armgen's and were not checked")


def check(name_or_path: str | Path, *, strict: bool = False) -> "Robot | Study | CheckedFolder":
    """Validate a robot file (TOML or URDF), a study file or a shipped one's name, or verify a generated folder
    (every file against its manifest, and a built ``lib<name>.so`` against the manifest's build id: one built from
    other sources is refused; the library is read, never loaded; an FMU export's archive entry by entry against the
    manifest's sha256, and its modelDescription.xml parsed).

    Returns the loaded :class:`armgen.Robot` or :class:`armgen.Study`, or a :class:`CheckedFolder`; each has
    ``describe()``. Raises :class:`InputError` naming the file, the place and the field (for a folder: the first
    file that does not match its manifest). ``strict`` makes doubts about physical plausibility errors.
    """
    if not isinstance(name_or_path, (str, Path)):
        raise InputError(f"must be a file, folder or shipped name (got {shown(name_or_path)})", field="name_or_path")
    path = Path(name_or_path)
    if os.path.isdir(path):  # False, not an OSError, for a name too long
        from armgen.derive.codegen.fmu import verify_fmu
        from armgen.derive.codegen.folder import library_build_problem
        from armgen.derive.codegen.manifest import verify_generated
        manifest = verify_generated(path)
        verify_fmu(path, manifest)   # an FMU export: its archive's entries, and its modelDescription.xml
        stale = library_build_problem(path, manifest)
        if stale is not None:
            raise InputError(f"{stale.name} was built from other sources: run make (its build id is not the "
                             "manifest's library.build_id)", file=str(path))
        return CheckedFolder(path, manifest)
    if is_study_file(path) or _is_shipped_study(name_or_path):
        from armgen.runtime.api.study_model import load_study
        return load_study(path, strict=strict)
    from armgen.runtime.api.robot_model import load_robot
    return load_robot(name_or_path, strict=strict)


def _is_shipped_study(name) -> bool:
    """A name (not a file) of a shipped study that is not also a shipped robot's."""
    from armgen.derive.files import is_file
    from armgen.derive.mechanics.locate import shipped_robot_path
    from armgen.derive.study import shipped_study_path
    text = str(name)
    if "/" in text or text.endswith(".toml") or is_file(Path(text)):
        return False
    return is_file(shipped_study_path(text)) and not is_file(shipped_robot_path(text))
