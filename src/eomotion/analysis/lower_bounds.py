r"""Energy bounds: a least loss that no motion within the limits can beat.

The loss of a motion (energy without the standby term ``c0``, which is the same for every
motion of a window) is

``L = ∫ (c1 v² + c2 a v + c3 a²) dt``,  and since ``a v = d(v²/2)/dt``,
``∫ c2 a v dt = c2 (v_T² − v_0²)/2`` exactly.

**The relaxation** (:func:`window_bound`). Put nodes ``0 = t_0 < t_1 < … < t_N = T`` on the
window (a coarse, non-uniform grid with a node exactly at every scored instant: the hit or the
deadline, and the window's end) and take the motion's positions and velocities at the nodes,
``(y_k, v_k)``, as the variables. For *any* motion (any integrable acceleration: the 1 kHz
loop's zero-order holds included), over node interval ``k`` of length ``h``:

1. *Cost.* ``∫ (c1 v² + c3 a²) dt ≥ Q_h(y_k, v_k, y_{k+1}, v_{k+1})``, the least value of that
   integral over **all** motions with these end states and no limit at all. ``Q_h`` is a convex
   quadratic form (the partial minimum of a convex quadratic over an affine set); the minimiser
   solves the Euler–Lagrange equation ``c3 y'''' = c1 y''``, so it lies in
   ``span{1, t, cosh ωt, sinh ωt}`` with ``ω = √(c1/c3)``, and ``Q_h`` follows from that 4-term
   basis (:func:`interval_form`; Gauss–Legendre quadrature of entire functions, exact to
   rounding). Where the basis would be ill-conditioned (``ωh > 5``, or ``c3 = 0``) the weaker
   form of Cauchy–Schwarz is used instead: ``∫ v² ≥ (Δy)²/h`` and ``∫ a² ≥ (Δv)²/h``.
   Both need ``c1, c3 ≥ 0`` (validated).
2. *Necessary conditions of the limits* (any motion with ``|a| ≤ â``, ``|v| ≤ v̂``,
   ``|y| ≤ ŷ``): ``|v_k| ≤ v̂``, ``|y_k| ≤ ŷ``, ``|v_{k+1} − v_k| ≤ â h``, and
   ``|y_{k+1} − y_k − h (v_k + v_{k+1})/2| ≤ â h²/4`` — the velocity is squeezed between
   ``v_k ± â s`` and ``v_{k+1} ± â (h − s)``, so the displacement differs from the trapezoid
   by at most ``â h²/4 − (Δv)²/(4â) ≤ â h²/4``.
3. *Scoring conditions*, exactly as scored: fixed start state; the scored position
   ``y(t_s) ∈ [lo, hi]`` at the scored node ``t_s`` at any velocity; the end state in a box.

The node values of any admissible motion satisfy 2–3, and their cost 1 (plus the exact ``c2``
term) is at most the motion's loss; so the minimum of this convex QP is ``≤`` the least loss of
any admissible motion, **at any grid**. A finer grid only tightens it (the bound is exact when
no limit is active inside an interval: a single interval reproduces the analytic cosh optimum).
The QP is solved by DAQP (dense, ``2N`` variables); the reported value is recomputed from the
solution (a sum of non-negative terms). DAQP's primal tolerance (1e-9) can only loosen the
constraints, i.e. lower the value; its dual tolerance (1e-12) moves the value by far less than
1e-9 kJ. If ``c2 < 0`` the ``c2 v_T²/2`` term is replaced by its least value over the end box.

**Reachability** (:func:`reach_interval`). From a start that can stop inside the stroke, the
positions reachable at time ``T`` under ``â``, ``v̂`` while staying able to stop inside the
stroke (a point ``p`` passed at speed ``v`` towards the stroke end needs
``v² ≤ 2â(ŷ − |p|)``) form an interval (the admissible motions are a convex set). Its upper end
is the position at ``T`` of the time-optimal motion to rest at ``+ŷ``: any motion has
``v(t) ≤ min(v_0 + ât, v̂, v_T + â(T − t))`` and ``v_T ≤ √(2â(ŷ − y_T))``, and that motion meets
both with equality. The lower end mirrors it. A scored band ``[lo, hi]`` at ``T`` can be met iff
it meets this interval; the rally counts exactly these hits as missed by the bound
(:func:`eomotion.badminton.rally.bound_run`).

:func:`cosh_bound` is the closed form for the rest-to-rest move with no limit active; it is an
upper bound of the relaxation of the same move and the oracle of the tests.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.errors import InputError
from eomotion.core.power import PowerModel

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)
_EXACT_MAX_WH = 5.0  # ωh above which the Cauchy–Schwarz form replaces the exact one
DEFAULT_STEP = 0.05
"""Default initial node spacing of the relaxation [s]."""
MIN_STEP = 0.005
"""Default smallest node spacing of a refinement [s]."""
MAX_INTERVALS = 400
"""Intervals of the initial grid at most (longer windows get a coarser grid); refinement stops
at three times this."""
REST_TOL_V = 1e-3
"""Speed below which ``move`` counts the axis at rest at the window's end [m/s]."""


# -- the analytic optimum ---------------------------------------------------------------------

def _x_minus_tanh(x: float) -> float:
    """``x − tanh(x)`` without cancellation (series below 0.1)."""
    if x < 0.1:
        x2 = x * x
        return x * x2 * (1 / 3 - x2 * (2 / 15 - x2 * (17 / 315 - x2 * 62 / 2835)))
    return x - math.tanh(x)


def cosh_bound(power: PowerModel, distance: float, duration: float
               ) -> tuple[float, float, float]:
    """The unconstrained rest-to-rest optimum of ``∫(c1 v² + c3 a²) dt``.

    ``J* = c1 D² / (T − (2/ω) tanh(ωT/2))`` with ``ω = √(c1/c3)``; peaks
    ``a = Kω tanh(ωT/2)``, ``v = K(1 − sech(ωT/2))``, ``K = D / (T − (2/ω) tanh(ωT/2))``.

    Parameters
    ----------
    power : PowerModel
        Needs ``c1 > 0`` and ``c3 > 0``.
    distance : float
        Move length ``D`` [m] (its sign is ignored).
    duration : float
        Move time ``T`` [s], > 0.

    Returns
    -------
    (float, float, float)
        ``(J* [kJ], a_peak [m/s²], v_peak [m/s])``. For a duration so short that the
        denominator underflows to 0, ``(inf, inf, inf)`` (no finite motion).
    """
    d = abs(_checks.finite("distance", distance))
    duration = _checks.positive("duration", duration)
    if d == 0.0:
        return 0.0, 0.0, 0.0
    if not (power.c3 > 0.0 and power.c1 > 0.0):
        raise _checks.InputError("power", message="the cosh bound needs c1 > 0 and c3 > 0")
    w = math.sqrt(power.c1 / power.c3)
    x = w * duration / 2.0
    denom = (2.0 / w) * _x_minus_tanh(x)  # = T − (2/ω) tanh(ωT/2) > 0
    if not denom > 0.0:
        return math.inf, math.inf, math.inf
    k = d / denom
    sech = 2.0 * math.exp(-x) / (1.0 + math.exp(-2.0 * x))  # no overflow for large x
    one_minus_sech = 2.0 * math.sinh(x / 2) ** 2 * sech if x < 1.0 else 1.0 - sech
    return power.c1 * d * d / denom, k * w * math.tanh(x), k * one_minus_sech


# -- reachability ------------------------------------------------------------------------------

def _max_position(axis: Axis, y0: float, v0: float, t: float) -> float:
    """Largest position at ``t`` [m]: the time-optimal motion to rest at ``+ŷ``."""
    a, vm, wall = axis.amax, axis.vmax, axis.ymax
    d = max(wall - y0, 0.0)
    if v0 > 0.0:
        d = max(d, v0 * v0 / (2.0 * a))  # a start that cannot stop inside: stop when it can
        wall = y0 + d
    vp = math.sqrt(max((2.0 * a * d + v0 * v0) / 2.0, 0.0))
    if vp <= vm:
        t1, tc = (vp - v0) / a, 0.0
    else:
        vp = vm
        t1 = (vm - v0) / a
        tc = max(d - (2.0 * vm * vm - v0 * v0) / (2.0 * a), 0.0) / vm
    t_arr = t1 + tc + vp / a
    if t <= t1:
        return y0 + v0 * t + 0.5 * a * t * t
    if t <= t1 + tc:
        return y0 + v0 * t1 + 0.5 * a * t1 * t1 + vp * (t - t1)
    if t <= t_arr:
        return wall - 0.5 * a * (t_arr - t) ** 2
    return wall


def reach_interval(axis: Axis, y0: float, v0: float, t: float) -> tuple[float, float]:
    """Positions reachable at time ``t`` from ``(y0, v0)`` [m].

    Under ``|a| ≤ â``, ``|v| ≤ v̂`` and able to stop inside ``|y| ≤ ŷ`` (see the module
    docstring for the proof that this interval is exact).

    Parameters
    ----------
    axis : Axis
        Limits.
    y0, v0 : float
        Start position [m] and velocity [m/s].
    t : float
        Time from the start [s], >= 0.

    Returns
    -------
    (float, float)
        ``(lowest, highest)`` position [m].
    """
    t = _checks.nonnegative("t", t)
    hi = _max_position(axis, y0, v0, t)
    lo = -_max_position(axis, -y0, -v0, t)
    return lo, hi


def band_reachable(axis: Axis, y0: float, v0: float, t: float, lo: float, hi: float) -> bool:
    """Whether some admissible motion from ``(y0, v0)`` is in ``[lo, hi]`` at time ``t`` [s]."""
    r_lo, r_hi = reach_interval(axis, y0, v0, t)
    return max(r_lo, lo) <= min(r_hi, hi)


def band_distance(axis: Axis, y0: float, v0: float, t: float, point: float) -> float:
    """Least ``|y(t) − point|`` of any admissible motion from ``(y0, v0)`` [m]."""
    r_lo, r_hi = reach_interval(axis, y0, v0, t)
    return max(r_lo - point, point - r_hi, 0.0)


# -- the relaxation ----------------------------------------------------------------------------

def _psi(t: float, w: float) -> tuple[float, float, float, float, float, float]:
    """Basis ``ψ1 = (cosh ωt − 1)/ω²``, ``ψ2 = (sinh ωt − ωt)/ω³`` with first and second
    derivatives: ``(ψ1, ψ2, ψ1', ψ2', ψ1'', ψ2'')``; series for small ``ωt`` (``ω = 0`` too)."""
    x = w * t
    if x < 0.1:
        x2 = x * x
        c = 0.5 + x2 * (1 / 24 + x2 * (1 / 720 + x2 / 40320))  # (cosh x − 1)/x²
        s = 1 / 6 + x2 * (1 / 120 + x2 * (1 / 5040 + x2 / 362880))  # (sinh x − x)/x³
        sx = 1.0 + x2 * (1 / 6 + x2 * (1 / 120 + x2 / 5040))  # sinh x / x
        p1, p2 = t * t * c, t * t * t * s
        return p1, p2, t * sx, p1, math.cosh(x), t * sx
    p1 = 2.0 * math.sinh(x / 2.0) ** 2 / (w * w)
    return p1, (math.sinh(x) - x) / w**3, math.sinh(x) / w, p1, math.cosh(x), math.sinh(x) / w


def interval_form(h: float, c1: float, c3: float) -> np.ndarray:
    """Quadratic form ``M`` (4×4) with ``z·M·z ≤ ∫(c1 v² + c3 a²) dt`` for every motion over
    an interval of ``h`` seconds with end states ``z = (y0, v0, y1, v1)``.

    Equality (the exact least value over unconstrained motions) when ``c3 > 0`` and
    ``ωh ≤ 5``; otherwise the Cauchy–Schwarz form ``c1 Δy²/h + c3 Δv²/h``.

    Parameters
    ----------
    h : float
        Interval length [s], > 0.
    c1, c3 : float
        Loss coefficients [kW s²/m², kW s⁴/m²], >= 0.
    """
    dy = np.array([-1.0, 0.0, 1.0, 0.0])
    dv = np.array([0.0, -1.0, 0.0, 1.0])
    if c3 <= 0.0 or math.sqrt(c1 / c3) * h > _EXACT_MAX_WH:
        return (c1 * np.outer(dy, dy) + c3 * np.outer(dv, dv)) / h
    w = math.sqrt(c1 / c3)
    p1, p2, d1, d2, _, _ = _psi(h, w)
    det = p1 * d2 - p2 * d1
    # y = y0 + v0 t + α ψ1 + β ψ2;  (α, β) from the end state
    inv = np.array([[d2, -p2], [-d1, p1]]) / det
    ends = np.array([[-1.0, -h, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0]])
    coef = np.vstack([[0.0, 1.0, 0.0, 0.0], inv @ ends])  # (v0, α, β) as rows of z
    gram = np.zeros((3, 3))
    for s, ws in zip((_GL_X + 1.0) * h / 2.0, _GL_W * h / 2.0):
        _, _, e1, e2, f1, f2 = _psi(float(s), w)
        vb = np.array([1.0, e1, e2])
        ab = np.array([0.0, f1, f2])
        gram += ws * (c1 * np.outer(vb, vb) + c3 * np.outer(ab, ab))
    m = coef.T @ gram @ coef
    return (m + m.T) / 2.0


def node_grid(duration: float, marks: list[float], step: float) -> np.ndarray:
    """Nodes from 0 to ``duration`` [s], with one at every mark, at most ``step`` apart."""
    pts = [0.0]
    for m in sorted(m for m in marks if 1e-9 < m < duration - 1e-9):
        if m - pts[-1] > 1e-9:  # marks closer than a nanosecond are one node
            pts.append(m)
    pts.append(duration)
    nodes = [0.0]
    for a, b in itertools.pairwise(pts):
        n = max(1, math.ceil((b - a) / step - 1e-9))
        nodes.extend(a + (b - a) * np.arange(1, n + 1) / n)
        nodes[-1] = b
    return np.array(nodes)


@dataclass(frozen=True)
class WindowBound:
    """The relaxation's optimum over one window.

    Attributes
    ----------
    feasible : bool
        False if the relaxation has no solution (then no admissible motion exists either).
    loss_kJ : float
        Lower bound of the loss (energy without ``c0``) [kJ]; ``inf`` if infeasible.
    t, y, v : ndarray
        Nodes [s] and the relaxation's positions [m] and velocities [m/s] there (not a motion:
        a certificate of the bound); empty if infeasible.
    """

    feasible: bool
    loss_kJ: float
    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    exact: bool = False
    """The nodes are those of an admissible motion (no interval leaves the limits): the bound
    is then the least loss itself."""

    def at(self, t: float) -> float:
        """The relaxation's position at the node nearest ``t`` [m]."""
        return float(self.y[int(np.argmin(np.abs(self.t - t)))])


def _interval_violations(z: np.ndarray, t: np.ndarray, axis: Axis, c1: float, c3: float
                         ) -> np.ndarray:
    """Intervals whose least-cost unconstrained motion between the node states leaves the
    limits (checked at 8 interior points): where a finer grid can raise the bound."""
    hk = np.diff(t)
    bad = np.zeros(hk.size, dtype=bool)
    if c3 <= 0.0:
        return bad
    w = math.sqrt(c1 / c3)
    tol = 1.0 + 1e-6
    for k, h in enumerate(hk):
        if w * h > _EXACT_MAX_WH:
            continue
        y0, v0, y1, v1 = z[2 * k:2 * k + 4]
        p1, p2, d1, d2, _, _ = _psi(float(h), w)
        det = p1 * d2 - p2 * d1
        r1, r2 = y1 - y0 - v0 * h, v1 - v0
        al, be = (d2 * r1 - p2 * r2) / det, (-d1 * r1 + p1 * r2) / det
        for frac in (0.0, 1 / 7, 2 / 7, 3 / 7, 4 / 7, 5 / 7, 6 / 7, 1.0):
            q1, q2, e1, e2, f1, f2 = _psi(float(h) * frac, w)
            y = y0 + v0 * h * frac + al * q1 + be * q2
            v = v0 + al * e1 + be * e2
            a = al * f1 + be * f2
            if (abs(a) > axis.amax * tol or abs(v) > axis.vmax * tol
                    or abs(y) > axis.ymax * tol):
                bad[k] = True
                break
    return bad


def window_bound(axis: Axis, power: PowerModel, y0: float, v0: float, duration: float, *,
                 band: tuple[float, float, float] | None = None,
                 end: tuple[float, float, float, float] | None = None,
                 step: float = DEFAULT_STEP, refine: int = 3,
                 min_step: float = MIN_STEP, hold: bool = False,
                 hold_grid: float | None = None) -> WindowBound:
    """Lower bound of the loss of any motion over a window, under the axis limits.

    The grid starts at ``step`` (coarser if the window has more than :data:`MAX_INTERVALS`
    intervals of it); intervals whose least-cost motion leaves the limits are
    split (into 4, down to ``min_step``) and the QP solved again, up to ``refine`` times. Every
    solve is a valid bound; the largest is returned. When no interval leaves the limits the
    relaxation's solution is itself an admissible motion and the bound is the exact optimum
    (``WindowBound.exact``).

    Parameters
    ----------
    axis : Axis
        Limits ``â``, ``v̂``, ``ŷ``.
    power : PowerModel
        Loss model; needs ``c1 >= 0`` and ``c3 >= 0``.
    y0, v0 : float
        Start state [m], [m/s].
    duration : float
        Window length [s], > 0.
    band : (t_s, lo, hi) or None
        Scored condition ``lo <= y(t_s) <= hi`` at ``0 <= t_s <= duration`` [s, m, m], at any
        velocity.
    end : (y_lo, y_hi, v_lo, v_hi) or None
        Box of the end state [m, m, m/s, m/s]; None = free (within the limits).
    step : float
        Initial node spacing [s]. Any grid gives a valid bound; finer is tighter and slower.
    refine : int
        Refinement rounds, >= 0.
    min_step : float
        Smallest node spacing of a refinement [s].
    hold : bool
        The band holds from ``t_s`` to the window's end (at every node from ``t_s`` on, which
        are then at most ``min_step`` apart: a necessary condition of staying in it), not only
        at ``t_s``.
    hold_grid : float or None
        With ``hold``: the band is scored on this sample grid only (the loop's period; the
        motion between samples may leave it), so the nodes that carry it lie on that grid,
        ``t_s + k·q·hold_grid`` with ``q·hold_grid ≈ min_step``. None: anywhere.

    Returns
    -------
    WindowBound
    """
    c1, c3 = power.c1, power.c3
    y0, v0, duration, step, min_step, refine = _checked_window(power, y0, v0, duration, step,
                                                               min_step, refine)
    marks: list[float] = []
    if band is not None:
        t_s, b_lo, b_hi = (float(x) for x in band)
        if not 0.0 <= t_s <= duration:
            raise _checks.InputError("band", message=f"band time must be within [0, "
                                                     f"{duration:g}] s, got {t_s!r}")
        if t_s <= 0.0 and not b_lo <= y0 <= b_hi:  # scored at the start, and missed
            return WindowBound(False, math.inf, np.zeros(0), np.zeros(0), np.zeros(0))
        band = None if t_s <= 0.0 else (t_s, b_lo, b_hi)
        if t_s > 0.0:
            marks = _band_nodes(t_s, duration, min_step, hold_grid) if hold else [t_s]
    # long windows: a coarser grid keeps the dense QP small (any grid is a valid bound)
    t = node_grid(duration, marks, max(step, duration / MAX_INTERVALS))
    best = None
    for rnd in range(refine + 1):
        res, z = _solve(axis, power, y0, v0, t, band, end, hold, hold_grid)
        if not res.feasible:
            return res  # a finer grid cannot make it feasible
        best = res if best is None or res.loss_kJ > best.loss_kJ else best
        bad = _interval_violations(z, t, axis, c1, c3)
        if not bad.any():
            return WindowBound(True, best.loss_kJ, res.t, res.y, res.v, exact=best is res)
        hk = np.diff(t)
        split = bad & (hk > min_step * (1 + 1e-9))
        if rnd == refine or not split.any() or hk.size + 3 * split.sum() > 3 * MAX_INTERVALS:
            break
        t = _split(t, split, min_step)
    assert best is not None
    return best


def _checked_window(power: PowerModel, y0: float, v0: float, duration: float, step: float,
                    min_step: float, refine: int
                    ) -> tuple[float, float, float, float, float, int]:
    """:func:`window_bound`'s arguments checked (``power`` with ``c1, c3 >= 0``), as floats
    and an int."""
    c1, c3 = power.c1, power.c3
    if not (c1 >= 0.0 and c3 >= 0.0):
        raise InputError("power", message=
            f"the bound needs c1 >= 0 and c3 >= 0, got c1 = {c1!r}, c3 = {c3!r}")
    y0, v0 = _checks.finite("y0", y0), _checks.finite("v0", v0)
    duration = _checks.positive("duration", duration)
    step = _checks.positive("step", step)
    min_step = _checks.positive("min_step", min_step)
    refine = _checks.integer("refine", refine, 0)
    return y0, v0, duration, step, min_step, refine


def _band_nodes(t_s: float, duration: float, min_step: float, hold_grid: float | None
                ) -> list[float]:
    """The nodes [s] that carry a band held from ``t_s`` to ``duration``: ``t_s``, then nodes
    close enough that leaving the band between them costs (at most ``min_step`` apart, on the
    ``hold_grid`` if one is given)."""
    marks = [t_s]
    if hold_grid is None:
        n_hold = math.ceil((duration - t_s) / min_step - 1e-9)
        marks.extend(t_s + (duration - t_s) * np.arange(1, n_hold) / n_hold)
    else:
        gap = max(1, round(min_step / hold_grid)) * hold_grid
        ks = np.arange(1, math.floor((duration - t_s) / gap + 1e-9) + 1)
        marks.extend(t_s + ks * gap)
    return marks


def _split(t: np.ndarray, split: np.ndarray, min_step: float) -> np.ndarray:
    """The grid ``t`` [s] with every interval marked in ``split`` cut into 2 to 4 equal
    pieces (none shorter than ``min_step``)."""
    hk = np.diff(t)
    pieces = [t[:1]]
    for k in range(hk.size):
        if split[k]:
            n = min(4, max(2, math.floor(hk[k] / min_step + 1e-9)))
            pieces.append(t[k] + hk[k] * np.arange(1, n + 1) / n)
        else:
            pieces.append(t[k + 1:k + 2])
    return np.concatenate(pieces)


def _solve(axis: Axis, power: PowerModel, y0: float, v0: float, t: np.ndarray,
           band: tuple[float, float, float] | None,
           end: tuple[float, float, float, float] | None,
           hold: bool = False, hold_grid: float | None = None
           ) -> tuple[WindowBound, np.ndarray]:
    """The relaxation's QP on the nodes ``t``; returns the bound and ``z = (y_0, v_0, …)``."""
    c1, c2, c3 = power.c1, power.c2, power.c3
    infeasible = WindowBound(False, math.inf, np.zeros(0), np.zeros(0), np.zeros(0))
    hk = np.diff(t)
    n_int = hk.size
    nz = 2 * n_int + 2  # z = (y_0, v_0, y_1, v_1, …, y_N, v_N)
    q = np.zeros((nz, nz))
    cache: dict[float, np.ndarray] = {}
    for k, h in enumerate(hk):
        key = float(h)
        if key not in cache:
            cache[key] = interval_form(key, c1, c3)
        q[2 * k:2 * k + 4, 2 * k:2 * k + 4] += cache[key]
    v_end_lo, v_end_hi = (-axis.vmax, axis.vmax) if end is None else (end[2], end[3])
    const = -c2 * v0 * v0 / 2.0
    if c2 >= 0.0:
        q[-1, -1] += c2 / 2.0
    else:  # a concave term: its least value over the end box
        const += c2 * max(v_end_lo * v_end_lo, v_end_hi * v_end_hi) / 2.0
    z0 = np.array([y0, v0])
    hess = 2.0 * q[2:, 2:]
    lin = 2.0 * q[2:, :2] @ z0

    nx = nz - 2
    lbx, ubx = np.empty(nx), np.empty(nx)
    lbx[0::2], ubx[0::2] = -axis.ymax, axis.ymax
    lbx[1::2], ubx[1::2] = -axis.vmax, axis.vmax
    if band is not None:
        first = int(np.argmin(np.abs(t - band[0])))
        for j in range(first, t.size if hold else first + 1):
            if j > first and hold_grid is not None:
                q = (t[j] - t[first]) / hold_grid
                if abs(q - round(q)) > 1e-6:
                    continue  # a refinement node between samples: the band is not scored there
            i = 2 * (j - 1)
            lbx[i], ubx[i] = max(lbx[i], band[1]), min(ubx[i], band[2])
    if end is not None:
        lbx[-2], ubx[-2] = max(lbx[-2], end[0]), min(ubx[-2], end[1])
        lbx[-1], ubx[-1] = max(lbx[-1], end[2]), min(ubx[-1], end[3])
    if np.any(lbx > ubx):
        return infeasible, np.zeros(0)
    # general rows over x = z[2:]: Δv_k and the reach residual y_{k+1} − y_k − h(v_k+v_{k+1})/2
    rows_dv = np.zeros((n_int, nz))
    rows_r = np.zeros((n_int, nz))
    ix = np.arange(n_int)
    rows_dv[ix, 2 * ix + 3], rows_dv[ix, 2 * ix + 1] = 1.0, -1.0
    rows_r[ix, 2 * ix + 2], rows_r[ix, 2 * ix] = 1.0, -1.0
    rows_r[ix, 2 * ix + 1] = rows_r[ix, 2 * ix + 3] = -hk / 2.0
    rows = np.vstack([rows_dv, rows_r])
    fixed = rows[:, :2] @ z0
    lim = np.concatenate([axis.amax * hk, axis.amax * hk * hk / 4.0])
    bu = np.concatenate([ubx, lim - fixed])
    bl = np.concatenate([lbx, -lim - fixed])
    sense = np.zeros(bu.size, dtype=np.intc)

    import daqp

    x, _, flag, _ = daqp.solve(hess, lin, np.ascontiguousarray(rows[:, 2:]), bu, bl, sense,
                               primal_tol=1e-9, iter_limit=100000)
    if flag == -1:
        return infeasible, np.zeros(0)
    if flag != 1:
        raise RuntimeError(f"bound QP failed (DAQP exit flag {flag})")
    z = np.concatenate([z0, x])
    loss = 0.0
    for kk, h in enumerate(hk):
        zi = z[2 * kk:2 * kk + 4]
        loss += max(float(zi @ cache[float(h)] @ zi), 0.0)
    loss += (c2 / 2.0) * z[-1] ** 2 if c2 >= 0.0 else 0.0
    return WindowBound(True, float(loss + const), t, z[0::2].copy(), z[1::2].copy()), z


# -- the bound of a single move -----------------------------------------------------------------

def move_bound(axis: Axis, power: PowerModel, y0: float, v0: float, target: float,
               window: float, deadline: float | None = None, *, tol: float = 1e-3,
               sample_dt: float | None = 1e-3, step: float = DEFAULT_STEP) -> float | None:
    """Least loss [kJ] any admissible motion could have on what ``move`` scores.

    From ``(y0, v0)``: arrived by the deadline — within ``tol`` of ``target`` from the loop
    sample nearest the deadline to the window's end, at any velocity (the ``arrival_s`` of
    :func:`eomotion.analysis.metrics.move_metrics` no later than the deadline) — and at rest at the
    target at the window's end (within ``tol`` and :data:`REST_TOL_V`). A lower bound of the
    loss of every motion within the limits that arrives by the deadline, by construction
    (:func:`window_bound` with ``hold``).

    Parameters
    ----------
    axis : Axis
        Limits.
    power : PowerModel
        Loss model (``c1, c3 >= 0``).
    y0, v0 : float
        Start state [m], [m/s].
    target : float
        Target [m].
    window : float
        Simulated window [s] (the trace's length).
    deadline : float or None
        Deadline [s], ``<= window``; None: only the end state is scored.
    tol : float
        Position tolerance at the deadline and at the end [m]. Default 1 mm
        (:data:`eomotion.analysis.metrics.ARRIVAL_TOL`).
    sample_dt : float or None
        Loop period [s]: the deadline is scored at ``round(deadline/dt)·dt``. None: at the
        deadline itself.
    step : float
        Node spacing of the relaxation [s].

    Returns
    -------
    float or None
        The bound [kJ]; None if no admissible motion meets the conditions.
    """
    window = _checks.positive("window", window)
    tol = _checks.nonnegative("tol", tol)
    band = None
    if deadline is not None:
        deadline = _checks.nonnegative("deadline", deadline)
        t_s = deadline if sample_dt is None else round(deadline / sample_dt) * sample_dt
        t_s = min(t_s, window)
        if not band_reachable(axis, y0, v0, t_s, target - tol, target + tol):
            return None
        band = (t_s, target - tol, target + tol)
    end = (target - tol, target + tol, -REST_TOL_V, REST_TOL_V)
    res = window_bound(axis, power, y0, v0, window, band=band, end=end, step=step, hold=True,
                       hold_grid=sample_dt)
    return res.loss_kJ if res.feasible else None
