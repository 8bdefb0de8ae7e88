"""The export as an FMI co-simulation FMU (``armgen export --target fmu``): the exported controller for the tools
control engineers simulate in (Simulink, OpenModelica, Dymola, Python masters such as fmpy).

The FMU wraps the same C step the export writes (``<prefix>_step`` of ``<prefix>.h``, rendered by
:func:`armgen.derive.codegen.export.render_export` and verified by the runtime before it is packed) with the FMI
2.0 or 3.0 co-simulation interface (``templates/fmu_fmi2.c.j2``, ``fmu_fmi3.c.j2`` around ``fmu_core.c.j2``):

- inputs per joint j (structured names): ``q[j]`` (rad), ``dq[j]`` (rad/s), ``q_d[j]`` (rad), ``dq_d[j]``
  (rad/s), ``ddq_d[j]`` (rad/s²); outputs ``tau[j]`` (N m), with direct feedthrough (ModelStructure: every
  output depends on every input); parameters ``theta0[i]``, the rule weights Θ̂(0) (tunable until the
  initialisation mode ends; none for a controller that does not adapt);
- at a communication point t_k the master sets the inputs, reads τ_k (computed at get time from the inputs and
  Θ̂_k), then ``doStep(t_k, H)`` advances Θ̂_k to Θ̂_{k+1}. H must be the export's sample time (DefaultExperiment
  stepSize, FMI 3.0's fixedInternalStepSize; canHandleVariableCommunicationStepSize is false): another H is an
  error status with a log message; a step the C refuses (its return codes) is Discard with the reason logged.

Archive (:func:`fmu_archive`): ``modelDescription.xml``, ``sources/`` (the export's ``<prefix>.h``, ``<prefix>.c``
and the interface; ``buildDescription.xml`` for 3.0, ``<SourceFiles>`` for 2.0) and the host's binary
``binaries/<platform>/<prefix>.<so|dylib|dll>`` built by the runtime. Entries are sorted, with a fixed timestamp
and permissions, so everything but ``binaries/`` is byte-identical for the same inputs. The folder holds
``<prefix>.fmu``, README.md and manifest.json (the sha256 of every entry under ``fmu``), written like every
export (:func:`armgen.derive.codegen.outfolder.write_owned`); :func:`verify_fmu` checks it for ``armgen check``.
"""

from __future__ import annotations

import hashlib
import io
import platform
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armgen.derive.codegen import templating
from armgen.derive.codegen.outfolder import MANIFEST, sha256_bytes, write_owned
from armgen.derive.errors import InputError, shown

#: the export targets: the C99 folder and the FMU
EXPORT_KINDS = ("c", "fmu")
#: the FMI versions an FMU export writes (``--fmi``), and the default
FMI_VERSIONS = (2, 3)
DEFAULT_FMI = 3
#: every entry of an FMU archive carries this time stamp (the earliest a zip can hold) and these permissions
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
ZIP_MODE = 0o644
#: the FMI standard headers an FMU's sources compile against (the Modelica Association's, 2-Clause BSD), in
#: ``armgen.templates/fmi/``: the FMI version → their file names
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
#: the inputs of the FMU per joint: name, unit, description
INPUTS = (("q", "rad", "measured position"), ("dq", "rad/s", "measured velocity"),
          ("q_d", "rad", "desired position"), ("dq_d", "rad/s", "desired velocity"),
          ("ddq_d", "rad/s2", "desired acceleration"))


def export_kind(target) -> str:
    """``target`` if it is an export target ("c" or "fmu"), else an :class:`InputError` naming ``target``."""
    if target not in EXPORT_KINDS:
        raise InputError(f"must be one of {', '.join(EXPORT_KINDS)} (got {shown(target)})", field="target")
    return target


def fmi_version(fmi, target: str) -> int | None:
    """The FMI version of an export: ``fmi`` (2 or 3, as an int or its text) for ``target`` "fmu" (None: 3), None
    for "c"; else an :class:`InputError` naming ``fmi``."""
    if target != "fmu":
        if fmi is not None:
            raise InputError(f"is an option of --target fmu only (got {shown(fmi)} with target {target})",
                             field="fmi")
        return None
    if fmi is None:
        return DEFAULT_FMI
    value = fmi if isinstance(fmi, int) and not isinstance(fmi, bool) else \
        {"2": 2, "3": 3}.get(fmi.strip() if isinstance(fmi, str) else None)
    if value not in FMI_VERSIONS:
        raise InputError(f"must be one of {', '.join(map(str, FMI_VERSIONS))} (the FMI version; got {shown(fmi)})",
                         field="fmi")
    return value


def fmu_file_names(prefix: str) -> list[str]:
    """The files an FMU export of ``<study>_<controller>`` = ``prefix`` writes (the manifest included)."""
    return [f"{prefix}.fmu", "README.md", MANIFEST]


def binary_folder(fmi: int, system: str | None = None, machine: str | None = None) -> str:
    """``binaries/<platform>`` of the host (``platform.system()``, ``platform.machine()``) as FMI ``fmi`` names it;
    an :class:`InputError` for a host the standard has no name for."""
    system = (system or platform.system()).lower()
    machine = (machine or platform.machine()).lower()
    arch = {"x86_64": "x86_64", "amd64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}.get(machine)
    os_name = {"linux": "linux", "darwin": "darwin", "windows": "windows"}.get(system)
    if arch is None or os_name is None:
        raise InputError(f"an FMU binary for {system} on {machine} has no platform name in FMI {fmi}.0; export "
                         "on Linux, macOS or Windows (x86_64 or aarch64)", field="target")
    if fmi == 2:
        if arch != "x86_64" and os_name != "darwin":
            raise InputError(f"FMI 2.0 names no platform for {system} on {machine}; use --fmi 3", field="fmi")
        return {"linux": "linux64", "darwin": "darwin64", "windows": "win64"}[os_name]
    return f"{arch}-{os_name}"


def library_suffix(system: str | None = None) -> str:
    """The shared library's extension on the host."""
    return {"darwin": ".dylib", "windows": ".dll"}.get((system or platform.system()).lower(), ".so")


def fmi_headers(fmi: int) -> dict[str, str]:
    """The FMI ``fmi``.0 standard headers (file name → text), read through ``importlib.resources``."""
    from importlib import resources
    folder = resources.files("armgen.templates") / "fmi"
    return {name: (folder / name).read_text(encoding="utf-8") for name in FMI_HEADERS[fmi]}


@dataclass
class FmuSources:
    """An FMU before its binary is built: the archive's other entries (path → bytes), the C the runtime compiles
    (file name → text; with the FMI headers of :func:`fmi_headers`), and where the binary goes."""

    prefix: str
    fmi: int
    entries: dict[str, bytes]
    sources: dict[str, str]
    binary: str
    token: str


def _c_number(literal: str, precision: str) -> str:
    """A C literal of the export as the decimal its compiled value is exactly (float: the float's value)."""
    x = float(literal.rstrip("fF"))
    return repr(float(np.float32(x))) if precision == "float" else repr(x)


def _description(study_name: str, controller: str, sample_time: float, verification: dict | None) -> str:
    from armgen.derive.codegen.export import README_VERIFIED, UNVERIFIED
    v = verification or UNVERIFIED
    text = (f"{controller} controller of study {study_name}, sampled every {sample_time:g} s, exported by armgen; "
            f"verified: {README_VERIFIED[v['status']]}")
    return text + (f" ({v['reason']})" if v.get("reason") else "")


def _token(fmi: int, h: float, sources: dict[str, str]) -> str:
    """The GUID / instantiation token: a UUID-shaped digest of the FMI version, the step and the C sources."""
    token_src = "\0".join([f"fmi{fmi}", repr(h), *[f"{k}\0{v}" for k, v in sorted(sources.items())]])
    d = hashlib.sha256(token_src.encode("utf-8")).hexdigest()
    return "{" + f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}" + "}"


def _variable(variables: list, name: str, description: str, causality: str, variability: str = "continuous",
              initial: str | None = None, unit: str | None = None, start: str | None = None) -> dict:
    """Append a scalar variable (value reference = its position, index = position + 1) and return it."""
    v = dict(name=name, vr=len(variables), index=len(variables) + 1, description=description, causality=causality,
             variability=variability, initial=initial, unit=unit, start=start)
    variables.append(v)
    return v


def _pack(prefix: str, fmi: int, h: float, lib: dict[str, str], core: str, what: str, context: dict,
          variables: list, outputs: list, description: str, system: str | None,
          machine: str | None) -> FmuSources:
    """The FMU of C sources ``lib`` (name → text) with the FMI ``fmi`` interface around ``core`` (a template of
    ``fmu_core.c.j2``'s functions, rendered with ``context``), its ``variables`` and ``outputs`` (each with its
    ``deps``: the variables it depends on directly)."""
    from armgen.derive.codegen.folder import ARMGEN_VERSION
    token = _token(fmi, h, lib)
    env = templating.environment()
    wrapper = f"fmi{fmi}_{prefix}.c"
    c_files = [*sorted(n for n in lib if n.endswith(".c")), wrapper]
    context = dict(context, fmi=fmi, token=token, step_size=repr(h), core=core, what=what, prefix=prefix,
                   build_with=c_files[:-1])
    sources = dict(lib, **{wrapper: env.get_template(f"fmu_fmi{fmi}.c.j2").render(**context)})
    for v in outputs:
        v["deps_index"] = [d["index"] for d in v["deps"]]
        v["deps_vr"] = [d["vr"] for d in v["deps"]]
    md = env.get_template(f"fmu_modelDescription{fmi}.xml.j2").render(
        prefix=prefix, token=token, version=ARMGEN_VERSION, step_size=repr(h), variables=variables, outputs=outputs,
        source_files=c_files, description=description)
    entries = {"modelDescription.xml": md.encode("utf-8")}
    entries.update({f"sources/{k}": v.encode("utf-8") for k, v in sources.items()})
    if fmi == 3:
        entries["sources/buildDescription.xml"] = env.get_template("fmu_buildDescription.xml.j2").render(
            prefix=prefix, source_files=c_files).encode("utf-8")
    binary = f"binaries/{binary_folder(fmi, system, machine)}/{prefix}{library_suffix(system)}"
    return FmuSources(prefix, fmi, entries, sources, binary, token)


def render_fmu(texts: dict[str, str], info: dict, fmi: int, verification: dict | None = None, *,
               system: str | None = None, machine: str | None = None) -> FmuSources:
    """The FMU of the rendered export ``texts`` (:func:`armgen.derive.codegen.export.render_export` and its
    ``info``) for FMI ``fmi``, its description stating ``verification`` (module docstring)."""
    ctx = info["readme_context"]
    prefix, precision, n = ctx.prefix, ctx.precision, ctx.n
    h = float(ctx.sample_time_repr)
    lib = {f"{prefix}.h": texts[f"{prefix}.h"], f"{prefix}.c": texts[f"{prefix}.c"]}
    variables: list = []
    _variable(variables, "time", "simulation time", "independent")
    inputs = [_variable(variables, f"{name}[{j + 1}]", f"joint {j + 1} {what}", "input", unit=unit, start="0.0")
              for name, unit, what in INPUTS for j in range(n)]
    outputs = [_variable(variables, f"tau[{j + 1}]", f"joint {j + 1} torque tau_k at this communication point "
                         "(direct feedthrough)", "output", initial="calculated", unit="N.m") for j in range(n)]
    for v in outputs:   # every torque depends on every input
        v["deps"] = inputs
    th0 = ([ctx.th0_value] * ctx.n_theta if ctx.th0_uniform else list(ctx.th0_table)) if ctx.adaptive else []
    for i, lit in enumerate(th0):
        _variable(variables, f"theta0[{i + 1}]", f"rule {i + 1}'s weight at initialisation (Theta(0))",
                  "parameter", variability="fixed", initial="exact", start=_c_number(lit, precision))
    return _pack(prefix, fmi, h, lib, "fmu_core.c.j2",
                 f'the exported controller {prefix} (study "{ctx.study.name}", {ctx.controller})', ctx.variables(),
                 variables, outputs, _description(ctx.study.name, ctx.controller, h, verification), system, machine)


def fmu_archive(entries: dict[str, bytes]) -> bytes:
    """The bytes of a zip of ``entries`` (path → bytes): sorted, deflated, every entry with the time stamp
    :data:`ZIP_TIME` and mode :data:`ZIP_MODE`, so equal entries give an equal archive."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3   # Unix, so the mode below is read
            info.external_attr = (0o100000 | ZIP_MODE) << 16
            zf.writestr(info, entries[name], compresslevel=9)
    return buf.getvalue()


def write_fmu_export(out, fmu: FmuSources, binary: bytes, info: dict, study, controller: str, precision: str,
                     sample_time: float, *, force: bool = False, verification: dict | None = None):
    """Pack ``fmu`` with its host ``binary`` and write ``<prefix>.fmu``, README.md and manifest.json into ``out``
    (:func:`armgen.derive.codegen.outfolder.write_owned`); returns the
    :class:`armgen.derive.codegen.export.ExportResult`."""
    from armgen.derive.codegen.export import ExportResult, README_VERIFIED, UNVERIFIED, export_manifest
    entries = dict(fmu.entries, **{fmu.binary: binary})
    archive = fmu_archive(entries)
    name = f"{fmu.prefix}.fmu"
    v = {"lines": [], **(verification or UNVERIFIED)}
    ctx = info["readme_context"]
    readme = templating.environment().get_template("fmu_README.md.j2").render(
        **ctx.variables(), verification=v, verified=README_VERIFIED[v["status"]], fmi=fmu.fmi, fmu_name=name,
        binary=fmu.binary, token=fmu.token, inputs=INPUTS)
    files = {name: archive, "README.md": readme.encode("utf-8")}
    manifest = export_manifest(files, study, controller, precision, sample_time, None, verification,
                               options={"target": "fmu", "fmi": fmu.fmi},
                               extra={"fmu": {"file": name, "fmi": fmu.fmi, "binary": fmu.binary,
                                              "entries": {k: sha256_bytes(d) for k, d in sorted(entries.items())}}})
    report = write_owned(out, files, manifest, force=force)
    return ExportResult(Path(out), fmu.prefix, sorted(files) + [MANIFEST], info["library_bytes"], info["flops"],
                        report.overwritten, report.removed)


#: the largest modelDescription.xml :func:`verify_fmu` parses (bytes)
MODEL_DESCRIPTION_LIMIT = 64 << 20


def verify_fmu(folder: str | Path, manifest: dict) -> None:
    """Check the FMU an export ``manifest`` lists (its ``fmu`` table) in ``folder``: a zip whose entries are exactly
    the manifest's, each with its sha256, whose modelDescription.xml parses as an FMI ``fmi``.0 description of
    the model identifier the manifest names. Raises :class:`InputError` naming the file and what differs; a
    manifest without an ``fmu`` table is not an FMU export (nothing to check)."""
    import xml.etree.ElementTree as ET
    spec = manifest.get("fmu")
    if spec is None:
        return
    expected = spec.get("entries") if isinstance(spec, dict) else None
    if not isinstance(expected, dict) or spec.get("file") not in manifest["files"]:
        raise InputError("its fmu table does not name a listed .fmu file and its entries; export the FMU again",
                         file=str(Path(folder) / MANIFEST))
    path = Path(folder) / spec["file"]   # a plain name: every file of the manifest is (read_manifest)
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            if sorted(names) != sorted(expected):
                missing = sorted(set(expected) - set(names))
                extra = sorted(set(names) - set(expected))
                raise InputError(f"its entries differ from the manifest's (missing: {', '.join(missing) or 'none'};"
                                 f" not listed: {', '.join(extra) or 'none'}); export the FMU again", file=str(path))
            for name in sorted(names):
                digest = hashlib.sha256()
                with zf.open(name) as f:
                    for block in iter(lambda: f.read(1 << 20), b""):
                        digest.update(block)
                digest = digest.hexdigest()
                if digest != expected[name]:
                    raise InputError(f"entry {name} differs from the manifest's sha256; export the FMU again",
                                     file=str(path))
            info = zf.getinfo("modelDescription.xml")
            if info.file_size > MODEL_DESCRIPTION_LIMIT:
                raise InputError("modelDescription.xml is too large to be armgen's", file=str(path))
            text = zf.read("modelDescription.xml")
    except (zipfile.BadZipFile, KeyError, OSError, EOFError) as exc:
        raise InputError(f"is not a readable FMU archive ({exc}); export the FMU again", file=str(path)) from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"modelDescription.xml does not parse ({exc})", file=str(path)) from None
    fmi = spec.get("fmi")
    cs = root.find("CoSimulation")
    if root.tag != "fmiModelDescription" or root.get("fmiVersion") != f"{fmi}.0" or cs is None \
            or cs.get("modelIdentifier") != Path(path).stem:
        raise InputError(f"modelDescription.xml is not the FMI {fmi}.0 co-simulation description of "
                         f"{Path(path).stem}", file=str(path))
