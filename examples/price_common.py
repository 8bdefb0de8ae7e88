"""What examples/price_of_sampling.py and examples/price_of_sensing.py share: the paper's E_p reductions, the
schemes they rank, the torque bounds a design must stay within and the per-joint comparison of a run with the
uncompensated loop measured the same way (same sample time, same sensing)."""

PAPER = {"ffc": (24.6, 105.0), "fbc": (8.3, 11.9)}   # the paper's E_p reductions, joint 1 and joint 2
SCHEMES = ("ffc", "fbc")
TORQUE_RATIO = 3.0   # peak |tau| and TV within this x the uncompensated loop's at the same sample time and sensing


def metrics(sim, ref) -> dict:
    """E_p, its reductions and the torque ratios of the simulation ``sim`` against ``ref`` (per joint)."""
    m, u = sim.metrics, ref.metrics
    return {"Ep": list(m.Ep), "reduction": [u.Ep[j] / m.Ep[j] for j in range(2)],
            "peak_ratio": [m.peak_tau[j] / u.peak_tau[j] for j in range(2)],
            "tv_ratio": [m.tv_tau[j] / u.tv_tau[j] for j in range(2)]}


def within_bounds(m: dict) -> bool:
    """Whether a run's peak |tau| and total variation (``m`` of :func:`metrics`, or the same ratios of sweep rows)
    stay within TORQUE_RATIO x the uncompensated loop's on every joint."""
    return max(m["peak_ratio"]) <= TORQUE_RATIO and max(m["tv_ratio"]) <= TORQUE_RATIO
