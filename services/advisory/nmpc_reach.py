"""Kinematic reach of the NMPC's model: how far the vehicle can (or must) go (pure, no CasADi).

The OCP of eq. ProbFormulation is, kinematically, a triple integrator (s, v, a) driven by the
jerk j with ``j_min <= j <= j_max``, ``a_lo <= a <= a_hi`` (the force limits divided by the mass,
made speed-independent on the safe side, and a_max) and ``v >= 0``, with the jerk held constant
over each interval of dt. The state-constraint generator ("Red Check" / "Green Check", flow
charts FlowChart_SC_3/4) uses two *witness* trajectories of exactly that discrete model:

- `stop_witness`: the fastest stop that the grid allows — brake with a constant jerk down to a
  peak deceleration, hold it, release with a constant jerk so that v and a reach zero together,
  each phase a whole number of intervals (the continuous time-optimal stop, `stop_distance_m`,
  with its phase durations rounded up and the peak recomputed so that it lands exactly on v = 0);
- `go_witness`: the fastest progress — a constant jerk (<= j_max) to a_hi in a whole number of
  intervals, then a_hi.

Both satisfy every constraint of the OCP except the position bounds, so they prove (or refute)
that a bound can be met, and a bound relaxed to a witness keeps the OCP feasible.

`project_accel` moves a measured acceleration into the set from which the discrete-time OCP is
feasible at all (a braking vehicle close to rest cannot release its brake before v < 0 with a
bounded jerk): a documented choice, applied before every solve.

Units: m, s, m/s, m/s², m/s³.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Limits:
    """Kinematic limits of the OCP (all finite): jerk j_min < 0 < j_max (m/s³), acceleration
    a_lo < 0 < a_hi (m/s²)."""

    j_min: float
    j_max: float
    a_lo: float
    a_hi: float

    def __post_init__(self) -> None:
        if not (self.j_min < 0.0 < self.j_max):
            raise ValueError(f"need j_min < 0 < j_max, got {self.j_min}, {self.j_max}")
        if not (self.a_lo < 0.0 < self.a_hi):
            raise ValueError(f"need a_lo < 0 < a_hi, got {self.a_lo}, {self.a_hi}")


def _advance(v: float, a: float, j: float, t: float) -> tuple[float, float, float]:
    """Distance, final speed and final acceleration after `t` s of constant jerk `j`."""
    return v * t + a * t * t / 2.0 + j * t**3 / 6.0, v + a * t + j * t * t / 2.0, a + j * t


def _stop_phases(v0: float, a0: float, lim: Limits) -> list[tuple[float, float]]:
    """(jerk, duration) phases of the fastest jerk-limited stop from (v0, a0), see module doc."""
    if v0 < 0.0:
        raise ValueError(f"v0 must be >= 0, got {v0}")
    j1, j2 = -lim.j_min, lim.j_max
    a0 = max(a0, lim.a_lo)
    if a0 < 0.0 and v0 <= a0 * a0 / (2.0 * j2):
        # Release at once: v(t) = v0 + a0 t + j2 t²/2 reaches 0 at the smaller root.
        disc = a0 * a0 - 2.0 * j2 * v0
        return [(j2, (-a0 - math.sqrt(max(disc, 0.0))) / j2)]
    # Peak deceleration of the triangular profile: v0 + (a0² - ap²)/(2 j1) - ap²/(2 j2) = 0.
    ap = -math.sqrt((v0 + a0 * a0 / (2.0 * j1)) / (1.0 / (2.0 * j1) + 1.0 / (2.0 * j2)))
    hold = 0.0
    if ap < lim.a_lo:
        ap = lim.a_lo
        dv1 = (a0 * a0 - ap * ap) / (2.0 * j1)
        dv3 = -ap * ap / (2.0 * j2)
        hold = max(-(v0 + dv1 + dv3) / ap, 0.0)
    return [(-j1, (a0 - ap) / j1), (0.0, hold), (j2, -ap / j2)]


def min_progress_m(v0: float, a0: float, tau: float, lim: Limits) -> float:
    """Shortest distance covered in `tau` s (inf allowed) from speed `v0` >= 0 and acceleration
    `a0`, following the fastest stop and then standing still, m.

    If the vehicle brakes so hard that it cannot release before stopping
    (v0 < a0² / (2 j_max), a0 < 0), the release starts at once (the state is outside the OCP's
    feasible set; see `project_accel`).
    """
    dist, v, a = 0.0, v0, max(a0, lim.a_lo)
    left = tau
    for jerk, dur in _stop_phases(v0, a0, lim):
        if left <= 0.0:
            break
        step = min(dur, left)
        if step <= 0.0:
            continue
        d, v, a = _advance(v, a, jerk, step)
        dist += d
        left -= step
    return dist


def stop_distance_m(v0: float, a0: float, lim: Limits) -> float:
    """Shortest distance to rest (v = 0, a = 0) from speed `v0` >= 0 and acceleration `a0`, m."""
    return min_progress_m(v0, a0, math.inf, lim)


def max_progress_m(v0: float, a0: float, tau: float, lim: Limits) -> float:
    """Farthest distance covered in `tau` s from (v0, a0): j_max until a_hi, then a_hi, m."""
    if tau <= 0.0:
        return 0.0
    a0 = min(a0, lim.a_hi)
    t1 = min(tau, (lim.a_hi - a0) / lim.j_max)
    d1, v, a = _advance(v0, a0, lim.j_max, t1)
    d2, v, _ = _advance(v, a, 0.0, tau - t1)
    return d1 + d2


def recoverable_min_accel(v0: float, j_max: float, dt: float) -> float:
    """Lowest acceleration (<= 0) from which the dt-switched jerk can bring a back to 0 before
    the speed `v0` turns negative, m/s².

    With a whole number n of steps of uniform jerk from a0 to 0, v_n = v0 + a0·n·dt/2 and
    n·dt <= -a0/j_max + dt; requiring v_n >= 0 gives a0²/(2 j_max) - a0·dt/2 - v0 <= 0.
    """
    v0 = max(v0, 0.0)
    return j_max * (dt / 2.0 - math.sqrt(dt * dt / 4.0 + 2.0 * v0 / j_max))


def project_accel(a0: float, v0: float, lim: Limits, dt: float) -> float:
    """`a0` moved into ``[max(a_lo, recoverable_min_accel), a_hi]``, m/s² (see module doc)."""
    lo = max(lim.a_lo, recoverable_min_accel(v0, lim.j_max, dt))
    return min(max(a0, lo), lim.a_hi)


@dataclass(frozen=True, slots=True)
class Witness:
    """A trajectory of the discrete model at the nodes k = 0..N: s relative to s0 (m), v (m/s),
    a (m/s²), and the jerk of each interval (m/s³)."""

    s: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray


def integrate(v0: float, a0: float, jerk: FloatArray, dt: float) -> Witness:
    """Exact integration of a piecewise-constant jerk from (s=0, v0, a0) over intervals dt."""
    a = np.concatenate(([a0], a0 + dt * np.cumsum(jerk)))
    dv = a[:-1] * dt + jerk * (dt * dt / 2.0)
    v = np.concatenate(([v0], v0 + np.cumsum(dv)))
    ds = v[:-1] * dt + a[:-1] * (dt * dt / 2.0) + jerk * (dt**3 / 6.0)
    s = np.concatenate(([0.0], np.cumsum(ds)))
    return Witness(s, v, a, jerk)


def _steps(t: float, dt: float) -> int:
    return max(0, math.ceil(t / dt - 1e-9))


def _three_phase(v0: float, a0: float, lim: Limits, dt: float) -> FloatArray | None:
    """The jerk of each interval of a grid-aligned brake-hold-release stop landing exactly on
    v = a = 0, or None if no such schedule respects the limits."""
    phases = _stop_phases(v0, a0, lim)
    if len(phases) == 1:
        return None
    (_, t1), (_, t2), (_, t3) = phases
    n1, n2, n3 = max(_steps(t1, dt), 1), _steps(t2, dt), max(_steps(t3, dt), 1)
    for _ in range(12):
        ap = -(v0 + a0 * n1 * dt / 2.0) / (dt * ((n1 + n3) / 2.0 + n2))
        j1 = (ap - a0) / (n1 * dt)
        j3 = -ap / (n3 * dt)
        if ap > 1e-12:
            return None
        if ap < lim.a_lo - 1e-12:
            n2 += 1
        elif j1 < lim.j_min - 1e-12:
            n1 += 1
        elif j1 > lim.j_max + 1e-12:
            if n2 == 0:
                return None
            n2 -= 1  # rounding up left too much time: hold one interval less
        elif j3 > lim.j_max + 1e-12:
            n3 += 1
        else:
            jerk = np.zeros(n1 + n2 + n3)
            jerk[:n1] = j1
            jerk[n1 + n2 :] = j3
            return jerk
    return None


def stop_witness(v0: float, a0: float, lim: Limits, dt: float, n: int) -> Witness | None:
    """The fastest grid-aligned stop from (v0, a0) over n intervals (see module doc), or None
    for a state outside `project_accel`'s set.

    When no brake-hold-release schedule lands exactly on v = 0 (already braking at the limit,
    or so hard close to rest that the release alone nearly stops the vehicle), the current
    deceleration is held for as many whole intervals as leave a speed >= 0 after the release
    (the uniform jerk bringing a to 0 in the fewest whole intervals), and the stop from that
    small speed follows.
    """
    if v0 <= 0.0 and a0 <= 0.0:
        return integrate(0.0, 0.0, np.zeros(n), dt)
    jerk = _three_phase(v0, a0, lim, dt)
    if jerk is None:
        if a0 >= 0.0:
            return None
        n_rel = max(_steps(-a0 / lim.j_max, dt), 1)
        n_hold = math.floor((v0 / -a0 - n_rel * dt / 2.0) / dt + 1e-9)
        if n_hold < 0:
            return None
        first = np.concatenate((np.zeros(n_hold), np.full(n_rel, -a0 / (n_rel * dt))))
        after = integrate(v0, a0, first, dt)
        v1 = max(float(after.v[-1]), 0.0)
        rest = _three_phase(v1, 0.0, lim, dt) if v1 > 1e-9 else np.zeros(0)
        if rest is None:
            return None
        jerk = np.concatenate((first, rest))
    full = np.zeros(max(n, jerk.shape[0]))
    full[: jerk.shape[0]] = jerk
    w = integrate(v0, a0, full[:n], dt)
    w.v[w.v < 0.0] = 0.0  # round-off at the end of the release
    return w


def go_witness(v0: float, a0: float, lim: Limits, dt: float, n: int) -> Witness:
    """The fastest grid-aligned progress from (v0, a0) over n intervals (see module doc)."""
    a0 = min(a0, lim.a_hi)
    jerk = np.zeros(n)
    n1 = _steps((lim.a_hi - a0) / lim.j_max, dt)
    if n1 > 0:
        jerk[: min(n1, n)] = (lim.a_hi - a0) / (n1 * dt)
    return integrate(v0, a0, jerk, dt)
