"""The model zoo: arms of example-robot-data 6 (armgen's ``[robots]`` extra) that load by name, without a robot file.

Each :class:`ZooEntry` is what a URDF wrapper TOML would hold (:mod:`armgen.derive.mechanics.urdf`): the URDF's path
inside the installed distribution, the base link (the URDF's root: gravity is in its frame), the joints locked
(a gripper's, lumped into the last body at the value given, rad or m), the gravity (m/s², base frame) and the
friction (``"urdf"``: the file's ``<dynamics damping friction>`` as viscous and Coulomb friction). ``joints`` is
the number of movable joints left, stated here so that ``armgen robots`` can list an arm whose package is not
installed (a test checks it against the installed package).

A bare robot name resolves beside the study, then in the current folder, then among the shipped robots
(``robots/*.toml``), and only then here (:func:`armgen.derive.mechanics.locate.locate_robot`): ``ur5`` and ``panda``
load their shipped wrappers, which the zoo's entries of the same name equal. ``zoo:<name>`` names an entry
explicitly; it is also the :attr:`Robot.source` of a zoo robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import metadata

from armgen.derive.errors import InputError, shown

PACKAGE = "example-robot-data"
PREFIX = "zoo:"   # an explicit zoo reference, and the source of a zoo robot
GRAVITY = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class ZooEntry:
    """One arm of the zoo (see the module docstring): ``path`` inside :data:`PACKAGE`, ``base`` link, ``lock``
    {joint: value}, ``gravity`` (m/s², base frame), ``friction``, the ``joints`` left movable and a description."""

    name: str
    path: str
    base: str
    joints: int
    description: str
    lock: dict = field(default_factory=dict)
    gravity: tuple[float, float, float] = GRAVITY
    friction: str = "urdf"

    @property
    def source(self) -> str:
        """The robot's source: ``zoo:<name>`` (a reference that loads this entry)."""
        return PREFIX + self.name

    def wrapper(self) -> dict:
        """The entry as the table of a URDF wrapper TOML (:func:`armgen.derive.mechanics.urdf.wrapper_robot`)."""
        return {"urdf": {"package": PACKAGE, "path": self.path}, "name": self.name,
                "description": self.description, "base": self.base, "gravity": list(self.gravity),
                "lock": dict(self.lock), "friction": self.friction}


_UR = "Universal Robots {0} of example-robot-data (ur_description/urdf/{1}), as in the file"
#: the zoo, by name
ZOO: dict[str, ZooEntry] = {e.name: e for e in (
    ZooEntry("ur3", "ur_description/urdf/ur3_robot.urdf", "world", 6, _UR.format("UR3", "ur3_robot.urdf")),
    ZooEntry("ur5", "ur_description/urdf/ur5_robot.urdf", "world", 6, _UR.format("UR5", "ur5_robot.urdf")),
    ZooEntry("ur10", "ur_description/urdf/ur10_robot.urdf", "world", 6, _UR.format("UR10", "ur10_robot.urdf")),
    ZooEntry("panda", "panda_description/urdf/panda.urdf", "panda_link0", 7,
             "Franka Emika Panda of example-robot-data (panda_description/urdf/panda.urdf), fingers locked at 0",
             lock={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
    ZooEntry("xarm7", "xarm_description/urdf/xarm7.urdf", "world", 7,
             "UFACTORY xArm7 of example-robot-data (xarm_description/urdf/xarm7.urdf), as in the file"),
    ZooEntry("kinova", "kinova_description/robots/kinova.urdf", "base", 6,
             "Kinova Jaco 2 j2s6s200 of example-robot-data (kinova_description/robots/kinova.urdf); its fingers "
             "are fixed joints in the file, lumped into body 6"),
    ZooEntry("so100", "so_arm_description/urdf/so100.urdf", "base", 5,
             "SO-ARM100 of example-robot-data (so_arm_description/urdf/so100.urdf), gripper locked at 0",
             lock={"gripper": 0.0}),
    ZooEntry("so101", "so_arm_description/urdf/so101.urdf", "base_link", 5,
             "SO-101 of example-robot-data (so_arm_description/urdf/so101.urdf), gripper locked at 0",
             lock={"gripper": 0.0}),
    ZooEntry("z1", "z1_description/urdf/z1.urdf", "world", 6,
             "Unitree Z1 of example-robot-data (z1_description/urdf/z1.urdf), jointGripper locked at 0",
             lock={"jointGripper": 0.0}),
    ZooEntry("finger_edu", "finger_edu_description/robots/finger_edu.urdf", "base_link", 3,
             "TriFinger's finger (FingerEdu) of example-robot-data (finger_edu_description/robots/finger_edu.urdf)"),
)}


def zoo_entry(ref) -> ZooEntry | None:
    """The entry a reference names: a bare zoo name (``"xarm7"``) or ``"zoo:xarm7"``; None when it names none.
    ``"zoo:<unknown>"`` raises :class:`InputError` listing the names."""
    text = str(ref)
    if text.startswith(PREFIX):
        name = text[len(PREFIX):]
        if name not in ZOO:
            raise InputError(f"no zoo robot {shown(name)}; the zoo holds {', '.join(ZOO)}", file=text)
        return ZOO[name]
    return ZOO.get(text)


def package_version() -> str | None:
    """The installed version of :data:`PACKAGE` (None when it is not installed)."""
    try:
        return metadata.version(PACKAGE)
    except metadata.PackageNotFoundError:
        return None


def installed(entry: ZooEntry) -> bool:
    """Whether the entry's URDF is in the installed :data:`PACKAGE`."""
    if package_version() is None:
        return False
    files = metadata.distribution(PACKAGE).files or []
    rel = entry.path.strip("/")
    return any(str(f) == rel or str(f).endswith("/" + rel) for f in files)


def where(entry: ZooEntry) -> str:
    """Where the entry's URDF comes from, in words: ``example-robot-data 6.0.0: <path>``."""
    version = package_version()
    return f"{PACKAGE} {version or '(not installed)'}: {entry.path}"


@dataclass(frozen=True)
class Listed:
    """One robot that loads by name (``armgen robots``): its ``name``, ``joints``, ``source`` (the shipped file, or
    the zoo's package and path), ``installed`` (whether it loads here: a zoo arm needs :data:`PACKAGE`, as do the
    shipped wrappers of its URDFs) and ``kind`` (``"shipped"`` or ``"zoo"``). A zoo entry whose name a shipped robot
    also has is listed with ``shadowed`` True: the name loads the shipped file (``zoo:<name>`` the entry)."""

    name: str
    joints: int | None
    source: str
    installed: bool
    kind: str
    shadowed: bool = False


def listing() -> list[Listed]:
    """Every shipped robot (``robots/*.toml``, loaded to count its joints) and every zoo entry, by kind then name."""
    from importlib import resources

    from armgen.derive.mechanics.robot import load_robot
    out = []
    folder = resources.files("armgen.robots")
    shipped = sorted(f.name[:-5] for f in folder.iterdir() if f.name.endswith(".toml"))
    for name in shipped:
        path = str(folder / f"{name}.toml")
        try:
            robot = load_robot(path)
        except InputError:   # a wrapper of a URDF whose package is not installed
            out.append(Listed(name, None, path, False, "shipped"))
            continue
        out.append(Listed(name, robot.n, path, True, "shipped"))
    for entry in ZOO.values():
        out.append(Listed(entry.name, entry.joints, where(entry), installed(entry), "zoo", entry.name in shipped))
    return out
