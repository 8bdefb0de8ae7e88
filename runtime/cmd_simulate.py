"""``armgen simulate``: run one scheme of a study, write its trajectory (CSV) and figure (PNG)."""

from __future__ import annotations

from pathlib import Path

from armgen.derive.errors import InputError
from armgen.derive.outfolder import check_out_folder
from armgen.derive.study import PLANT_INTEGRATORS, PRECISIONS, SCHEMES, load_study, memory_problem

from .sampling import sampling_choice
from .study_run import format_ep_periods, format_table1, log, result_files, run_scheme


def add_common(p, *, out_default: str):
    """Options shared by simulate and table1."""
    p.add_argument("--study", default="paper",
                   help="study TOML file, or the name of a shipped study (default: paper, the paper's study)")
    p.add_argument("--horizon", type=float, metavar="SECONDS",
                   help="simulated time in s (default: the study's, 20 periods = 40 pi s for the paper); "
                        "the evaluation window is then the last period")
    p.add_argument("--out", default=out_default, metavar="DIR",
                   help=f"folder for CSV and PNG files (default: {out_default}); a run that fails writes "
                        "<scheme>.partial.csv/.png there and never replaces a good <scheme>.csv")
    p.add_argument("--interpreted", action="store_true",
                   help="integrate the in-memory CasADi functions instead of the compiled generated C")
    p.add_argument("--strict", action="store_true", help="treat robot-file warnings as errors")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_sampling(p)


def add_sampling(p):
    """The sampled-run options (each overrides the study's [sampling] table; without either, continuous)."""
    g = p.add_argument_group("sampled-data runs (default: the study's [sampling] table, else continuous)")
    g.add_argument("--sample-time", type=float, metavar="H",
                   help="run the exported discrete law every H seconds (zero-order hold) on the continuous plant; "
                        "H must divide the output step dt and be at most a tenth of the trajectory period")
    g.add_argument("--continuous", action="store_true", help="continuous-time controller, even if the study samples")
    g.add_argument("--precision", choices=PRECISIONS,
                   help="scalar type of the sampled controller; float runs the exported C's float build")
    g.add_argument("--plant-integrator", choices=PLANT_INTEGRATORS,
                   help="how the plant crosses a sample: radau (compiled fixed-step Radau IIA, default) or cvodes "
                        "(CVODES at the study's tolerances restarted every sample, the reference)")


def sampling_of(args, study, default_sample_time=None):
    """The run's :class:`~armgen.runtime.sampling.SamplingChoice` from the options and the study."""
    return sampling_choice(study, sample_time=args.sample_time, continuous=args.continuous, precision=args.precision,
                           integrator=args.plant_integrator, default_sample_time=default_sample_time)


def check_results_folder(out: str | Path, schemes) -> Path:
    """The results folder, checked before anything is computed (an existing file, a read-only folder, an
    uncreatable path or a name too long: :class:`InputError` naming --out)."""
    names = [p.name for s in schemes for failed in (False, True) for p in result_files(s, Path("."), failed)]
    return check_out_folder(out, names=names + ["table1.json", "table1.partial.json"])


def check_horizon(study, horizon):
    """Reject a horizon shorter than one period (SPEC §6 needs a full period window), NaN or infinite."""
    if horizon is not None and not study.period <= horizon < float("inf"):
        raise InputError(f"must be a finite number of seconds, at least one period of the trajectory "
                         f"({study.period:g} s; got {horizon:g})", field="--horizon")
    if horizon is not None and memory_problem(study, horizon):
        raise InputError(f"{memory_problem(study, horizon)}: choose a shorter horizon", field="--horizon")


def add_parser(sub):
    """Register ``simulate``."""
    p = sub.add_parser("simulate", help="simulate one scheme; write trajectory CSV and figure",
                       description="Simulate one scheme of a study with CVODES and write <scheme>.csv (t in s, "
                                   "q in rad, dq in rad/s, tau in N m) and <scheme>.png (positions, errors, torques).")
    p.add_argument("--scheme", required=True, choices=SCHEMES,
                   help="nominal (Case 1), uncompensated (Case 2), fuzzy (Case 3), fbc or ffc (Case 4)")
    add_common(p, out_default="armgen-out")
    return p


def run(args) -> int:
    """Run the scheme; exit 1 when the integration failed (the partial trajectory is written)."""
    study = load_study(args.study, strict=args.strict)
    sampling = sampling_of(args, study)
    check_horizon(study, args.horizon)
    if args.scheme not in study.schemes:
        raise InputError(f"scheme {args.scheme!r} is not in the study's schemes ({', '.join(study.schemes)})",
                         field="--scheme")
    out = check_results_folder(args.out, [args.scheme])
    res = run_scheme(study, args.scheme, horizon=args.horizon, compiled=not args.interpreted,
                     progress=not args.quiet, out_dir=out, quiet=args.quiet, sampling=sampling)
    print(format_table1({args.scheme: res}))
    print(format_ep_periods({args.scheme: res}, study.period))
    csv, png = result_files(args.scheme, out, res.error is not None)
    print(f"wrote {csv} and {png}" + (" (the partial run; a good earlier result keeps its name)" if res.error else ""))
    if res.error:
        log(f"armgen: failed: {res.error}; the partial trajectory is in {csv}")
        return 1
    return 0
