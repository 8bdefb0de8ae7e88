"""Finding a robot from a reference: a study's ``plant``/``model``, ``armgen check``/``generate``'s argument, or
``armgen.load_robot``'s name. A reference is a path (absolute, or relative to the study's folder or the current
folder; a TOML robot file, or a URDF by its suffix ``.urdf``), a bare name looked for beside the study, in the
current folder, among the shipped robots (``robots/<name>.toml``: :func:`shipped_robot_path`) and last in the model
zoo (:mod:`armgen.derive.mechanics.zoo`), or ``zoo:<name>``. :func:`locate_robot` says where it led
(:class:`Located`) without reading the robot; :func:`armgen.derive.mechanics.robot.load_located` then loads it.
A study file is never the answer for a bare name, so a study and a robot may share one.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from armgen.derive.errors import InputError, shown, shown_path
from armgen.derive.files import check_not_special, is_file, is_study_file
from armgen.derive.mechanics.zoo import PREFIX, where, zoo_entry


def shipped_robot_path(name: str) -> Path:
    """Path of a robot file shipped with armgen (``robots/<name>.toml``)."""
    return Path(str(resources.files("armgen.robots") / f"{name}.toml"))


@dataclass(frozen=True)
class Located:
    """Where a robot reference led (:func:`locate_robot`): a robot file ``path`` (TOML or URDF) or a zoo ``entry``
    (:mod:`armgen.derive.mechanics.zoo`), and ``how``: ``"path"``, ``"beside the study"``, ``"current folder"``,
    ``"shipped"`` or ``"zoo"``."""

    path: Path | None
    how: str
    entry: object = None   # a ZooEntry when how == "zoo"

    def text(self, ref) -> str:
        """Which it took, in words (for ``armgen check``); "" for a path, which names its file itself."""
        if self.how == "path":
            return ""
        if self.how == "zoo":
            return f"{shown(str(ref))}: the zoo's entry {self.entry.name} ({where(self.entry)})"
        what = {"beside the study": "the robot file beside the study",
                "current folder": "the robot file in the current folder", "shipped": "the shipped robot"}[self.how]
        return f"{shown(str(ref))}: {what} {shown_path(self.path)}"


def locate_robot(ref: str | Path, base: Path | None = None, exclude: Path | None = None) -> Located:
    """Find a robot: a path (absolute, or relative to ``base``/cwd; a TOML, or a URDF by its suffix ``.urdf``), or a
    bare name, looked for beside the study (``base``: ``<name>``, ``<name>.toml``), then in the current folder
    (``<name>``, ``<name>.toml``), then among the shipped robots, then in the zoo; ``zoo:<name>`` names a zoo entry.
    ``exclude`` is never the answer (a study resolving its robots passes itself), nor is a study file found for a
    bare name: ``studies/ur5_1khz.toml`` naming the robot ``ur5`` finds ``robots/ur5.toml``, not the study
    ``studies/ur5.toml`` beside it."""
    text = str(ref)
    if text.startswith(PREFIX):
        return Located(None, "zoo", zoo_entry(text))
    p = Path(ref)
    bare = p.suffix not in (".toml", ".urdf")
    name = bare and "/" not in text
    candidates = []
    if base is not None and not p.is_absolute():
        candidates.append((base / p, "beside the study"))
        if bare:
            candidates.append((base / f"{ref}.toml", "beside the study"))
    candidates.append((p, "current folder" if name else "path"))
    if name:
        candidates.append((Path(f"{ref}.toml"), "current folder"))
        candidates.append((shipped_robot_path(text), "shipped"))
    for c, how in candidates:
        check_not_special(c, "robot file")
        if is_file(c) and not (exclude is not None and _same_file(c, exclude)) and not (bare and is_study_file(c)):
            return Located(c, how)
    entry = zoo_entry(text) if name else None
    if entry is not None:
        return Located(None, "zoo", entry)
    zoo = " or the zoo's names (armgen robots)" if name else ""
    raise InputError(f"robot file not found (looked for {', '.join(shown_path(c) for c, _ in candidates)}{zoo})",
                     file=str(ref))


def resolve_robot(ref: str | Path, base: Path | None = None, exclude: Path | None = None) -> Path | str:
    """The robot file :func:`locate_robot` finds (a :class:`Path`), or ``zoo:<name>`` for a zoo robot: either loads
    with :func:`armgen.derive.mechanics.robot.load_robot`."""
    found = locate_robot(ref, base, exclude)
    return found.entry.source if found.how == "zoo" else found.path


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except (OSError, ValueError):
        return False
