"""Embedded export: a self-contained C99 folder with one controller of a study (``armgen export``).

The exported library computes, once per sample of period h (the ``--sample-time``, compiled in):

    τ_k   = D̂(q) (ddq_d + Kv de + Kp e + u) + Ĉ(q, dq) dq + Ĝ(q)        (controllers.py, docs/conventions.md §4)
    u     = R⁻¹ s + ρ tanh(ρ s / ε),  ρ = Θ̂_kᵀ ξ(z),  s = Bᵀ P x          (the parts the controller has:
                                                                        derive/control/registry.py)
    Θ̂_{k+1} = e^{−λh} Θ̂_k + φ(λ, h) · L ξ(z_k) ‖s_k‖₂,  φ = (1 − e^{−λh})/λ  (φ = h for λ = 0)

with the study's optional discrete-time safeguards ([design] ``rate_limit`` r, ``theta_max`` θ_max; absent: no
code for them): the forcing L_i‖s_k‖ of each rule limited to r, and every entry of Θ̂_{k+1} projected onto
[−θ_max, θ_max] (so |ρ| ≤ θ_max, the memberships summing to 1).

The last line is the exact zero-order-hold discretisation of the adaptation law
dΘ̂/dt = −λΘ̂ + L ξ ‖s‖ with its forcing L ξ ‖s‖ held over the sample (ξ and s from the sample's
inputs). φ is computed at generation time as −expm1(−λh)/λ (no cancellation for small λh); like every
transcendental constant of the export it is correctly rounded (:mod:`armgen.derive.exactmath`), so the exported C
is byte-identical on every CPU.

Design of the generated code (speed and size, docs/conventions.md §6): the model dynamics, s, ‖s‖ and the
per-input normalised memberships (log-sum-exp shifted, as :mod:`armgen.derive.control.fuzzy`) are emitted
from SX expressions by :mod:`armgen.derive.codegen.cemit` (a few hundred scalar lines); for equally spaced
labels the memberships are instead the "ladder" of :func:`ladder_constants` (2 exp per input). The 625-rule part
is a hand-structured kernel from ``templates/export_source.c.j2``: the Kronecker basis is split as
ξ = ξ_outer ⊗ ξ_inner (first half of the inputs, second half), so ρ = Σ_a ξ_outer[a] Σ_b Θ̂[a,b] ξ_inner[b]
and the update are two short loop nests over the rule table, with no 625-line unrolling and no
M-sized work array: ρ reads Θ̂_k, the update writes Θ̂_{k+1} in place only after every output check has
passed (state unchanged on an error return). A single fused pass would need an M-sized scratch copy to keep
that guarantee (more memory traffic than the second pass it saves). Loops over a row run to a multiple of the
SIMD width plus a tail loop, which gcc -O2 (very-cheap vectoriser cost model) vectorises.

Every file is rendered from a Jinja2 template in ``templates/`` (``export_*.j2``); the export is
deterministic (byte-identical for the same inputs) and written like a generated folder
(:mod:`armgen.derive.codegen.outfolder`): only its own files, atomically, with a ``manifest.json`` (sha256 of every
file, the options, and ``verification``) written last. The example's motion (sinusoid terms compiled in, or a motion
table): :mod:`armgen.derive.codegen.export_motion`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Callable
from pathlib import Path

import numpy as np

from armgen.derive.codegen.cemit import FLT_MIN, PRECISIONS, c_literal, emit_function
from armgen.derive.codegen.manifest import MANIFEST_FORMAT, manifest_bytes, versions
from armgen.derive.codegen.function_sets import study_inputs
from armgen.derive.codegen import templating
from armgen.derive.codegen.outfolder import MANIFEST, check_writable, sha256_bytes, sha256_file, write_owned
from armgen.derive.codegen.export_motion import TABLE_FILE, motion_table, sinusoid_terms, table_samples, table_text
from armgen.derive.codegen.export_parts import adaptation_coefficients, build_parts, ladder_constants
from armgen.derive.control import estimators, registry
from armgen.derive.errors import InputError, shown
from armgen.derive.study import DEFAULT_SAMPLE_TIME, Study  # noqa: F401 - DEFAULT_SAMPLE_TIME: re-exported

README_MARKER = "<!-- armgen export: generated folder, safe to overwrite with armgen export -->"
#: the example integrates the plant with RK4 at sub-steps no longer than this (s): the smoothed
#: Coulomb friction (80 tanh(dq/0.01)) makes the plant stiff (D⁻¹ ∂F/∂dq reaches about 5.5e4 1/s for the paper's arm; RK4 is stable for |λ h| < 2.78).
PLANT_MAX_STEP = 1e-5


#: the ``generator`` of an export's manifest.json: a format marker in users' folders, not a module path (it stays
#: "armgen.derive.export", as exports have always said, whatever the module is called)
EXPORT_GENERATOR = "armgen.derive.export"


@dataclass(frozen=True)
class ExportContext:
    """Everything the export's templates read (:data:`EXPORT_TARGETS`): numbers as C literals of the export's
    precision (``*_d``: always double, for the example's plant), code emitted by :mod:`armgen.derive.codegen.cemit`,
    and the controller's parts (:mod:`armgen.derive.control.registry`)."""

    prefix: str                 # <study>_<controller>, the C prefix of every symbol
    P: str                      # the prefix in capitals, for macros
    real: str                   # the scalar type's name, <prefix>_real
    precision: str              # "double" or "float"
    study: Study
    controller: str
    n: int                      # joints
    adaptive: bool              # the law adapts (rule weights Θ̂ and their update)
    n_theta: int                # rules (0 without the fuzzy term)
    n_inputs: int               # fuzzy inputs
    n_labels: int               # labels per input
    n_outer: int                # rules of the first half of the inputs (the Kronecker split)
    n_inner: int                # rules of the second half
    d_outer: int                # inputs in the first half
    n_vec: int                  # rule-table loops run to this multiple of the SIMD width, then a tail loop
    row_group: int              # rows of the rule table taken together (a divisor of n_outer, at most 5)
    fuzzy_inputs: list[str]
    fuzzy_source: str           # "measured", "desired" or "" (no fuzzy term)
    compensated: bool           # u ≠ 0
    hinf: bool                  # u holds R⁻¹s
    sample_time: str
    sample_time_repr: str
    decay: str                  # e^{−λh}
    phi: str                    # (1 − e^{−λh})/λ
    lam: str
    L_uniform: bool
    L_value: str | None
    L_table: list[str]
    th0_uniform: bool
    th0_value: str | None
    th0_table: list[str]
    pre_code: str               # ‖s‖ and memberships (C)
    post_code: str              # τ from the inputs (and ρ) (C)
    plant_code: str             # the example's plant ddq (C, double)
    ladder: dict | None         # constants of equally spaced labels' memberships (ladder_constants)
    z_names: list[str]          # the fuzzy inputs as C array entries
    theta_max: str | None
    rate_limit: str | None
    one: str
    zero: str
    fn: Callable[[str], str]    # a math function's name in the precision (sin → sinf)
    trajectory_d: list[dict]
    disturbance_d: list[dict]
    q0_d: list[str]
    dq0_d: list[str]
    example_seconds: str
    n_sub: int                  # the example's RK4 sub-steps per sample
    period: str
    marker: str                 # the README's ownership marker
    flt: bool
    motion_table: bool          # the example reads the motion from TABLE_FILE (a motion with data)
    table_rows: int             # its rows (samples t_k = k h from 0)
    table_end: str              # its last time, s
    table_header: str           # its first line
    table_file: str             # TABLE_FILE
    design: dict                # the design as the README states it (text)
    library_bytes: int | None = None   # known once the library is rendered (README)
    flops: dict | None = None          # floating-point operations per step (README)
    estimator: str = ""                # the velocity estimator of the q-only step ("": none)
    estimator_text: str = ""           # what it is, for the header and README
    n_est: int = 0                     # entries of its memory (all joints)
    position_estimate: bool = False    # step_q passes the estimator's q_hat to step in place of q
    est_code: str = ""                 # its update (q, z) -> (dq_hat, z_next, q_hat) (C, from the SX definition)
    est_init_code: str = ""            # its memory at the first reading q -> z (C)
    est_record_code: str = ""          # its torque step (z, tau) -> z_next (C; "": it reads no torque)
    encoder_step_d: str | None = None  # the example's encoder step 2 pi / counts (rad, double), None: q exact

    def variables(self) -> dict:
        """The context as the templates' variables."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class ExportTarget:
    """One file of an export: the template that renders it and its name (``{prefix}`` = ``<study>_<controller>``)."""

    template: str
    name: str

    def file(self, prefix: str) -> str:
        """The file's name in the export of ``prefix``."""
        return self.name.format(prefix=prefix)


#: the export's files, each rendered from the typed context of :func:`render_export`; a new target (another build
#: system, another example) is one template in ``templates/`` and one entry here
EXPORT_TARGETS = (
    ExportTarget("export_header.h.j2", "{prefix}.h"),
    ExportTarget("export_source.c.j2", "{prefix}.c"),
    ExportTarget("export_main.c.j2", "main.c"),
    ExportTarget("export_Makefile.j2", "Makefile"),
    ExportTarget("export_CMakeLists.txt.j2", "CMakeLists.txt"),
)
#: rendered last, with the library's size and the verification's outcome
README_TARGET = ExportTarget("export_README.md.j2", "README.md")


@dataclass
class ExportResult:
    """What an export wrote: the folder, its files, the library's size and operation counts."""

    out: Path
    prefix: str
    files: list[str]
    library_bytes: int
    flops: dict[str, int]
    overwritten: list[str] = field(default_factory=list)  # the user's files replaced (force)
    removed: list[str] = field(default_factory=list)      # armgen's files of the old set, dropped by the new one


def render_export(study: Study, controller: str, precision: str = "double",
                  sample_time: float = DEFAULT_SAMPLE_TIME, example_seconds: float | None = None,
                  verification: dict | None = None) -> tuple[dict[str, str], dict]:
    """The exported folder as {file name: text}, and facts about it (prefix, flop counts).

    ``verification`` is what the README (and :func:`export_manifest`) state about the export's sampled closed
    loop, made by the runtime (:mod:`armgen.runtime.sampled.verify_export`): ``status`` ("verified", "failed" or
    "unknown"; the README says ``verified: true``, ``false`` or ``unknown``), ``reason`` (text or None) and
    optionally ``lines`` (a table, one string per line for the README); default :data:`UNVERIFIED`."""
    if precision not in PRECISIONS:
        raise InputError(f"must be one of {', '.join(PRECISIONS)} (got {shown(precision)})", field="precision")
    if isinstance(sample_time, bool) or not (isinstance(sample_time, (int, float)) and math.isfinite(sample_time)
                                             and sample_time > 0):
        raise InputError(f"must be a finite number of seconds > 0 (got {shown(sample_time)})", field="sample_time")
    if sample_time > study.period / 10:
        raise InputError(f"must be at most a tenth of the trajectory period ({study.period / 10:g} s; got "
                         f"{sample_time:g})", field="sample_time")
    if study.shortest_segment is not None and sample_time > study.shortest_segment / 10:
        raise InputError(f"must be at most a tenth of the shortest waypoint segment ({study.shortest_segment / 10:g} "
                         f"s; got {sample_time:g})", field="sample_time")
    if precision == "float" and registry.controller(controller).adaptive:
        _, phi = adaptation_coefficients(study.lam, sample_time)
        if phi < FLT_MIN:
            raise InputError(f"{sample_time:g} s is too short for --precision float: the compiled constant "
                             f"phi = (1 - exp(-lambda h))/lambda = {phi:g} s would not be a normal float (at least "
                             f"{FLT_MIN:.4g}; a smaller one rounds towards 0 and turns the adaptation off); use a "
                             "longer sample time or --precision double", field="sample_time")
    try:
        return _render(study, controller, precision, sample_time, example_seconds, verification)
    except InputError:
        raise
    except ValueError as exc:  # c_literal: a constant the precision cannot represent
        raise InputError(f"a compiled constant cannot be written in {precision} ({exc}); use --precision double "
                         "or change the study", field="precision") from None


def _render(study: Study, controller: str, precision: str, sample_time: float, example_seconds: float | None,
            verification: dict | None = None) -> tuple[dict[str, str], dict]:
    parts = build_parts(study, controller)
    prefix = f"{study.name}_{controller}"
    P = prefix.upper()
    real = f"{prefix}_real"
    lit = lambda x: c_literal(x, precision)  # noqa: E731
    post = emit_function(parts.post, f"{prefix}_post", precision, real)
    ladder = ladder_constants(parts, precision)
    pre_fn = parts.snorm if ladder else parts.pre
    pre = emit_function(pre_fn, f"{prefix}_pre", precision, real) if parts.pre is not None else None
    plant = emit_function(parts.plant, "plant_fdyn", "double", "double")  # the example's plant: always double
    est_fields = _estimator_fields(study, prefix, precision, real, sample_time)
    decay, phi = adaptation_coefficients(parts.lam, sample_time)
    adaptive = parts.pre is not None
    L_uniform = bool(adaptive and np.all(parts.L == parts.L[0]))
    th0_uniform = bool(adaptive and np.all(parts.theta0 == parts.theta0[0]))
    n_sub = max(1, math.ceil(sample_time / PLANT_MAX_STEP - 1e-9))
    table = motion_table(study)
    header, table_csv = table_text(study, sample_time) if table else ("", "")
    rows = table_samples(study, sample_time) if table else 0
    seconds = example_seconds if example_seconds is not None else 2 * study.period
    if table and example_seconds is None:
        seconds = min(seconds, (rows - 1) * sample_time)
    ctx = ExportContext(
        prefix=prefix, P=P, real=real, precision=precision, study=study, controller=controller,
        n=parts.n, adaptive=adaptive, n_theta=parts.n_theta, n_inputs=parts.n_inputs, n_labels=parts.n_labels,
        n_outer=parts.n_outer, n_inner=parts.n_inner, d_outer=parts.n_inputs // 2,
        # rule-table loops run to a multiple of the SSE width (2 doubles, 4 floats), then a tail loop
        n_vec=parts.n_inner - parts.n_inner % (4 if precision == "float" else 2),
        # rows of the rule table taken together by the kernels (a divisor of n_outer, at most 5)
        row_group=max(r for r in (5, 4, 3, 2, 1) if parts.n_outer % r == 0),
        fuzzy_inputs=list(study.fuzzy.inputs), fuzzy_source=registry.controller(controller).fuzzy or "",
        compensated=registry.controller(controller).compensated, hinf=registry.controller(controller).hinf,
        sample_time=lit(sample_time), sample_time_repr=repr(float(sample_time)),
        decay=lit(decay), phi=lit(phi), lam=repr(parts.lam),
        L_uniform=L_uniform, L_value=lit(parts.L[0]) if adaptive else None,
        L_table=[lit(x) for x in parts.L] if adaptive and not L_uniform else [],
        th0_uniform=th0_uniform, th0_value=lit(parts.theta0[0]) if adaptive else None,
        th0_table=[lit(x) for x in parts.theta0] if adaptive and not th0_uniform else [],
        pre_code=pre.code if pre else "", post_code=post.code, plant_code=plant.code,
        ladder=ladder, z_names=parts.z_names,
        theta_max=lit(study.theta_max) if adaptive and study.theta_max is not None else None,
        rate_limit=lit(study.rate_limit) if adaptive and study.rate_limit is not None else None,
        one=lit(1.0), zero=lit(0.0), fn=lambda nm: nm + ("f" if precision == "float" else ""),
        trajectory_d=sinusoid_terms(study.trajectory, "double"),
        disturbance_d=sinusoid_terms(study.disturbance, "double"),
        q0_d=[c_literal(x, "double") for x in study.q0], dq0_d=[c_literal(x, "double") for x in study.dq0],
        example_seconds=c_literal(seconds, "double"),
        n_sub=n_sub, period=c_literal(study.cycle, "double"), marker=README_MARKER, flt=precision == "float",
        motion_table=table, table_rows=rows, table_end=f"{(rows - 1) * sample_time:g}" if table else "",
        table_header=header, table_file=TABLE_FILE,
        design=dict(epsilon=repr(study.epsilon), epsilon_tanh=repr(study.epsilon_tanh),
                    Kp=[repr(float(x)) for x in study.Kp], Kv=[repr(float(x)) for x in study.Kv],
                    R=[repr(float(x)) for x in np.diag(study.R)], L=repr(float(parts.L[0])) if adaptive else "",
                    sigma=repr(study.fuzzy.sigma), centres=[repr(float(c)) for c in study.fuzzy.centres]),
        **est_fields,
    )
    env = templating.environment()
    files = {target.file(prefix): env.get_template(target.template).render(**ctx.variables())
             for target in EXPORT_TARGETS}
    if table:
        files[TABLE_FILE] = table_csv
    files["README.md"] = ""  # rendered last (README_TARGET): it states the library size
    kernel_flops = 0
    if adaptive:
        M = parts.n_theta
        # Kronecker products of the groups; ρ: first row n_inner mult, other rows 2 per rule, the final
        # dot 2 n_inner − 1; g (2 or 1), g·outer[a] (n_outer) and 3 (L uniform) or 4 per rule of the update
        kron = sum(parts.n_labels ** k for k in range(2, parts.n_inputs // 2 + 1)) + \
            sum(parts.n_labels ** k for k in range(2, parts.n_inputs - parts.n_inputs // 2 + 1))
        rho = parts.n_inner + 2 * (M - parts.n_inner) + 2 * parts.n_inner - 1
        kernel_flops = kron + rho + (2 if L_uniform else 1) + parts.n_outer + (3 if L_uniform else 4) * M
    pre_flops = (pre.flops if pre else 0) + (ladder["flops"] * parts.n_inputs if ladder else 0)
    flops = {"post": post.flops, "pre": pre_flops, "kernel": kernel_flops}
    flops["total"] = flops["post"] + flops["pre"] + flops["kernel"]
    lib_bytes = len(files[f"{prefix}.h"].encode()) + len(files[f"{prefix}.c"].encode())
    ctx = replace(ctx, library_bytes=lib_bytes, flops=flops)
    files["README.md"] = _render_readme(ctx, verification)
    return files, {"prefix": prefix, "flops": flops, "library_bytes": lib_bytes, "n_sub": n_sub,
                   "decay": decay, "phi": phi, "readme_context": ctx}


def _estimator_fields(study: Study, prefix: str, precision: str, real: str, sample_time: float) -> dict:
    """The context's velocity-estimator fields: its C emitted from the SX definition
    (:func:`armgen.derive.control.estimators.estimator_functions`) at ``sample_time``; empty without one."""
    sm = study.sampling
    if not estimators.active(sm):
        return {}
    init, est = estimators.estimator_functions(sm, sample_time, study.n)
    if sm.velocity_estimator == "butterworth":
        text = (f"2nd-order Butterworth low-pass (bilinear, cut-off {sm.velocity_cutoff:g} Hz) on the backward "
                "difference of q")
    elif sm.velocity_estimator == "alpha_beta":
        text = f"alpha-beta tracking filter (alpha = {sm.estimator_alpha:g}, beta = {sm.estimator_beta:g})"
    else:
        text = (f"extended-state observer on the nominal model driven by the applied torque (bandwidth "
                f"{sm.observer_bandwidth:g} Hz)")
    record = estimators.record_function(sm, sample_time, study.model)
    return dict(estimator=sm.velocity_estimator, estimator_text=text, n_est=est.numel_in(1),
                position_estimate=estimators.reads_position_estimate(sm),
                est_code=emit_function(est, f"{prefix}_est", precision, real).code,
                est_init_code=emit_function(init, f"{prefix}_est_init", precision, real).code,
                est_record_code="" if record is None else emit_function(record, f"{prefix}_est_record", precision,
                                                                        real).code,
                encoder_step_d=None if sm.encoder_counts is None else c_literal(2.0 * math.pi / sm.encoder_counts,
                                                                                "double"))


#: the README's word for each verification status
README_VERIFIED = {"verified": "true", "failed": "false", "unknown": "unknown"}


def _render_readme(readme_context: "ExportContext", verification: dict | None = None) -> str:
    """The export's README.md for ``verification`` (see :func:`render_export`)."""
    v = {"lines": [], **(verification or UNVERIFIED)}
    return templating.environment().get_template(README_TARGET.template).render(
        **readme_context.variables(), verification=v, verified=README_VERIFIED[v["status"]])


def render_sampled_adapter(prefix: str, n: int, n_theta: int, precision: str, name: str, n_est: int = 0) -> str:
    """C source of a CasADi external function ``name`` wrapping the exported ``<prefix>_step`` (with a velocity
    estimator of ``n_est`` memory entries: ``<prefix>_step_q``, the q-only step) (the runtime's sampled loop runs
    the exported C through it; ``templates/sampled_adapter.c.j2``)."""
    return templating.environment().get_template("sampled_adapter.c.j2").render(
        prefix=prefix, P=prefix.upper(), real=f"{prefix}_real", n=n, n_theta=n_theta, precision=precision, name=name,
        n_est=n_est)


#: what the manifest and the README say of an export that nobody checked in closed loop (``verification.status``:
#: "verified", "failed" or "unknown"; :mod:`armgen.runtime.sampled.verify_export` fills it)
UNVERIFIED = {"status": "unknown", "reason": "not verified: the exported law was not run in closed loop"}


def export_file_names(prefix: str, table: bool = False) -> list[str]:
    """The files an export of ``<study>_<controller>`` = ``prefix`` writes (the manifest included; ``table``: the
    motion table :data:`TABLE_FILE` too)."""
    return ([target.file(prefix) for target in (*EXPORT_TARGETS, README_TARGET)] + ([TABLE_FILE] if table else [])
            + [MANIFEST])


def export_manifest(files: dict[str, bytes], study: Study, controller: str, precision: str, sample_time: float,
                    example_seconds: float | None, verification: dict | None = None, *, options: dict | None = None,
                    extra: dict | None = None) -> bytes:
    """The bytes of an export's ``manifest.json``: like a generated folder's (sha256 of every file and
    input, versions, its own checksum), plus the export's options (and ``options``: an FMU's target and FMI
    version), ``verification`` (``status`` "verified", "failed" or "unknown", and a ``reason``; default
    :data:`UNVERIFIED`) and the tables of ``extra`` (an FMU's entries: :mod:`armgen.derive.codegen.fmu`)."""
    manifest = {
        "format": MANIFEST_FORMAT, "name": f"{study.name}_{controller}", "generator": EXPORT_GENERATOR,
        "versions": versions(), "inputs": {label: sha256_file(path) for label, path in study_inputs(study).items()},
        "options": {"controller": controller, "precision": precision, "sample_time": float(sample_time),
                    "example_seconds": None if example_seconds is None else float(example_seconds), **(options or {})},
        "files": {rel: sha256_bytes(data) for rel, data in sorted(files.items())},
        "verification": {k: v for k, v in (verification or UNVERIFIED).items() if k != "lines"},
        **(extra or {}),
    }
    return manifest_bytes(manifest)


def export_controller(study: Study, controller: str, out: str | Path, precision: str = "double",
                      sample_time: float = DEFAULT_SAMPLE_TIME, example_seconds: float | None = None, *,
                      force: bool = False, verification: dict | None = None) -> ExportResult:
    """Render the export folder of ``controller`` for ``study`` and write it into ``out``: only its own files
    (:func:`armgen.derive.codegen.outfolder.write_owned`; the user's files that are in the way are refused by name
    unless ``force``), atomically, ``manifest.json`` last. ``out`` is checked before anything is computed."""
    check_writable(out, export_file_names(f"{study.name}_{controller}", motion_table(study)), force=force)
    texts, info = render_export(study, controller, precision, sample_time, example_seconds, verification)
    return write_export(out, texts, info, study, controller, precision, sample_time, example_seconds, force=force,
                        verification=verification)


def write_export(out: str | Path, texts: dict[str, str], info: dict, study: Study, controller: str, precision: str,
                 sample_time: float, example_seconds: float | None = None, *, force: bool = False,
                 verification: dict | None = None) -> ExportResult:
    """Write the rendered export ``texts`` (:func:`render_export`; its README rendered again for
    ``verification``) and its manifest into ``out`` (:func:`armgen.derive.codegen.outfolder.write_owned`)."""
    texts = dict(texts, **{"README.md": _render_readme(info["readme_context"], verification)})
    files = {rel: text.encode("utf-8") for rel, text in texts.items()}
    manifest = export_manifest(files, study, controller, precision, sample_time, example_seconds, verification)
    report = write_owned(out, files, manifest, force=force)
    return ExportResult(Path(out), info["prefix"], sorted(files) + [MANIFEST], info["library_bytes"], info["flops"],
                        report.overwritten, report.removed)
