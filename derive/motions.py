"""Functions of time a study prescribes: the desired trajectory q_d(t) (rad) and the disturbance d(t) (N m).

Every kind is a :class:`Motion` with one interface, so every back end evaluates it the same way
(docs/motions.md):

- ``values(t)`` → array (3, n, len(t)): value, first and second time derivative (NumPy);
- ``expressions(t, data)`` → (value, first, second derivative), each an n-vector of CasADi MX, where ``data`` is
  the MX block of the loop's parameter vector p that holds :attr:`Motion.data` — a motion's numbers enter the
  generated C as data, never as literals, so the code does not depend on them;
- ``data``: those numbers (float64, flat); ``breakpoints``: the times where the second derivative jumps (CVODES is
  stopped and restarted there); ``fingerprint``: sha256 of what the motion is (cache keys, manifests).

The kinds:

- :class:`SinusoidSum`: per joint offset + Σ a·f(ω t + φ), f = sin or cos; closed form, no data.
- :class:`Piecewise`: a piecewise polynomial of degree ≤ 5 per joint on breaks t_0 < … < t_N, coefficients in
  ascending powers of the local time s = t − t_k. Quintic Hermite splines of recorded data, smoothing splines,
  quintic and trapezoidal point-to-point profiles, torque steps and torque logs are all this one form.
- :class:`MotionSum`: a sum of motions (a disturbance of sinusoids, noise, steps and a torque log).

The data block of a :class:`Piecewise` has a size that depends only on its *capacity* (the number of segments
rounded up to a power of two, at least :data:`MIN_CAPACITY`): breaks padded with t_N, coefficients padded with the
last segment's Taylor expansion at t_N, so that a new file of a similar length changes no generated code.
Evaluation finds the segment by binary search (CasADi's ``low``); outside [t_0, t_N] the first and last polynomials
are extended.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from math import comb

import numpy as np

#: coefficients per joint and segment of a :class:`Piecewise` (degree ≤ 5)
ORDER = 6
#: the smallest capacity of a :class:`Piecewise` (segments its data block holds)
MIN_CAPACITY = 16
#: numbers a data block holds at most (128 KB): CasADi's CVODES copies the whole parameter vector p at every
#: evaluation of the right-hand side, so a long table enters p a window at a time (:meth:`Piecewise.window`)
MAX_BLOCK = 16384


def capacity(segments: int, n: int = 1) -> int:
    """The segments a data block holds for ``segments`` segments of ``n`` joints: the next power of two, at least
    MIN_CAPACITY, at most what fits in MAX_BLOCK numbers (then the table enters p a window at a time)."""
    most = max(MIN_CAPACITY, 1 << max(0, MAX_BLOCK // (n * ORDER + 1)).bit_length() - 1)
    return min(max(MIN_CAPACITY, 1 << max(0, int(segments) - 1).bit_length()), most)


class Motion:
    """The interface of every function of time a study prescribes (module docstring)."""

    n: int

    @property
    def data(self) -> np.ndarray:
        """The numbers that enter the loop's p (empty for a closed-form motion)."""
        return np.zeros(0)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times (s) where the second derivative jumps."""
        return ()

    @property
    def end(self) -> float | None:
        """The last time (s) the motion is defined by its source (a file's or the waypoints' end), None if always."""
        return None

    @property
    def sinusoid_sums(self) -> tuple["SinusoidSum", ...]:
        """The sinusoid sums the motion is made of (for the frequency checks and the exported example)."""
        return ()

    @property
    def fingerprint(self) -> str:
        raise NotImplementedError

    def window(self, t0: float, t1: float) -> np.ndarray:
        """The data block (of :attr:`data`'s size) that evaluates the motion exactly on [t0, t1] (s)."""
        return self.data

    def window_edges(self, horizon: float) -> tuple[float, ...]:
        """Times in (0, horizon) where a run must change its data block (empty when one block holds it all)."""
        return ()

    def span(self, t0: float) -> float:
        """The latest t1 (s) such that one data block (:meth:`window`) holds [t0, t1]."""
        return math.inf

    @property
    def closed_form(self) -> bool:
        """Whether the motion has no data (the exported example then writes it in C)."""
        return self.data.size == 0

    def values(self, t) -> np.ndarray:
        raise NotImplementedError

    def expressions(self, t, data=None) -> tuple:
        raise NotImplementedError


@dataclass(frozen=True)
class Sinusoid:
    """amplitude·f(omega·t + phase), f = sin or cos; omega in rad/s."""

    amplitude: float
    omega: float
    phase: float = 0.0
    kind: str = "sin"


@dataclass(frozen=True)
class SinusoidSum(Motion):
    """Per joint: offset + Σ terms; ``joints[j]`` is the tuple of terms of joint j."""

    offsets: tuple[float, ...]
    joints: tuple[tuple[Sinusoid, ...], ...]
    field: str = ""      # the study field it came from, for messages ("" : ``<table>.joints``)

    @property
    def n(self) -> int:
        return len(self.offsets)

    @property
    def fingerprint(self) -> str:
        return _sha256(repr((self.offsets, self.joints)).encode())

    @property
    def sinusoid_sums(self) -> tuple["SinusoidSum", ...]:
        return (self,)

    def series(self, t, sin, cos, constant) -> tuple[list, list, list]:
        """The one formula of a sinusoid sum: per joint, its value, first and second time derivative at ``t``, with
        the ``sin`` and ``cos`` given (NumPy's on arrays, CasADi's on symbols) and ``constant`` making a number of
        ``t``'s kind. :meth:`values` and :meth:`expressions` are its NumPy and CasADi forms; the export's example
        writes the same sums term by term in C (``templates/export_main.c.j2``)."""
        vals, d1, d2 = [], [], []
        for j, terms in enumerate(self.joints):
            v, a, b = constant(self.offsets[j]), constant(0), constant(0)
            for s in terms:
                arg = s.omega * t + s.phase
                f, df = (sin(arg), cos(arg)) if s.kind == "sin" else (cos(arg), -sin(arg))
                v, a, b = v + s.amplitude * f, a + s.amplitude * s.omega * df, b - s.amplitude * s.omega**2 * f
            vals.append(v)
            d1.append(a)
            d2.append(b)
        return vals, d1, d2

    def values(self, t) -> np.ndarray:
        """Value, first and second time derivative at time(s) t (s): array (3, n, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.array(self.series(t, np.sin, np.cos, lambda c: np.full(t.shape, float(c))))

    def expressions(self, t, data=None) -> tuple:
        """Value, first and second time derivative at symbolic time ``t`` (CasADi MX or SX), each an n-vector
        (``data`` is unused: a sinusoid sum has none)."""
        import casadi as ca
        return tuple(ca.vertcat(*part) for part in self.series(t, ca.sin, ca.cos, type(t)))


@dataclass(frozen=True, eq=False)
class Piecewise(Motion):
    """A piecewise polynomial per joint (module docstring): ``breaks`` (N + 1,) strictly increasing (s),
    ``coefficients`` (N, n, ORDER) in ascending powers of s = t − breaks[k]; ``jumps``: the breaks where the
    second derivative is discontinuous; ``source``: what it was made from (for descriptions)."""

    breaks: np.ndarray
    coefficients: np.ndarray
    jumps: tuple[float, ...] = ()
    source: str = ""
    bounded: bool = True     # whether the motion ends at its last break (data, waypoints) or holds on (steps)
    path: str = ""           # the file it was read from ("" for none)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return int(self.coefficients.shape[1])

    @property
    def segments(self) -> int:
        return int(self.coefficients.shape[0])

    @property
    def capacity(self) -> int:
        return capacity(self.segments, self.n)

    @property
    def windowed(self) -> bool:
        """Whether the table is longer than one data block holds."""
        return self.segments > self.capacity

    @property
    def end(self) -> float | None:
        return float(self.breaks[-1]) if self.bounded else None

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return self.jumps

    @property
    def data(self) -> np.ndarray:
        """The first data block: [breaks padded to capacity + 1 with the block's last break; coefficients padded with
        its last segment's expansion there] (a table longer than a block: :meth:`window`)."""
        if "data" not in self._cache:
            out = self._block(0)
            out.setflags(write=False)
            self._cache["data"] = out
        return self._cache["data"]

    def _block(self, k0: int) -> np.ndarray:
        """The data block of segments k0 … k0 + capacity − 1 (fewer at the end: padded)."""
        cap, n = self.capacity, self.n
        k1 = min(self.segments, k0 + cap)
        br, co = self.breaks[k0:k1 + 1], self.coefficients[k0:k1]
        pad = cap - (k1 - k0)
        if pad:
            last = _shift(co[-1], float(br[-1] - br[-2]))
            br = np.concatenate([br, np.full(pad, br[-1])])
            co = np.concatenate([co, np.broadcast_to(last, (pad, n, ORDER))])
        return np.concatenate([br, co.ravel()])

    def _segment(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.segments - 1))

    def window(self, t0: float, t1: float) -> np.ndarray:
        """The data block that holds every segment [t0, t1] (s) touches (ValueError if more than one block holds)."""
        if not self.windowed:
            return self.data
        k0, k1 = self._segment(t0), self._segment(t1)
        if k1 - k0 + 1 > self.capacity:
            raise ValueError(f"[{t0:g}, {t1:g}] s spans {k1 - k0 + 1} segments, more than a block's {self.capacity}")
        return self._block(max(0, min(k0, self.segments - self.capacity)))

    def window_edges(self, horizon: float) -> tuple[float, ...]:
        if not self.windowed:
            return ()
        stride = self.capacity - 2      # each block has a segment of margin on both sides of its window
        edges = self.breaks[stride::stride]
        return tuple(float(e) for e in edges if 0.0 < e < horizon)

    def span(self, t0: float) -> float:
        if not self.windowed:
            return math.inf
        k0 = self._segment(t0)
        return float(self.breaks[min(self.segments, k0 + self.capacity - 1)])

    @property
    def fingerprint(self) -> str:
        if "sha" not in self._cache:
            h = hashlib.sha256(np.ascontiguousarray(self.breaks, dtype="<f8").tobytes())
            h.update(np.ascontiguousarray(self.coefficients, dtype="<f8").tobytes())
            h.update(repr(tuple(self.jumps)).encode())
            self._cache["sha"] = h.hexdigest()
        return self._cache["sha"]

    def __eq__(self, other) -> bool:
        return isinstance(other, Piecewise) and self.fingerprint == other.fingerprint

    def __hash__(self) -> int:
        return hash(self.fingerprint)

    def values(self, t) -> np.ndarray:
        """Value, first and second time derivative at time(s) t (s): array (3, n, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.segments - 1)
        s = (t - self.breaks[k])[:, None]
        c = self.coefficients[k]                      # (T, n, ORDER)
        return np.array([x.T for x in horner(lambda i: c[..., i], s)])

    def expressions(self, t, data) -> tuple:
        """Value, first and second derivative at MX time ``t`` from the MX ``data`` block (:attr:`data`'s layout):
        the segment by binary search, then Horner's rule on its coefficients."""
        import casadi as ca
        cap, n = self.capacity, self.n
        breaks = data[0:cap + 1]
        k = ca.low(breaks, t, {"lookup_mode": "binary"})
        s = t - breaks[k]
        c = ca.reshape(data[cap + 1:][k * (n * ORDER) + ca.DM(range(n * ORDER))], ORDER, n).T   # n x ORDER
        return horner(lambda i: c[:, i], s)


@dataclass(frozen=True)
class MotionSum(Motion):
    """The sum of ``parts`` (each a motion of n joints); its data is the parts' data, concatenated."""

    parts: tuple[Motion, ...]

    @property
    def n(self) -> int:
        return self.parts[0].n

    @property
    def data(self) -> np.ndarray:
        return np.concatenate([p.data for p in self.parts]) if self.parts else np.zeros(0)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(sorted({b for p in self.parts for b in p.breakpoints}))

    @property
    def end(self) -> float | None:
        ends = [p.end for p in self.parts if p.end is not None]
        return min(ends) if ends else None

    @property
    def sinusoid_sums(self) -> tuple[SinusoidSum, ...]:
        return tuple(s for p in self.parts for s in p.sinusoid_sums)

    @property
    def fingerprint(self) -> str:
        return _sha256("+".join(p.fingerprint for p in self.parts).encode())

    def values(self, t) -> np.ndarray:
        return sum(p.values(t) for p in self.parts)

    def window(self, t0: float, t1: float) -> np.ndarray:
        blocks = [p.window(t0, t1) for p in self.parts]
        return np.concatenate(blocks) if blocks else np.zeros(0)

    def window_edges(self, horizon: float) -> tuple[float, ...]:
        return tuple(sorted({e for p in self.parts for e in p.window_edges(horizon)}))

    def span(self, t0: float) -> float:
        return min((p.span(t0) for p in self.parts), default=math.inf)

    def expressions(self, t, data=None) -> tuple:
        out, at = None, 0
        for p in self.parts:
            size = p.data.size
            e = p.expressions(t, data[at:at + size] if size else None)
            out = e if out is None else tuple(a + b for a, b in zip(out, e))
            at += size
        return out


def horner(coefficient, s) -> tuple:
    """The one formula of a piecewise polynomial: value, first and second derivative of Σ_i c_i s^i (i < ORDER) by
    Horner's rule, ``coefficient(i)`` giving c_i — NumPy arrays in :meth:`Piecewise.values`, CasADi columns in
    :meth:`Piecewise.expressions`."""
    top = coefficient(ORDER - 1)
    v, d1, d2 = top, (ORDER - 1) * top, (ORDER - 1) * (ORDER - 2) * top
    for i in range(ORDER - 2, -1, -1):
        c = coefficient(i)
        v = v * s + c
        if i >= 1:
            d1 = d1 * s + i * c
        if i >= 2:
            d2 = d2 * s + i * (i - 1) * c
    return v, d1, d2


def _sha256(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def _shift(c: np.ndarray, h: float) -> np.ndarray:
    """Coefficients (…, ORDER) of p(s + h) in powers of s, for p with coefficients ``c``."""
    out = np.zeros_like(c)
    for j in range(ORDER):
        out[..., j] = sum(comb(i, j) * c[..., i] * h ** (i - j) for i in range(j, ORDER))
    return out


# ---------------------------------------------------------------------------------------------- constructors
def hermite_quintic(t: np.ndarray, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, source: str = "",
                    path: str = "") -> Piecewise:
    """The quintic Hermite spline through samples (t (N+1,), q, dq, ddq (N+1, n)): on each segment the quintic
    with the given value, slope and curvature at both ends (C² everywhere, exact for a quintic)."""
    t = np.asarray(t, dtype=float)
    h = np.diff(t)[:, None]
    q0, q1, v0, v1, a0, a1 = q[:-1], q[1:], dq[:-1], dq[1:], ddq[:-1], ddq[1:]
    c = np.zeros((len(h), q.shape[1], ORDER))
    c[..., 0], c[..., 1], c[..., 2] = q0, v0, a0 / 2
    # the end conditions p(h) = q1, p'(h) = v1, p''(h) = a1 solved for c3, c4, c5
    r0 = q1 - (q0 + v0 * h + a0 * h**2 / 2)
    r1 = v1 - (v0 + a0 * h)
    r2 = a1 - a0
    c[..., 3] = (20 * r0 - 8 * r1 * h + r2 * h**2) / (2 * h**3)
    c[..., 4] = (-15 * r0 + 7 * r1 * h - r2 * h**2) / h**4
    c[..., 5] = (12 * r0 - 6 * r1 * h + r2 * h**2) / (2 * h**5)
    return Piecewise(t, c, (), source, path=path)


def smoothing_cubic(t: np.ndarray, q: np.ndarray, cutoff: float, source: str = "", path: str = "") -> Piecewise:
    """A cubic smoothing spline per joint (C²) whose frequency response is 1/(1 + (f/cutoff)⁴): the penalty
    λ ∫ q''² with λ = 1/(h (2π cutoff)⁴), h the mean sample spacing (s), cutoff in Hz. Differencing data twice
    would amplify its rounding by 1/h²; the spline passes frequencies below the cut-off and damps those above as
    f⁻⁴."""
    from scipy.interpolate import PPoly, make_smoothing_spline
    t = np.asarray(t, dtype=float)
    h = float(np.mean(np.diff(t)))
    lam = 1.0 / (h * (2 * math.pi * cutoff) ** 4)
    c = np.zeros((len(t) - 1, q.shape[1], ORDER))
    for j in range(q.shape[1]):
        pp = PPoly.from_spline(make_smoothing_spline(t, q[:, j], lam=lam))
        keep = np.flatnonzero(np.diff(pp.x) > 0)            # the spline's real segments, in order
        x, cc = pp.x[keep], pp.c[:, keep]                    # cc: (4, segments), descending powers
        if x.size != len(t) - 1 or not np.allclose(x, t[:-1], rtol=0, atol=1e-12 * max(1.0, abs(t[-1]))):
            raise ValueError("the smoothing spline's knots are not the samples")  # pragma: no cover
        c[:, j, :4] = cc[::-1].T
    return Piecewise(t, c, (), source, path=path)


def linear(t: np.ndarray, y: np.ndarray, source: str = "", path: str = "") -> Piecewise:
    """Linear interpolation of samples (t (N+1,), y (N+1, n)): continuous, its slope jumps at the samples."""
    t = np.asarray(t, dtype=float)
    c = np.zeros((len(t) - 1, y.shape[1], ORDER))
    c[..., 0] = y[:-1]
    c[..., 1] = np.diff(y, axis=0) / np.diff(t)[:, None]
    return Piecewise(t, c, (), source, path=path)


def steps(times, sizes, n: int, source: str = "steps") -> Piecewise:
    """Torque steps: from ``times[i]`` (s) on, ``sizes[i]`` (N m per joint) is added; zero before the first."""
    times = np.asarray(times, dtype=float)
    sizes = np.asarray(sizes, dtype=float).reshape(len(times), n)
    t = np.concatenate([[0.0], np.unique(times[times > 0.0])])      # the breaks: 0 and every step time after it
    c = np.zeros((len(t), n, ORDER))
    c[..., 0] = [sizes[times <= tk].sum(axis=0) for tk in t]       # the level from each break on
    return Piecewise(np.append(t, t[-1] + 1.0), c, tuple(float(x) for x in t[1:]), source, bounded=False)


#: peak velocity and acceleration of the quintic 10τ³ − 15τ⁴ + 6τ⁵ over a move Δ of duration T: 15/8 Δ/T and
#: 10/√3 Δ/T²
QUINTIC_PEAK_VELOCITY = 15 / 8
QUINTIC_PEAK_ACCELERATION = 10 / math.sqrt(3)


def quintic_waypoints(times, points, source: str = "waypoints") -> Piecewise:
    """Quintic segments between waypoints (``points`` (K, n) rad at ``times`` (K,) s), each with zero velocity and
    acceleration at both ends (C²: no breakpoints)."""
    times, points = np.asarray(times, dtype=float), np.asarray(points, dtype=float)
    T = np.diff(times)[:, None]
    D = np.diff(points, axis=0)
    c = np.zeros((len(T), points.shape[1], ORDER))
    c[..., 0] = points[:-1]
    c[..., 3], c[..., 4], c[..., 5] = 10 * D / T**3, -15 * D / T**4, 6 * D / T**5
    return Piecewise(times, c, (), source)


def quintic_durations(points, velocity, acceleration) -> np.ndarray:
    """The shortest duration of each quintic segment (s) whose peak |dq| and |ddq| stay within the per-joint
    ``velocity`` and ``acceleration`` limits (None: that limit is not used; at least one is needed)."""
    D = np.abs(np.diff(np.asarray(points, dtype=float), axis=0))
    need = np.zeros(D.shape)
    if velocity is not None:
        need = np.maximum(need, QUINTIC_PEAK_VELOCITY * D / velocity)
    if acceleration is not None:
        need = np.maximum(need, np.sqrt(QUINTIC_PEAK_ACCELERATION * D / acceleration))
    return need.max(axis=1)


def trapezoidal_durations(points, velocity, acceleration) -> tuple[np.ndarray, np.ndarray]:
    """The shortest synchronised trapezoidal segments: (durations T, blend times tb), s, such that every joint's
    cruise velocity |D|/(T − tb) ≤ its velocity limit and acceleration |D|/(tb (T − tb)) ≤ its limit."""
    D = np.abs(np.diff(np.asarray(points, dtype=float), axis=0))
    Ts, tbs = [], []
    for d in D:
        vneed = float(np.max(d / velocity)) if velocity is not None else 0.0
        aneed = float(np.max(d / acceleration)) if acceleration is not None else 0.0

        def ok(T):
            tb = min(T / 2, T - vneed)
            return tb > 0 and tb * (T - tb) >= aneed * (1 - 1e-12), tb

        lo, hi = vneed, max(2 * vneed, 2 * math.sqrt(aneed), 1e-9)
        while not ok(hi)[0]:
            hi *= 2
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(mid)[0] else (mid, hi)
        Ts.append(hi)
        tbs.append(ok(hi)[1])
    return np.array(Ts), np.array(tbs)


def trapezoidal_waypoints(times, points, blends, source: str = "waypoints") -> Piecewise:
    """Trapezoidal-velocity segments between waypoints: per segment an acceleration phase of ``blends[i]`` s, a
    cruise and a deceleration of the same length, every joint synchronised; velocity zero at each waypoint. The
    second derivative jumps at each phase boundary (breakpoints)."""
    times, points = np.asarray(times, dtype=float), np.asarray(points, dtype=float)
    n = points.shape[1]
    breaks, coeffs = [], []
    for i in range(len(times) - 1):
        t0, T, tb, q0, D = times[i], times[i + 1] - times[i], float(blends[i]), points[i], points[i + 1] - points[i]
        V = D / (T - tb)
        a = V / tb
        pieces = [(t0, q0, np.zeros(n), a),
                  (t0 + tb, q0 + a * tb**2 / 2, V, np.zeros(n)),
                  (t0 + T - tb, points[i + 1] - a * tb**2 / 2, V, -a)]
        if T - 2 * tb <= 1e-12 * T:          # a triangle: no cruise
            pieces = [pieces[0], pieces[2]]
        for tk, qk, vk, ak in pieces:
            c = np.zeros((n, ORDER))
            c[:, 0], c[:, 1], c[:, 2] = qk, vk, ak / 2
            breaks.append(tk)
            coeffs.append(c)
    breaks.append(times[-1])
    jumps = tuple(float(b) for b in breaks[1:-1])
    return Piecewise(np.array(breaks), np.array(coeffs), jumps, source)


def band_limited_noise(std, cutoff: float, seed: int, n: int, components: int) -> SinusoidSum:
    """Seeded band-limited noise per joint: ``components`` sinusoids at frequencies cutoff·k/components (Hz),
    k = 1 … components, each of amplitude std_j·√(2/components) (so its RMS is ``std`` N m) and a phase drawn
    uniformly from [0, 2π) by NumPy's PCG64 generator seeded with ``seed`` (the same d(t) on every machine)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    phases = rng.uniform(0.0, 2 * math.pi, size=(n, components))
    joints = []
    for j in range(n):
        a = float(std[j]) * math.sqrt(2.0 / components)
        joints.append(tuple(Sinusoid(a, 2 * math.pi * cutoff * (k + 1) / components, float(phases[j, k]), "sin")
                            for k in range(components)) if a != 0.0 else ())
    return SinusoidSum(tuple(0.0 for _ in range(n)), tuple(joints), "disturbance.noise.cutoff")


def closed_form_sum(motion: Motion) -> SinusoidSum | None:
    """``motion`` as one sinusoid sum (its sums' terms joined per joint, offsets added) when it is made of sinusoid
    sums only, else None: the exported example writes such a motion in C."""
    sums = motion.sinusoid_sums
    if not motion.closed_form or not sums or (len(sums) == 1 and sums[0] is motion):
        return motion if isinstance(motion, SinusoidSum) else None
    offsets = tuple(sum(s.offsets[j] for s in sums) for j in range(motion.n))
    return SinusoidSum(offsets, tuple(tuple(t for s in sums for t in s.joints[j]) for j in range(motion.n)))
