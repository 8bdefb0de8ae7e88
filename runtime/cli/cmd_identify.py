"""``armgen identify ROBOT --data LOG.csv [--out identified.toml]``: the robot's parameters from a log of joint positions
and torques (:func:`armgen.identify`)."""

from __future__ import annotations

import armgen


def add_parser(sub):
    """Register ``identify``."""
    p = sub.add_parser(
        "identify", help="identify a robot's parameters from logged joint positions and torques",
        description="Fit the robot's base parameters (the combinations of masses, first moments, inertias, "
                    "friction and motor inertia that the joint torques determine) to a log by weighted least "
                    "squares with standard errors, and a physically consistent full parameter set (every body's "
                    "pseudo-inertia positive semidefinite); print the report and, with --out, write the "
                    "identified robot file (a DH robot TOML, or a URDF wrapper with [links.X] overrides and "
                    "[friction]), the report (<stem>.report.txt) and measured against predicted torque on "
                    "held-out data (<stem>.validation.png). The log: columns t, q<j>, tau<j>, optional dq<j>, "
                    "ddq<j>; q_meas<j> columns (armgen simulate's sampled CSV) replace q<j>. Missing velocities "
                    "and accelerations are estimated through a zero-phase Butterworth filter (order 4) that "
                    "filters tau alike.",
        epilog="Example: armgen identify ur5 --data ur5_excite.csv --out ur5_identified.toml")
    p.add_argument("robot", help="robot TOML file, URDF file, or the name of a shipped robot (the structure and the "
                                 "prior of the fit)")
    p.add_argument("--data", required=True, metavar="CSV", help="the log: t, q<j>, tau<j> (dq<j>, ddq<j>, q_meas<j>)")
    p.add_argument("--out", metavar="TOML", default=None,
                   help="write the identified robot file here, and the report and figure beside it")
    p.add_argument("--validate", metavar="CSV", default=None,
                   help="held-out log for the validation (default: the last 20 %% of --data, not fitted)")
    cutoff = armgen.identify.__kwdefaults__["cutoff"]
    p.add_argument("--cutoff", type=float, default=cutoff, metavar="HZ",
                   help=f"the zero-phase low-pass's cut-off, Hz (default {cutoff:g})")
    p.add_argument("--torque", default="auto", metavar="{auto,held,sampled}",
                   help="held: each tau sample is held until the next (a commanded torque, as in armgen simulate's "
                        "sampled CSV); sampled: measured at its time; auto (default): held where the log has "
                        "q_meas<j> columns")
    p.add_argument("--no-friction", action="store_true",
                   help="fit inertial parameters only (no viscous, Coulomb and motor-inertia columns)")
    p.add_argument("--payload", metavar="LINK", default=None,
                   help="the arm is known (ROBOT): identify only a payload's ten parameters on LINK (e.g. tool0) "
                        "and the joints' friction, physically consistent; the robot file is ROBOT with that "
                        "[payload] and [friction]")
    p.add_argument("--no-consistent", action="store_true",
                   help="least squares only: no physically consistent estimate (and so no robot file; with "
                        "--payload, one from the least squares where they are physical)")
    return p


def run(args) -> int:
    """Identify, print the report."""
    res = armgen.identify(args.robot, args.data, validate=args.validate, out=args.out, cutoff=args.cutoff,
                          friction=not args.no_friction, consistent=not args.no_consistent, payload=args.payload,
                          torque=args.torque)
    print(res.report(), end="")
    for f in res.files:
        print(f"wrote {f}")
    return 0
