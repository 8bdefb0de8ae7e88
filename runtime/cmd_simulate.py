"""``armgen simulate``: run one scheme of a study, write its trajectory (CSV) and figure (PNG)."""

from __future__ import annotations

from pathlib import Path

from armgen.derive.errors import InputError
from armgen.derive.outfolder import check_out_folder
from armgen.derive.study import SCHEMES, load_study, memory_problem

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
    check_horizon(study, args.horizon)
    if args.scheme not in study.schemes:
        raise InputError(f"scheme {args.scheme!r} is not in the study's schemes ({', '.join(study.schemes)})",
                         field="--scheme")
    out = check_results_folder(args.out, [args.scheme])
    res = run_scheme(study, args.scheme, horizon=args.horizon, compiled=not args.interpreted,
                     progress=not args.quiet, out_dir=out, quiet=args.quiet)
    print(format_table1({args.scheme: res}))
    print(format_ep_periods({args.scheme: res}, study.period))
    csv, png = result_files(args.scheme, out, res.error is not None)
    print(f"wrote {csv} and {png}" + (" (the partial run; a good earlier result keeps its name)" if res.error else ""))
    if res.error:
        log(f"armgen: failed: {res.error}; the partial trajectory is in {csv}")
        return 1
    return 0
