"""Loader of the CasADi functions that armgen 0.1.0 generated into this folder (paper).

Generated file: do not edit. Importing this module checks every file of the folder against
``manifest.json`` (sha256) and raises :class:`FolderMismatch` naming the first one that differs, as
``armgen`` does: an edited or half-updated folder is never loaded. :func:`load` also refuses a library built
from other sources (after the folder was regenerated: run ``make`` again).
Build the shared library first, in this folder::

    make                       # or: cmake -S . -B build && cmake --build build

then, from Python::

    import importlib.util, pathlib
    spec = importlib.util.spec_from_file_location("paper_loader", "path/to/this/folder/paper_loader.py")
    mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)
    functions = mod.load()     # dict: name -> casadi.Function (casadi.external)

Functions in the library (inputs -> outputs, shapes rows x cols; units as documented by armgen:
rad, rad/s, rad/s^2, N m, s):

- ``two_link_paper_mass(q[2x1]) -> D[2x2]``
- ``two_link_paper_coriolis(q[2x1], dq[2x1]) -> C[2x2]``
- ``two_link_paper_gravity(q[2x1]) -> G[2x1]``
- ``two_link_paper_friction(dq[2x1]) -> F[2x1]``
- ``two_link_paper_idyn(q[2x1], dq[2x1], ddq[2x1]) -> tau[2x1]``
- ``two_link_paper_fdyn(q[2x1], dq[2x1], tau[2x1]) -> ddq[2x1]``
- ``two_link_paper_mass_p(q[2x1], p[10x1]) -> D[2x2]``
- ``two_link_paper_coriolis_p(q[2x1], dq[2x1], p[10x1]) -> C[2x2]``
- ``two_link_paper_gravity_p(q[2x1], p[10x1]) -> G[2x1]``
- ``two_link_paper_friction_p(dq[2x1], p[10x1]) -> F[2x1]``
- ``two_link_paper_idyn_p(q[2x1], dq[2x1], ddq[2x1], p[10x1]) -> tau[2x1]``
- ``two_link_paper_fdyn_p(q[2x1], dq[2x1], tau[2x1], p[10x1]) -> ddq[2x1]``
- ``two_link_paper_nominal_mass(q[2x1]) -> D[2x2]``
- ``two_link_paper_nominal_coriolis(q[2x1], dq[2x1]) -> C[2x2]``
- ``two_link_paper_nominal_gravity(q[2x1]) -> G[2x1]``
- ``two_link_paper_nominal_friction(dq[2x1]) -> F[2x1]``
- ``two_link_paper_nominal_idyn(q[2x1], dq[2x1], ddq[2x1]) -> tau[2x1]``
- ``two_link_paper_nominal_fdyn(q[2x1], dq[2x1], tau[2x1]) -> ddq[2x1]``
- ``two_link_paper_nominal_mass_p(q[2x1], p[4x1]) -> D[2x2]``
- ``two_link_paper_nominal_coriolis_p(q[2x1], dq[2x1], p[4x1]) -> C[2x2]``
- ``two_link_paper_nominal_gravity_p(q[2x1], p[4x1]) -> G[2x1]``
- ``two_link_paper_nominal_friction_p(dq[2x1], p[4x1]) -> F[2x1]``
- ``two_link_paper_nominal_idyn_p(q[2x1], dq[2x1], ddq[2x1], p[4x1]) -> tau[2x1]``
- ``two_link_paper_nominal_fdyn_p(q[2x1], dq[2x1], tau[2x1], p[4x1]) -> ddq[2x1]``
- ``two_link_paper_nominal_c5def883_mass_p(q[2x1], p[4x1]) -> D[2x2]``
- ``two_link_paper_nominal_c5def883_idyn_p(q[2x1], dq[2x1], ddq[2x1], p[4x1]) -> tau[2x1]``
- ``two_link_paper_nominal_c5def883_friction_p(dq[2x1], p[4x1]) -> F[2x1]``
- ``two_link_paper_nominal_c5def883_friction_ddq_p(dq[2x1], p[4x1]) -> dF_ddq[2x2]``
- ``two_link_paper_nominal_c5def883_idyn_d0_p(q[2x1], dq[2x1], ddq[2x1], p[4x1]) -> dtau_dz0_4[2x4]``
- ``two_link_paper_64d65b7e_mass_p(q[2x1], p[10x1]) -> D[2x2]``
- ``two_link_paper_64d65b7e_idyn_p(q[2x1], dq[2x1], ddq[2x1], p[10x1]) -> tau[2x1]``
- ``two_link_paper_64d65b7e_friction_p(dq[2x1], p[10x1]) -> F[2x1]``
- ``two_link_paper_64d65b7e_friction_ddq_p(dq[2x1], p[10x1]) -> dF_ddq[2x2]``
- ``two_link_paper_64d65b7e_idyn_d0_p(q[2x1], dq[2x1], ddq[2x1], p[10x1]) -> dtau_dz0_4[2x4]``
- ``paper_nominal_rhs(t[1x1], x[4x1], p[658x1]) -> ode[4x1]``
- ``jac_paper_nominal_rhs(t[1x1], x[4x1], p[658x1], out_ode[4x1]) -> jac_ode_t[4x1], jac_ode_x[4x4], jac_ode_p[4x658]``
- ``paper_nominal_jac(t[1x1], x[4x1], p[658x1]) -> jac_ode_x[4x4]``
- ``paper_nominal_out(t[1x1], x[4x1], p[658x1]) -> tau[2x1], q_d[2x1], dq_d[2x1], u[2x1]``
- ``paper_uncompensated_rhs(t[1x1], x[4x1], p[664x1]) -> ode[4x1]``
- ``jac_paper_uncompensated_rhs(t[1x1], x[4x1], p[664x1], out_ode[4x1]) -> jac_ode_t[4x1], jac_ode_x[4x4], jac_ode_p[4x664]``
- ``paper_uncompensated_jac(t[1x1], x[4x1], p[664x1]) -> jac_ode_x[4x4]``
- ``paper_uncompensated_out(t[1x1], x[4x1], p[664x1]) -> tau[2x1], q_d[2x1], dq_d[2x1], u[2x1]``
- ``paper_fuzzy_rhs(t[1x1], x[629x1], p[664x1]) -> ode[629x1]``
- ``jac_paper_fuzzy_rhs(t[1x1], x[629x1], p[664x1], out_ode[629x1]) -> jac_ode_t[629x1], jac_ode_x[629x629], jac_ode_p[629x664]``
- ``paper_fuzzy_jac(t[1x1], x[629x1], p[664x1]) -> jac_ode_x[629x629]``
- ``paper_fuzzy_out(t[1x1], x[629x1], p[664x1]) -> tau[2x1], q_d[2x1], dq_d[2x1], u[2x1]``
- ``paper_fbc_rhs(t[1x1], x[629x1], p[664x1]) -> ode[629x1]``
- ``jac_paper_fbc_rhs(t[1x1], x[629x1], p[664x1], out_ode[629x1]) -> jac_ode_t[629x1], jac_ode_x[629x629], jac_ode_p[629x664]``
- ``paper_fbc_jac(t[1x1], x[629x1], p[664x1]) -> jac_ode_x[629x629]``
- ``paper_fbc_out(t[1x1], x[629x1], p[664x1]) -> tau[2x1], q_d[2x1], dq_d[2x1], u[2x1]``
- ``paper_ffc_rhs(t[1x1], x[629x1], p[664x1]) -> ode[629x1]``
- ``jac_paper_ffc_rhs(t[1x1], x[629x1], p[664x1], out_ode[629x1]) -> jac_ode_t[629x1], jac_ode_x[629x629], jac_ode_p[629x664]``
- ``paper_ffc_jac(t[1x1], x[629x1], p[664x1]) -> jac_ode_x[629x629]``
- ``paper_ffc_out(t[1x1], x[629x1], p[664x1]) -> tau[2x1], q_d[2x1], dq_d[2x1], u[2x1]``
- ``paper_ctc_ctrl(q[2x1], dq[2x1], q_d[2x1], dq_d[2x1], ddq_d[2x1], theta[0x1], pc[653x1]) -> tau[2x1], dtheta[0x1]``
- ``paper_fuzzy_ctrl(q[2x1], dq[2x1], q_d[2x1], dq_d[2x1], ddq_d[2x1], theta[625x1], pc[653x1]) -> tau[2x1], dtheta[625x1]``
- ``paper_fbc_ctrl(q[2x1], dq[2x1], q_d[2x1], dq_d[2x1], ddq_d[2x1], theta[625x1], pc[653x1]) -> tau[2x1], dtheta[625x1]``
- ``paper_ffc_ctrl(q[2x1], dq[2x1], q_d[2x1], dq_d[2x1], ddq_d[2x1], theta[625x1], pc[653x1]) -> tau[2x1], dtheta[625x1]``
"""

import ctypes
import hashlib
import json
import os
from pathlib import Path
import stat
import sys

import casadi

NAME = 'paper'
FUNCTIONS = (
    'two_link_paper_mass',
    'two_link_paper_coriolis',
    'two_link_paper_gravity',
    'two_link_paper_friction',
    'two_link_paper_idyn',
    'two_link_paper_fdyn',
    'two_link_paper_mass_p',
    'two_link_paper_coriolis_p',
    'two_link_paper_gravity_p',
    'two_link_paper_friction_p',
    'two_link_paper_idyn_p',
    'two_link_paper_fdyn_p',
    'two_link_paper_nominal_mass',
    'two_link_paper_nominal_coriolis',
    'two_link_paper_nominal_gravity',
    'two_link_paper_nominal_friction',
    'two_link_paper_nominal_idyn',
    'two_link_paper_nominal_fdyn',
    'two_link_paper_nominal_mass_p',
    'two_link_paper_nominal_coriolis_p',
    'two_link_paper_nominal_gravity_p',
    'two_link_paper_nominal_friction_p',
    'two_link_paper_nominal_idyn_p',
    'two_link_paper_nominal_fdyn_p',
    'two_link_paper_nominal_c5def883_mass_p',
    'two_link_paper_nominal_c5def883_idyn_p',
    'two_link_paper_nominal_c5def883_friction_p',
    'two_link_paper_nominal_c5def883_friction_ddq_p',
    'two_link_paper_nominal_c5def883_idyn_d0_p',
    'two_link_paper_64d65b7e_mass_p',
    'two_link_paper_64d65b7e_idyn_p',
    'two_link_paper_64d65b7e_friction_p',
    'two_link_paper_64d65b7e_friction_ddq_p',
    'two_link_paper_64d65b7e_idyn_d0_p',
    'paper_nominal_rhs',
    'jac_paper_nominal_rhs',
    'paper_nominal_jac',
    'paper_nominal_out',
    'paper_uncompensated_rhs',
    'jac_paper_uncompensated_rhs',
    'paper_uncompensated_jac',
    'paper_uncompensated_out',
    'paper_fuzzy_rhs',
    'jac_paper_fuzzy_rhs',
    'paper_fuzzy_jac',
    'paper_fuzzy_out',
    'paper_fbc_rhs',
    'jac_paper_fbc_rhs',
    'paper_fbc_jac',
    'paper_fbc_out',
    'paper_ffc_rhs',
    'jac_paper_ffc_rhs',
    'paper_ffc_jac',
    'paper_ffc_out',
    'paper_ctc_ctrl',
    'paper_fuzzy_ctrl',
    'paper_fbc_ctrl',
    'paper_ffc_ctrl',
)
_HERE = Path(__file__).resolve().parent


class FolderMismatch(RuntimeError):
    """A file of this folder does not match manifest.json (edited, corrupt, missing or half-updated)."""


def _read(path: Path, limit: int = 1 << 30) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, opened without blocking (a FIFO or a device is
    refused, never read)."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise FolderMismatch(f"{path} is not a regular file; regenerate the folder")
        if st.st_size > limit:
            raise FolderMismatch(f"{path} is {st.st_size} bytes, above {limit}; regenerate the folder")
        chunks = []
        while sum(map(len, chunks)) <= limit:
            block = os.read(fd, 1 << 20)
            if not block:
                break
            chunks.append(block)
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > limit:
        raise FolderMismatch(f"{path} is above {limit} bytes; regenerate the folder")
    return data


def _sha256(path: Path) -> str:
    return hashlib.sha256(_read(path)).hexdigest()


def verify() -> dict:
    """Check this folder against its manifest (as ``armgen`` does); return the manifest.

    Raises :class:`FolderMismatch` when an update of the folder is running or was interrupted
    (``manifest.pending.json``), when the manifest was edited (its ``manifest_sha256``: sha256 of its other
    fields as JSON with sorted keys and no spaces) or when a file's sha256 differs from the manifest's."""
    if (_HERE / "manifest.pending.json").exists():
        raise FolderMismatch(f"{_HERE}: an armgen update of this folder is running or was interrupted "
                             "(manifest.pending.json); rerun armgen generate to finish it")
    try:
        manifest = json.loads(_read(_HERE / "manifest.json", 10 * 1024 * 1024).decode("utf-8"))
        body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
        canonical = json.dumps(body, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
        intact = hashlib.sha256(canonical.encode("utf-8")).hexdigest() == manifest["manifest_sha256"]
        files = dict(manifest["files"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise FolderMismatch(f"{_HERE / 'manifest.json'} is missing or corrupt ({exc}); regenerate the folder") from None
    if not intact:
        raise FolderMismatch(f"{_HERE / 'manifest.json'} was edited (its own checksum does not match); "
                             "regenerate the folder")
    for rel, expected in sorted(files.items()):
        if not isinstance(rel, str) or rel in ("", ".", "..") or "/" in rel or "\\" in rel:
            raise FolderMismatch(f"{_HERE / 'manifest.json'} names a file outside its folder ({rel!r}): not "
                                 "armgen's; regenerate the folder")
        path = _HERE / rel
        try:
            actual = _sha256(path)
        except OSError:
            raise FolderMismatch(f"{path} is missing; regenerate the folder") from None
        if actual != expected:
            raise FolderMismatch(f"{path} was edited or is corrupt (its sha256 differs from manifest.json's); "
                                 "regenerate the folder instead of editing it")
    return manifest


_MANIFEST = verify()
# layout of each parameter vector ``p``: {"names": [...], "values": [...], "computed": [...]}; the values are the
# generator's doubles, "computed" names those solved numerically (P of eq. 21, correctly rounded)
P_LAYOUTS = _MANIFEST["p_layouts"]
# further data from the generator (closed loops: state layout, initial state x0, p layout)
METADATA = _MANIFEST["metadata"]

def library_path() -> Path:
    """Path of the shared library that ``make`` builds next to this file."""
    suffix = ".dylib" if sys.platform == "darwin" else (".dll" if sys.platform == "win32" else ".so")
    return _HERE / f"lib{NAME}{suffix}"


def build_id(library=None):
    """The build id that the library's ``paper_build_id()`` returns (the sha256 of the sources it was built
    from, see manifest.json's ``library.build_id``), or None when it has no such function (OSError when it cannot
    be loaded)."""
    path = Path(library) if library is not None else library_path()
    try:
        fn = getattr(ctypes.CDLL(str(path)), NAME + "_build_id")
    except AttributeError:
        return None
    fn.argtypes, fn.restype = [], ctypes.c_char_p
    return (fn() or b"").decode("ascii", "replace")


def load(library=None) -> dict:
    """Load every function of the library with ``casadi.external``: a dict name -> casadi.Function.

    The folder is checked against its manifest first (:func:`verify`), then the library: one built from other
    sources (an earlier generation of this folder: its build id differs from the manifest's) raises
    :class:`FolderMismatch`, never loaded; run ``make`` again."""
    manifest = verify()
    path = Path(library) if library is not None else library_path()
    if not path.is_file():
        raise FileNotFoundError(f"{path} is not built: run 'make' in {path.parent}")
    expected = manifest["library"]["build_id"]
    try:
        actual = build_id(path)
    except OSError as exc:
        raise FolderMismatch(f"{path.name} cannot be loaded ({exc}): run make in {_HERE}") from None
    if actual != expected:
        if expected.encode("ascii") in _read(path):  # the file is right: this process loaded it before make
            raise FolderMismatch(f"{path.name} was rebuilt, but this Python process still has its earlier build "
                                 "loaded (a library cannot be loaded twice): restart Python")
        raise FolderMismatch(f"{path.name} was built from other sources: run make in {_HERE}")
    return {name: casadi.external(name, str(path)) for name in FUNCTIONS}
