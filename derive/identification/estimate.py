"""Estimating a robot's parameters from a log of joint positions and torques.

The log (:func:`read_log`, through :func:`armgen.derive.motion_data.read_samples`): columns ``t`` (s, from 0),
``q<j>`` (rad or m) and ``tau<j>`` (N m or N), optional ``dq<j>``, ``ddq<j>``; where ``q_meas<j>`` columns are
present (armgen's sampled simulate CSV: what the encoders read) they replace ``q<j>``, and the velocities and
accelerations are then estimated. With ``dq<j>`` and ``ddq<j>`` given (and no ``q_meas``), the samples are used as they
are. A torque held over each sample (``torque="held"``; by default where ``q_meas`` columns are present: the sampled
CSV's commanded τ_k, held over [t_k, t_{k+1})) acts on average half a sample after t_k, so τ at t_k is taken as
(τ_{k−1} + τ_k)/2. Otherwise (:func:`condition`) the samples must be uniform in time (to 1 %), q and τ pass through
the same zero-phase filter — a 4th-order Butterworth low-pass run forwards and backwards (SciPy's ``filtfilt``: no
delay, gain |H|², −6 dB at the cut-off, by default 15 Hz) — dq and ddq are the central differences of the filtered
q, 3/cut-off seconds are cut off each end (where the filter and the differences see the edge), and the samples are
decimated to about 2.5× the cut-off.

The fit (:func:`least_squares`): the base regressor Y_b (:mod:`.base`) stacked over the samples, β by least squares
weighted per joint by 1/σ_j (σ_j the joint's residual RMS of an unweighted first pass), standard errors from the
Newey–West sandwich (:func:`sandwich`): the filtered residuals are correlated in time and across joints (the torque
noise low-passed; the encoder's quantisation differentiated twice, a residual whose power lies near the cut-off),
which the white-noise formula s² (W_wᵀ W_w)⁻¹ does not model (on the UR5 example it gave standard errors 2.5x the
spread of the estimates over torque-noise and encoder realisations; the sandwich over 10 samples, 4 cut-off periods,
1.0x).

The physically consistent full set that follows the fit is :mod:`.consistent`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armgen.derive.errors import InputError
from armgen.derive.identification.base import BaseParameters
from armgen.derive.identification.regressor import Regressor

DEFAULT_CUTOFF = 15.0      # Hz
FILTER_ORDER = 4
EDGE_PERIODS = 3.0         # cut-off periods cut from each end
DECIMATE_TO = 2.5          # x the cut-off: filtered noise ~1/(2 cut-off) apart is nearly uncorrelated
REVERSAL_PERIODS = 1.5     # cut-off periods around a velocity reversal
UNIFORM_TOL = 0.01
HAC_LAGS = 10              # samples (4 cut-off periods at 2.5x the cut-off): the sandwich's Bartlett window


@dataclass
class Log:
    """Samples ready for the regressor: ``t`` (N,), ``q``, ``dq``, ``ddq``, ``tau`` (N x n) and how they were
    obtained (``how``: one line)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    how: str
    origin: str = ""
    use: np.ndarray | None = None     # N x n: which joint equations the fit uses (None: all)

    def part(self, mask) -> "Log":
        use = None if self.use is None else self.use[mask]
        return Log(self.t[mask], self.q[mask], self.dq[mask], self.ddq[mask], self.tau[mask], self.how, self.origin,
                   use)


def read_log(source, n: int, *, field_name: str = "data"):
    """The table ``source`` (a CSV path, a DataFrame or rows) of a robot with ``n`` joints, validated:
    :class:`armgen.derive.motion_data.Samples`."""
    from armgen.derive.motion_data import read_samples
    required = [f"q{j}" for j in range(1, n + 1)] + [f"tau{j}" for j in range(1, n + 1)]
    optional = [f"{c}{j}" for c in ("dq", "ddq", "q_meas") for j in range(1, n + 1)]
    positional = [["t"] + required, ["t"] + required + [f"{c}{j}" for c in ("dq", "ddq") for j in range(1, n + 1)]]
    return read_samples(source, required, optional, base=None, field=field_name, positional=positional)


TORQUE = ("auto", "held", "sampled")


def check_torque(torque) -> str:
    """``torque`` if it is one of :data:`TORQUE`, else :class:`InputError` naming them."""
    if not (isinstance(torque, str) and torque in TORQUE):
        raise InputError(f"must be one of {', '.join(TORQUE)} (got {torque!r})", field="torque")
    return torque


def condition(samples, n: int, cutoff: float = DEFAULT_CUTOFF, smoothing=None, torque: str = "auto") -> Log:
    """The samples as a :class:`Log` (filtered, differentiated and decimated unless dq and ddq are given; see the
    module docstring). ``torque``: ``"sampled"`` (τ_k acts at t_k: a measured torque), ``"held"`` (τ_k is held
    over [t_k, t_{k+1}), as the commanded torque of armgen's sampled simulate CSV: its hold is centred half a sample
    later, so τ at t_k is taken as (τ_{k−1} + τ_k)/2) or ``"auto"`` (held where the log has ``q_meas`` columns,
    the sampled CSV's, else sampled). Raises :class:`InputError` for a constant joint, non-uniform sampling where
    filtering is needed, a cut-off at or above the Nyquist frequency, or too few samples left."""
    check_torque(torque)
    origin = samples.origin
    t = samples.t
    meas = all(samples.has(f"q_meas{j}") for j in range(1, n + 1))
    qname = "q_meas" if meas else "q"
    q = samples.stack([f"{qname}{j}" for j in range(1, n + 1)])
    tau = samples.stack([f"tau{j}" for j in range(1, n + 1)])
    held = torque == "held" or (torque == "auto" and meas)
    if held:
        # the mean of the held torques either side of t_k: the hold's half-sample delay undone (a sinc gain of
        # cos(π f dt), 1 − 5e-3 at 20 Hz and 1 kHz); without it a controller's torque jitter, filtered, is half a
        # sample late against q and biases the fit (UR5 example: 2.7e-3 of ‖β‖, 5 % on a base parameter)
        tau = np.concatenate([tau[:1], 0.5 * (tau[:-1] + tau[1:])])
    hold = "; tau held over each sample: the mean of the two torques either side of each sample" if held else ""
    for j in range(n):
        if np.ptp(q[:, j]) == 0.0:
            raise InputError(f"column '{qname}{j + 1}': joint {j + 1} does not move (constant {q[0, j]:g}): its "
                             "parameters cannot be identified", file=origin)
    given = all(samples.has(f"{c}{j}") for c in ("dq", "ddq") for j in range(1, n + 1))
    if given and not meas:
        dq = samples.stack([f"dq{j}" for j in range(1, n + 1)])
        ddq = samples.stack([f"ddq{j}" for j in range(1, n + 1)])
        return Log(t, q, dq, ddq, tau, "dq, ddq as given in the table (not filtered)" + hold, origin)
    if not (isinstance(cutoff, (int, float)) and math.isfinite(cutoff) and cutoff > 0):
        raise InputError(f"must be a positive frequency in Hz (got {cutoff!r})", field="cutoff")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.max(np.abs(steps - dt)) > UNIFORM_TOL * dt:
        k = int(np.argmax(np.abs(steps - dt))) + 1
        raise InputError(f"column 't': the samples must be uniform in time to filter them (step {steps[k - 1]:g} s "
                         f"at t = {t[k]:g} s, the median step is {dt:g} s); give dq<j> and ddq<j>, or resample",
                         file=origin)
    fs = 1.0 / dt
    if cutoff >= 0.5 * fs:
        raise InputError(f"must be below the Nyquist frequency {0.5 * fs:g} Hz of the {dt:g} s samples (got "
                         f"{cutoff:g} Hz)", field="cutoff")
    from scipy.signal import butter, filtfilt
    b, a = butter(FILTER_ORDER, cutoff / (0.5 * fs))
    edge = int(math.ceil(EDGE_PERIODS * fs / cutoff))
    step = max(1, int(fs // (DECIMATE_TO * cutoff)))
    need = 3 * max(2 * edge, 3 * (3 * max(len(a), len(b))))
    if len(t) < need:
        raise InputError(f"too short: {len(t)} samples, filtering at {cutoff:g} Hz needs at least {need} "
                         f"({need * dt:g} s at {dt:g} s)", file=origin)
    qf = filtfilt(b, a, q, axis=0)
    tauf = filtfilt(b, a, tau, axis=0)
    dq = np.gradient(qf, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    keep = np.arange(edge, len(t) - edge, step)
    # near a velocity reversal the filter smears the Coulomb friction's step in τ over its impulse response while
    # tanh(dq/smoothing) stays sharp: those joint equations are left out
    smooth = np.full(n, 0.01) if smoothing is None else np.asarray(smoothing, float)
    use = np.abs(dq) >= np.abs(ddq) * (REVERSAL_PERIODS / cutoff) + 5 * smooth
    how = (f"{qname} and tau through a zero-phase Butterworth low-pass (order {FILTER_ORDER}, forwards and "
           f"backwards, cut-off {cutoff:g} Hz); dq, ddq central differences; {edge} samples cut at each end; "
           f"every {step}. sample kept; joint equations within {REVERSAL_PERIODS:g}/cut-off of a velocity "
           "reversal left out" + hold)
    return Log(t[keep], qf[keep], dq[keep], ddq[keep], tauf[keep], how, origin, use[keep])


def fit_rows(log: Log, W: np.ndarray, y: np.ndarray, *, every: bool = False):
    """(W, y, each row's joint index, each row's sample index) for rows stacked over the log's samples (sample by
    sample, the joints within each), keeping the rows the fit uses (``log.use``; all with ``every``)."""
    n = log.q.shape[1]
    joint = np.tile(np.arange(n), len(log.t))
    sample = np.repeat(np.arange(len(log.t)), n)
    if log.use is None or every:
        return W, y, joint, sample
    rows = log.use.reshape(-1)
    return W[rows], y[rows], joint[rows], sample[rows]


def stacked_base(reg: Regressor, base: BaseParameters, log: Log, *, every: bool = False):
    """(Y_b stacked over the log's samples, τ stacked alike, each row's joint index, each row's sample index), the
    rows the fit uses (all with ``every``: :func:`fit_rows`)."""
    return fit_rows(log, base.columns(reg.stacked(log.q, log.dq, log.ddq)), log.tau.reshape(-1), every=every)


def not_excited(R: np.ndarray, tol: float = 1e-8) -> list[int]:
    """The base parameters (indices) that a stacked base regressor W = QR leaves undetermined, from its triangular
    factor ``R`` (the columns of R have W's norms and inner products): the zero columns, and the last pivots of a
    QR with column pivoting of the column-scaled R beyond its numerical rank (relative tolerance ``tol``)."""
    import scipy.linalg
    norms = np.linalg.norm(R, axis=0)
    zero = [int(k) for k in np.flatnonzero(norms <= 1e-300)]
    live = [k for k in range(R.shape[1]) if k not in zero]
    if not live:
        return zero
    Rp, piv = scipy.linalg.qr(R[:, live] / norms[live], mode="r", pivoting=True)
    d = np.abs(np.diag(Rp))
    rank = int(np.sum(d > tol * d[0]))
    return zero + sorted(live[int(p)] for p in piv[rank:])


@dataclass
class LeastSquares:
    """The weighted least-squares fit of the base parameters: ``beta``, standard errors ``se``, covariance ``cov``,
    per-joint residual RMS ``sigma`` (the weights' 1/σ), the number of rows ``rows``, and the weighted problem's
    triangular factor ``R`` with ``target`` = Qᵀ y_w and ``scale`` = ‖y_w‖² (‖W_w β − y_w‖² = ‖R β − target‖² +
    const, for :func:`consistent`)."""

    beta: np.ndarray
    se: np.ndarray
    cov: np.ndarray
    sigma: np.ndarray
    rows: int
    R: np.ndarray
    target: np.ndarray
    scale: float


def _qr_solve(W: np.ndarray, y: np.ndarray):
    """(β, R, Qᵀy, ‖y − Wβ‖²) of min ‖W β − y‖ by one Householder QR of [W | y] (R only: no Q is formed)."""
    import scipy.linalg
    r = W.shape[1]
    Ra = scipy.linalg.qr(np.column_stack([W, y]), mode="r", overwrite_a=True, check_finite=False)[0]
    R, target = Ra[:r, :r], Ra[:r, r]
    beta = scipy.linalg.solve_triangular(R, target, check_finite=False)
    return beta, R, target, float(Ra[r, r] ** 2) if Ra.shape[0] > r else 0.0


def unweighted(W: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(β, R) of the unweighted least squares (the first pass of :func:`least_squares`; R for :func:`not_excited`).
    β is meaningless where R is rank deficient."""
    import scipy.linalg
    r = W.shape[1]
    Ra = scipy.linalg.qr(np.column_stack([W, y]), mode="r", check_finite=False)[0]
    R = Ra[:r, :r]
    try:
        beta = scipy.linalg.solve_triangular(R, Ra[:r, r], check_finite=False)
    except np.linalg.LinAlgError:   # rank deficient: :func:`not_excited` names the columns
        beta = np.full(r, np.nan)
    return beta, R


def joint_rms(x: np.ndarray, joint: np.ndarray, n: int) -> np.ndarray:
    """The RMS of ``x`` per joint (rows' joint indices ``joint``)."""
    return np.array([np.sqrt(np.mean(x[joint == j] ** 2)) if np.any(joint == j) else 0.0 for j in range(n)])


def least_squares(W: np.ndarray, y: np.ndarray, joint: np.ndarray, n: int,
                  first: np.ndarray | None = None, sample: np.ndarray | None = None) -> LeastSquares:
    """β of y ≈ W β by two-pass weighted least squares (``joint``: each row's joint, ``n`` joints; module
    docstring); ``first``: the first pass's β when computed already (:func:`unweighted`); ``sample``: each row's
    sample index (consecutive samples equally spaced in time) for the standard errors (:func:`sandwich`), else
    rows are taken as uncorrelated."""
    import scipy.linalg
    M, r = W.shape
    beta = first if first is not None else _qr_solve(W, y)[0]
    sigma = joint_rms(y - W @ beta, joint, n)
    sigma = np.where(sigma > 0, sigma, max(float(np.max(sigma)), 1e-300))
    w = 1.0 / sigma[joint]
    beta, R, target, rss = _qr_solve(W * w[:, None], y * w)
    Rinv = scipy.linalg.solve_triangular(R, np.eye(r), check_finite=False)
    if sample is None:
        cov = rss / max(M - r, 1) * Rinv @ Rinv.T
    else:
        Ww = W * w[:, None]
        cov = sandwich(Ww, y * w - Ww @ beta, sample, Rinv, HAC_LAGS)
    sigma = joint_rms(y - W @ beta, joint, n)
    scale = float(target @ target) + rss
    return LeastSquares(beta, np.sqrt(np.maximum(np.diag(cov), 0.0)), cov, sigma, M, R, target, scale)


def sandwich(Ww: np.ndarray, e: np.ndarray, sample: np.ndarray, Rinv: np.ndarray, lags: int) -> np.ndarray:
    """The covariance of least squares β = (WᵀW)⁻¹ Wᵀ y with residuals ``e`` correlated within a sample (across
    joints) and over ``lags`` samples (Newey–West: the per-sample scores g_t = Σ_rows W_rowᵀ e_row, their
    autocovariances Bartlett-weighted, 1 − l/(lags + 1)); (WᵀW)⁻¹ = ``Rinv`` Rinvᵀ; scaled by M/(M − r)."""
    M, r = Ww.shape
    idx = sample - sample.min()
    G = np.zeros((int(idx.max()) + 1, r))
    np.add.at(G, idx, Ww * e[:, None])
    S = G.T @ G
    for lag in range(1, min(lags, len(G) - 1) + 1):
        C = G[lag:].T @ G[:-lag]
        S += (1.0 - lag / (lags + 1.0)) * (C + C.T)
    B = Rinv @ Rinv.T
    return M / max(M - r, 1) * B @ S @ B
