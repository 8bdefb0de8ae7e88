"""``armgen simulate``: run one scheme of a study, write its trajectory (CSV) and figure (PNG)
(:meth:`armgen.Study.simulate`)."""

from __future__ import annotations

import sys

import armgen

#: shared options the CLI adds (armgen.runtime.cli.SHARED_OPTIONS): study, horizon, out, ...; sampled-data runs
OPTIONS = ("run", "sampling")


def add_parser(sub):
    """Register ``simulate``."""
    p = sub.add_parser("simulate", help="simulate one scheme; write trajectory CSV and figure",
                       description="Simulate one scheme of a study with CVODES and write <scheme>.csv (t in s, "
                                   "q in rad, dq in rad/s, tau in N m) and <scheme>.png (positions, errors, torques).")
    p.add_argument("--scheme", required=True, choices=armgen.SCHEMES,
                   help="; ".join(f"{s.name}: {s.title}" for s in armgen.SCHEMES.values()))
    return p


def run(args) -> int:
    """Run the scheme; exit 1 when the integration failed (the partial trajectory is written)."""
    study = armgen.load_study(args.study, strict=args.strict)
    try:
        sim = study.simulate(args.scheme, args.horizon, compiled=not args.interpreted, progress=not args.quiet,
                             out=args.out, sample_time=args.sample_time, continuous=args.continuous,
                             precision=args.precision, plant_integrator=args.plant_integrator)
    except armgen.IntegrationError as exc:
        sim, failure = exc.partial, exc
    print(sim.summary())
    csv, png = sim.files
    print(f"wrote {csv} and {png}" + ("" if sim.complete else " (the partial run; a good earlier result keeps its "
                                                                "name)"), flush=True)
    if not sim.complete:
        print(f"armgen: failed: {failure}; the partial trajectory is in {csv}", file=sys.stderr)
        return 1
    return 0
