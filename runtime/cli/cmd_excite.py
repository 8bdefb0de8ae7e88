"""``armgen excite ROBOT --out excitation.toml``: an excitation motion for identification, as a study file
(:func:`armgen.excite`)."""

from __future__ import annotations

import armgen


def add_parser(sub):
    """Register ``excite``."""
    p = sub.add_parser(
        "excite", help="an excitation motion for identification (a Fourier series per joint), as a study file",
        description="Optimise a periodic Fourier-series motion per joint (Swevers et al. 1997) inside the robot's "
                    "position, velocity and acceleration limits (each shrunk by --margin) for the condition "
                    "number of the column-scaled base regressor, and write it as a complete study (plant = model "
                    "= ROBOT, scheme uncompensated, [initial] on the motion): armgen simulate --study OUT "
                    "--scheme uncompensated logs it for armgen identify. Prints its condition number beside the "
                    "median of 10 random-phase Fourier motions with the same limits.",
        epilog="Example: armgen excite ur5 --max-acceleration 5 --out ur5_excitation.toml")
    p.add_argument("robot", help="robot TOML file, URDF file, or the name of a shipped robot")
    p.add_argument("--out", metavar="TOML", default=None, help="write the study file here")
    p.add_argument("--period", type=float, default=10.0, metavar="SECONDS", help="the motion's period (default 10)")
    p.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (default 5)")
    p.add_argument("--max-acceleration", type=float, default=None, metavar="RAD_S2",
                   help="acceleration limit of every joint, rad/s² (default: the robot's; required without one)")
    p.add_argument("--max-velocity", type=float, default=None, metavar="RAD_S",
                   help="velocity limit of every joint, rad/s (default: the robot's)")
    p.add_argument("--margin", type=float, default=0.1, help="fraction kept clear of every limit (default 0.1)")
    p.add_argument("--no-friction", action="store_true", help="condition the inertial columns only")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    return p


def run(args) -> int:
    """Optimise, print the summary."""
    res = armgen.excite(args.robot, out=args.out, period=args.period, harmonics=args.harmonics,
                        max_acceleration=args.max_acceleration, max_velocity=args.max_velocity, margin=args.margin,
                        friction=not args.no_friction, seed=args.seed)
    print(res.summary())
    for f in res.files:
        print(f"wrote {f}")
    return 0
