"""Code generation: CasADi Functions → a folder of C, build files, a Python loader and a manifest.

A generated folder named ``<name>`` holds:

- ``<name>.c`` (and ``<name>_2.c``, ``<name>_3.c``, … when the C is large), ``<name>.h`` — the functions packed
  into translation units in their order (:func:`pack_units`: each unit at most :data:`UNIT_BYTES` of C; a larger
  function alone), each unit emitted by its own ``casadi.CodeGenerator`` named after its file, so that CasADi's
  internal symbols get the unit's prefix and never clash; ``<name>.h`` declares every function of every unit. The
  units compile separately (``make -j``) into one shared library ``lib<name>.so``; the exported symbols are the
  function names, which must be unique;
- ``<name>_loader.py``, ``Makefile``, ``CMakeLists.txt``, ``README.md`` — rendered from the Jinja2 templates
  of :mod:`armgen.templates` (``*.j2``, read through ``importlib.resources`` so an installed wheel works);
- ``manifest.json`` — sha256 of every input file and every generated file, the armgen/CasADi/SymPy/Jinja2
  versions, the code generator's options, the functions' signatures, the ``p`` layouts, the library's sources,
  build id and the functions of each C file (``library.units``).

The build id (``library.build_id``) is the sha256 of every generated C file and the header
(:func:`_with_build_id`); ``<name>.c`` defines ``<name>_build_id()`` returning it, so a built library says which
sources it came from. The generated loader and :func:`armgen.runtime.compiled.load_folder` call it, ``armgen check``
looks for it in the library's bytes (:func:`library_build_problem`), and each refuses a library built from other
sources.

Generation is deterministic (same inputs and versions → byte-identical files on every CPU: no timestamps, no
absolute paths, sorted keys, full-precision values that are correctly rounded where they are computed, README
"Determinism"). :func:`render_folder` makes the files in memory; :func:`generate` writes them with
:func:`armgen.derive.codegen.outfolder.write_owned`: only armgen's own files, the user's other files in the folder
left alone, atomically (a journal, the manifest last), so a failure midway leaves the previous files.
:func:`armgen.derive.codegen.manifest.verify_generated` detects corrupt, hand-edited or half-updated folders (the
manifest's bytes and checks: :mod:`armgen.derive.codegen.manifest`); the generated loader refuses them too. Two
folders are compared by :mod:`armgen.derive.codegen.drift`.

Units follow the functions being generated (armgen: rad, rad/s, rad/s², N m, s); code generation does
not change them.
"""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import casadi as ca

from armgen.derive import __version__ as ARMGEN_VERSION
from armgen.derive.codegen import outfolder
from armgen.derive.codegen import templating
from armgen.derive.errors import ArmgenError, InputError, shown
from armgen.derive.files import open_regular
from armgen.derive.codegen.manifest import MANIFEST_FORMAT, c_size, dump_json, manifest_bytes, versions
from armgen.derive.codegen.outfolder import MANIFEST, sha256_bytes, sha256_file

#: Options given to ``casadi.CodeGenerator`` (recorded in the manifest).
CODEGEN_OPTIONS: dict = {"with_header": True, "verbose": False, "casadi_real": "double", "casadi_int": "long long int"}
_C_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CLOSING = '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'  # how CasADi ends a C file and its header
#: the most C (bytes) :func:`pack_units` puts into one translation unit
UNIT_BYTES = 250_000


# ---------------------------------------------------------------------------------------------- templates
#: render ``armgen.templates/<template>`` (the one environment: :mod:`armgen.derive.codegen.templating`)
render_template = templating.render


# ---------------------------------------------------------------------------------------------- signatures
def _shape_label(name: str, rows: int, cols: int) -> str:
    return f"{name}[{rows}x{cols}]"


def function_signature(f: ca.Function) -> dict:
    """Name, inputs and outputs (name, rows, cols, nonzeros) of a CasADi Function, as plain data."""
    def io(names, size, nnz):
        return [{"name": n, "rows": size(k)[0], "cols": size(k)[1], "nnz": nnz(k),
                 "label": _shape_label(n, *size(k))} for k, n in enumerate(names)]
    return {"name": f.name(),
            "inputs": io(f.name_in(), f.size_in, f.nnz_in),
            "outputs": io(f.name_out(), f.size_out, f.nnz_out)}


def with_jacobian(f: ca.Function) -> list[ca.Function]:
    """``[f, f.jacobian()]``: CasADi names the Jacobian ``jac_<name>``; ``casadi.external`` finds it in the
    same library, so integrators (CVODES) get exact Jacobians of the compiled function."""
    try:
        return [f, f.jacobian()]
    except RuntimeError as exc:
        raise ArmgenError(f"cannot form the Jacobian of {f.name()}: {_first_line(exc)}") from None


def _first_line(exc: BaseException) -> str:
    lines = [l.strip() for l in str(exc).splitlines() if l.strip()]
    return lines[-1] if lines else type(exc).__name__


# ---------------------------------------------------------------------------------------------- build id
def build_id_symbol(name: str) -> str:
    """The C function of a folder's library that returns its build id: ``<name>_build_id``."""
    return f"{name}_build_id"


def _build_id_line(name: str, build_id: str) -> str:
    return f'const char* {build_id_symbol(name)}(void) {{ return "{build_id}"; }}\n'


def _before_closing(text: str, block: str) -> str:
    """``text`` (CasADi's C or header) with ``block`` inserted before its closing ``extern "C"`` brace, or appended
    when there is none."""
    at = text.rfind(_CLOSING)
    return text[:at] + block + text[at:] if at >= 0 and text.endswith(_CLOSING) else text + block


def _with_build_id(name: str, units: Sequence[tuple[str, bytes]], h: bytes
                   ) -> tuple[list[tuple[str, bytes]], bytes, str]:
    """(C files, header, build id): CasADi's C files (file name → bytes, ``<name>.c`` first) and header with the
    function ``<name>_build_id()`` defined in ``<name>.c`` and declared in the header.

    The build id is the sha256 of every C file, ``<name>.c`` without the one line that defines the function (that
    line returns the id), and of the final header, by name (for each file in order: name NUL bytes NUL): a function
    of the generated sources alone, so byte-identical wherever the sources are."""
    symbol = build_id_symbol(name)
    header = _before_closing(h.decode("utf-8"), f"/* armgen: the build id (sha256) of the sources of lib{name} */\n"
                                                f"const char* {symbol}(void);\n").encode("utf-8")
    others = [rel for rel, _ in units[1:]]
    comment = (f"/* armgen: the build id of this library: sha256 of {name}.c without the next line"
               f"{''.join(f', of {rel}' for rel in others)} and of {name}.h (manifest.json: library.build_id) */\n")
    (main, c), rest = units[0], list(units[1:])
    text = c.decode("utf-8")
    hashed = [(main, _before_closing(text, comment).encode("utf-8")), *rest, (f"{name}.h", header)]
    digest = sha256_bytes(b"".join(rel.encode() + b"\0" + data + b"\0" for rel, data in hashed))
    return ([(main, _before_closing(text, comment + _build_id_line(name, digest)).encode("utf-8")), *rest], header,
            digest)


def library_build_problem(folder: str | os.PathLike, manifest: dict) -> Path | None:
    """The folder's built library (``lib<name>.so`` beside its sources, as ``make`` builds it) when it exists and was
    built from other sources than the manifest's (its bytes do not hold the manifest's build id), else None.

    The library is read, never loaded (checking a folder runs none of its code): the build id is a string
    constant of the C, so a library built from these sources holds it, and one built from others (an older
    generation, other parameters) does not."""
    lib = manifest.get("library", {})
    build_id, name = lib.get("build_id"), manifest.get("name")
    if not (isinstance(build_id, str) and isinstance(name, str) and _valid_name(name)):
        return None  # written before build ids: nothing to compare
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    path = Path(folder) / f"lib{name}{suffix}"
    if not os.path.lexists(path):
        return None  # not built: nothing that could be stale
    needle = build_id.encode("ascii")
    try:
        with open_regular(path, "library") as (fd, _):
            tail = b""
            for block in iter(lambda: os.read(fd, 1 << 20), b""):
                if needle in tail + block:
                    return None
                tail = block[-len(needle):]
    except OSError:
        pass
    return path


# ---------------------------------------------------------------------------------------------- writing
@dataclass
class GeneratedFolder:
    """A generated folder: its path, name, files (relative name → sha256) and manifest."""

    path: Path
    name: str
    files: dict[str, str]
    manifest: dict = field(repr=False)
    overwritten: list[str] = field(default_factory=list)  # the user's files replaced (force)
    removed: list[str] = field(default_factory=list)      # armgen's files of the old set, dropped by the new one

    @property
    def c_sources(self) -> list[Path]:
        """The C files to compile into the folder's shared library."""
        return [self.path / f for f in self.manifest["library"]["sources"]]

    def summary(self) -> str:
        """What was written: the folder, its files, bytes of C, functions (what ``armgen generate`` prints)."""
        lines = [f"generated {self.path}/ ({len(self.files) + 1} files, {c_size(self.path)} bytes of C, "
                 f"{len(self.manifest['functions'])} functions):"]
        lines += [f"  {rel}" for rel in sorted(list(self.files) + [MANIFEST])]
        if self.overwritten:
            lines.append(f"overwrote your files (--force): {', '.join(self.overwritten)}")
        if self.removed:
            lines.append(f"removed armgen's files of the previous set (unchanged since): {', '.join(self.removed)}")
        return "\n".join(lines)


@dataclass
class RenderedFolder:
    """A generated folder in memory: name, files (relative name → bytes), manifest bytes and data."""

    name: str
    files: dict[str, bytes]
    manifest_bytes: bytes
    manifest: dict = field(repr=False)


def _valid_name(name: str) -> bool:
    """A C identifier CasADi accepts: a letter first, then letters, digits and single underscores."""
    return bool(_C_NAME.match(name)) and bool(ca.Function.check_name(name))


def _check_functions(functions: Sequence[ca.Function], name: str) -> None:
    if not _valid_name(name):
        raise InputError(f"generated folder name {shown(name)} is not a valid name (a letter, then letters, digits "
                         "and single underscores)")
    if not functions:
        raise InputError(f"nothing to generate for {shown(name)}: no functions")
    seen = set()
    for f in functions:
        if not isinstance(f, ca.Function):
            raise InputError(f"not a casadi.Function: {shown(f)}")
        n = f.name()
        if not _valid_name(n):
            raise InputError(f"function name {shown(n)} is not a valid C name (a letter, then letters, digits and "
                             "single underscores)")
        if n in seen:
            raise InputError(f"two functions named {shown(n)} in one generated folder: names must be unique")
        if n == build_id_symbol(name):
            raise InputError(f"function name {shown(n)} is the name of the folder's build id function; choose another")
        seen.add(n)


def _normalise_layouts(p_layouts: Mapping | None) -> dict:
    """Plain JSON data of the p layouts: names, values (full double precision: JSON keeps every bit) and the
    names of the ``computed`` entries (values from floating-point linear algebra, see :data:`armgen.derive.codegen.drift.COMPUTED_RTOL`)."""
    out = {}
    for key, lay in sorted((p_layouts or {}).items()):
        names = [str(n) for n in lay.get("names", [])]
        values = [float(v) for v in lay.get("values", [])]
        if values and len(values) != len(names):
            raise InputError(f"p layout {shown(key)}: {len(names)} names but {len(values)} values")
        computed = [str(n) for n in lay.get("computed", [])]
        unknown = sorted(set(computed) - set(names))
        if unknown:
            raise InputError(f"p layout {shown(key)}: computed entries {unknown[:3]} are not among its names")
        out[str(key)] = {"names": names, "values": values, "computed": computed}
    return out


def c_size_of(functions: Sequence[ca.Function]) -> int:
    """Bytes of the C that CasADi's code generator makes of ``functions`` together (the options of every folder)."""
    cg = ca.CodeGenerator("unit.c", {**CODEGEN_OPTIONS, "with_header": False})
    try:
        for f in functions:
            cg.add(f)
        return len(cg.dump().encode("utf-8"))
    except RuntimeError as exc:
        raise ArmgenError(f"CasADi cannot generate C for {functions[-1].name()}: {_first_line(exc)}") from None


def external_calls(f: ca.Function) -> set[str]:
    """Names of the ``casadi.external`` functions that ``f`` calls (at any depth)."""
    return {g.name() for g in f.find_functions() if g.class_name() == "External"}


def pack_units(functions: Sequence[ca.Function], limit: int | None = None) -> list[list[ca.Function]]:
    """The functions in their order, packed greedily into translation units of at most ``limit`` (default
    :data:`UNIT_BYTES`) bytes of C; a function above ``limit`` is a unit alone. A function joins the current unit
    when the unit's C and the function's own C (:func:`c_size_of`) fit together, else when the C of both generated
    together does (CasADi writes a function called by several of a unit's functions, and its helpers, once), and
    never a unit that holds a function it calls as ``casadi.external`` or that calls it so (CasADi refuses to
    generate a function and an external of the same name together: the definition goes into another unit of the
    library). Deterministic: the sizes are those of CasADi's deterministic C."""
    limit = UNIT_BYTES if limit is None else limit
    if len(functions) <= 1:
        return [list(functions)]
    units: list[list[ca.Function]] = []
    size, names, calls = 0, set(), set()
    for f in functions:
        own, called = c_size_of([f]), external_calls(f)
        fits = bool(units) and f.name() not in calls and not called & names
        together = size + own
        if fits and together > limit:
            together = c_size_of([*units[-1], f]) if own <= limit else limit + 1
            fits = together <= limit
        if fits:
            units[-1].append(f)
            size, names, calls = together, names | {f.name()}, calls | called
        else:
            units.append([f])
            size, names, calls = own, {f.name()}, called
    return units


def unit_file(name: str, k: int) -> str:
    """The C file of a folder's ``k``-th translation unit (0-based): ``<name>.c``, then ``<name>_2.c``, …"""
    return f"{name}.c" if k == 0 else f"{name}_{k + 1}.c"


def _generate_units(name: str, units: Sequence[Sequence[ca.Function]]) -> tuple[list[tuple[str, bytes]], bytes]:
    """(C files in unit order, header): each unit by its own ``casadi.CodeGenerator`` named after its file (so its
    internal symbols carry its own prefix); the header is ``<name>.h`` of the first unit followed by the other
    units' headers (each a complete ``extern "C"`` block, without CasADi's leading comment)."""
    files, headers = [], []
    with tempfile.TemporaryDirectory(prefix="armgen-codegen-") as scratch:  # CasADi writes files only
        for k, fns in enumerate(units):
            c_name = unit_file(name, k)
            cg = ca.CodeGenerator(c_name, dict(CODEGEN_OPTIONS))
            try:
                for f in fns:
                    cg.add(f)
                cg.generate(scratch + os.sep)
            except RuntimeError as exc:
                raise ArmgenError(f"CasADi cannot generate C for {name}: {_first_line(exc)}") from None
            files.append((c_name, (Path(scratch) / c_name).read_bytes()))
            h = (Path(scratch) / (c_name[:-2] + ".h")).read_bytes()
            if k:
                at = h.find(b"*/\n")
                body = h[at + 3:] if h.startswith(b"/*") and at >= 0 else h
                h = f"\n/* declarations of {c_name} */\n".encode() + body
            headers.append(h)
    return files, b"".join(headers)


def render_folder(functions: Sequence[ca.Function], *, name: str,
                  inputs: Mapping[str, str | os.PathLike | bytes] | None = None,
                  p_layouts: Mapping[str, Mapping] | None = None, description: str = "",
                  command: str = "", options: Mapping | None = None,
                  metadata: Mapping | None = None) -> RenderedFolder:
    """The files of a generated folder, in memory (nothing is written; see :func:`generate` for the
    arguments): CasADi's C files (:func:`pack_units`) and header, the rendered loader, build files and README, and
    the manifest."""
    _check_functions(functions, name)
    layouts = _normalise_layouts(p_layouts)
    cg_opts = dict(CODEGEN_OPTIONS)
    h_name = f"{name}.h"
    packed = pack_units(functions)
    units, h_bytes = _generate_units(name, packed)
    units, h_bytes, build_id = _with_build_id(name, units, h_bytes)
    c_names = [rel for rel, _ in units]
    unit_functions = {rel: [f.name() for f in fns] for (rel, _), fns in zip(units, packed)}
    files: dict[str, bytes] = {**dict(units), h_name: h_bytes}

    module = f"{name}_loader"
    meta = json.loads(dump_json(dict(metadata or {})))  # plain JSON data, keys sorted
    sigs = [function_signature(f) for f in functions]
    context = dict(name=name, module=module, metadata=meta, armgen_version=ARMGEN_VERSION, functions=sigs,
                   p_layouts=list(layouts.items()), sources=c_names, headers=[h_name],
                   description=description or f"CasADi functions {', '.join(s['name'] for s in sigs)}.",
                   command=command or "(see armgen generate --help)", versions=versions())
    for rel, template in ((f"{module}.py", "loader.py.j2"), ("Makefile", "Makefile.j2"),
                          ("CMakeLists.txt", "CMakeLists.txt.j2"), ("README.md", "README.md.j2")):
        files[rel] = render_template(template, **context).encode("utf-8")

    input_hashes = {}
    for label, src in sorted((inputs or {}).items()):
        if isinstance(src, (bytes, bytearray)):
            input_hashes[label] = sha256_bytes(bytes(src))
        else:
            try:
                input_hashes[label] = sha256_file(src)
            except OSError as exc:
                raise InputError(f"cannot read input file: {exc.strerror}", file=str(src)) from None
    manifest = {
        "format": MANIFEST_FORMAT,
        "name": name,
        "generator": "armgen.derive.codegen",
        "versions": versions(),
        "options": {"codegen": cg_opts, **dict(options or {})},
        "inputs": input_hashes,
        "functions": [{"name": s["name"], "inputs": [i["label"] for i in s["inputs"]],
                       "outputs": [o["label"] for o in s["outputs"]]} for s in sigs],
        "p_layouts": layouts,
        "metadata": meta,
        "library": {"name": f"lib{name}", "sources": c_names, "headers": [h_name],
                    "loader": f"{module}.py", "build_id": build_id, "units": unit_functions},
        "files": {rel: sha256_bytes(data) for rel, data in sorted(files.items())},
    }
    return RenderedFolder(name, files, manifest_bytes(manifest), manifest)


def generate(out: str | os.PathLike, functions: Sequence[ca.Function], *, name: str,
             inputs: Mapping[str, str | os.PathLike | bytes] | None = None,
             p_layouts: Mapping[str, Mapping] | None = None, description: str = "",
             command: str = "", options: Mapping | None = None,
             metadata: Mapping | None = None, force: bool = False) -> GeneratedFolder:
    """Generate the folder ``out`` and return it.

    Arguments:
        out: the folder to write (created if needed; ``.`` works). armgen writes only its own files
            there and leaves every other file alone (:mod:`armgen.derive.codegen.outfolder`): an existing file of
            the new set that armgen did not write, or that changed since (its sha256 differs from the old
            manifest's), is the user's and is refused with :class:`InputError` naming it, unless ``force``.
        functions: the CasADi Functions, packed in their order into translation units (:func:`pack_units`),
            one ``casadi.CodeGenerator`` each, compiled into one library (names must be unique C identifiers).
            Add ``f.jacobian()`` (see :func:`with_jacobian`) for functions an integrator needs.
        name: the folder's C name: ``<name>.c``, ``<name>.h``, ``lib<name>.so``, ``<name>_loader.py``.
        inputs: label → path (or bytes) of every input file (robot and study files); the manifest records
            their sha256 under the label (use relative labels: no absolute paths in generated files).
        p_layouts: key → ``{"names": [...], "values": [...]}``: the layout of each parameter vector ``p``.
        description, command: text for the README (what this is, the command that regenerates it).
        options: further generation options recorded in the manifest (plain JSON data).
        metadata: further plain JSON data for users of the folder (manifest ``metadata`` and the loader's
            ``METADATA``), e.g. the closed loops' state layout and initial state.
        force: overwrite the user's files that are in the way (exactly those; nothing is deleted).

    Raises :class:`InputError` for bad arguments or a bad ``out`` (checked before CasADi runs),
    :class:`ArmgenError` when CasADi fails; on any failure ``out`` keeps its previous files.
    """
    outfolder.check_writable(out, folder_file_names(name) if _valid_name(name) else (), force=force)
    rendered = render_folder(functions, name=name, inputs=inputs, p_layouts=p_layouts, description=description,
                             command=command, options=options, metadata=metadata)
    report = outfolder.write_owned(out, rendered.files, rendered.manifest_bytes, force=force)
    return GeneratedFolder(Path(out), name, dict(rendered.manifest["files"]), rendered.manifest, report.overwritten,
                           report.removed)


def folder_file_names(name: str) -> list[str]:
    """The files :func:`generate` writes for every folder named ``name`` (the manifest included); the further C
    files of a large folder (``<name>_2.c``, …, :func:`unit_file`) are known once it is rendered, and
    :func:`armgen.derive.codegen.outfolder.write_owned` checks them as it writes."""
    return [f"{name}.c", f"{name}.h", f"{name}_loader.py", "Makefile", "CMakeLists.txt", "README.md", MANIFEST]
