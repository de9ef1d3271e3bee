"""The fine-grid reference optimum: the least-loss motion under the axis limits.

One convex QP on a uniform grid of at most ``dt`` (default 2 ms) that ends exactly at the
deadline (``n = ceil(T/dt)`` steps of ``T/n``), written independently of the MPC's
condensing (:mod:`eomotion.generators.mpc.condensed`) so that it can serve as their oracle. The
decision is the velocity at the grid points, ``w = (v_1 … v_{n-1})`` (``v_0`` given, ``v_n = 0``);
the acceleration of step ``k`` is ``(v_{k+1} − v_k)/dt`` and the position the trapezoid sum of the
velocities. The loss ``Σ dt [c1 (v_k² + v_k v_{k+1} + v_{k+1}²)/3 + c3 a_k²]`` is then
quadratic in ``w``; the ``c2`` term integrates to ``−c2 v_0²/2`` and is added as a constant.
Limits: ``|a_k| <= â``, ``|v_k| <= v̂``, ``|y_k| <= ŷ`` at every grid point, ``y_n = target``.

On any other :class:`~eomotion.core.models.AxisModel` the decision is the model's input held over
each grid step, the states follow from its exact ZOH model and the loss is the exact integral
of every step (:meth:`AxisModel.step_cost`); every box holds at every grid point and the axis
is at rest at the target at the end (the tests check it against a formulation of their own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.models import AxisModel, as_model
from eomotion.core.power import PowerModel


@dataclass(frozen=True)
class ReferenceOptimum:
    """The least-loss motion on the fine grid.

    Attributes
    ----------
    feasible : bool
        Whether the move can be made in ``duration`` under the limits.
    loss_kJ : float
        Its loss (energy without c0) [kJ]; ``inf`` if infeasible.
    duration : float
        Motion time [s]: the requested duration (the grid ends exactly there).
    t, y, v : ndarray, shape (n+1,)
        Grid times [s], positions [m] and velocities [m/s]; empty if infeasible.
    a : ndarray, shape (n,)
        Accelerations of the steps [m/s²] (of a model other than the rigid one: the
        equivalent acceleration at the grid points, shape (n+1,)); empty if infeasible.
    states : ndarray, shape (n+1, n_x), or None
        A model's full states at the grid points (None for the rigid axis).
    u : ndarray, shape (n,), or None
        A model's inputs held over the grid steps (None for the rigid axis).
    """

    feasible: bool
    loss_kJ: float
    duration: float
    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    a: np.ndarray
    states: np.ndarray | None = None
    u: np.ndarray | None = None


def reference_optimum(axis: Axis | AxisModel, power: PowerModel, y0: float, v0: float,
                      target: float, duration: float, *, dt: float = 2e-3) -> ReferenceOptimum:
    """Least-loss rest-at-target motion from ``(y0, v0)`` in ``duration`` seconds.

    Parameters
    ----------
    axis : Axis or AxisModel
        Limits, or a model (its boxes; the start is its glide state ``model.state(y0, v0)``).
    power : PowerModel
        Loss model.
    y0, v0 : float
        Start position [m] and velocity [m/s], inside the limits.
    target : float
        Final position [m], reached at rest at ``duration``.
    duration : float
        Motion time [s]; the grid ends exactly there.
    dt : float
        Largest grid step [s]; the step used is ``duration / ceil(duration / dt)``.
        Default 2 ms.
    """
    if not isinstance(axis, Axis | AxisModel):
        raise InputTypeError("axis", f"must be an Axis or an AxisModel, got {type(axis).__name__}")
    if isinstance(axis, AxisModel) and not axis.is_rigid:
        return _model_optimum(axis, power, y0, v0, target, duration, dt)
    axis = as_model(axis).axis() if isinstance(axis, AxisModel) else axis
    y0 = _checks.within("y0", y0, -axis.ymax, axis.ymax, "m")
    v0 = _checks.within("v0", v0, -axis.vmax, axis.vmax, "m/s")
    target = _checks.within("target", target, -axis.ymax, axis.ymax, "m")
    dt = _checks.positive("dt", dt)
    duration = _checks.positive("duration", duration)
    n = max(2, math.ceil(duration / dt * (1.0 - 1e-12)))  # 1e-12: T/dt a hair above an integer
    dt = duration / n
    m = n - 1  # unknowns v_1 … v_{n-1}
    e, e0, d, d0, h, f, const = _grid_loss(n, dt, v0, power)

    # positions y_j = y0 + dt Σ_{k<j} (V_k + V_{k+1})/2, j = 1 … n
    trap = np.cumsum((e[:-1] + e[1:]) * dt / 2.0, axis=0)
    trap0 = np.cumsum((e0[:-1] + e0[1:]) * dt / 2.0) * v0 + y0
    a_rows = np.vstack([d, trap])
    bu = np.concatenate([np.full(m, axis.vmax),
                         axis.amax - d0 * v0,
                         axis.ymax - trap0])
    bl = np.concatenate([np.full(m, -axis.vmax),
                         -axis.amax - d0 * v0,
                         -axis.ymax - trap0])
    bu[-1] = bl[-1] = target - trap0[-1]
    sense = np.zeros(bu.size, dtype=np.intc)
    sense[-1] = 5

    import daqp

    w, fval, exitflag, _ = daqp.solve(h, f, a_rows, bu, bl, sense, primal_tol=1e-9,
                                      iter_limit=20000)
    t = np.arange(n + 1) * dt
    t[-1] = duration
    if exitflag != 1:
        if exitflag == -1:
            empty = np.zeros(0)
            return ReferenceOptimum(False, math.inf, duration, empty, empty, empty, empty)
        raise RuntimeError(f"reference QP failed (DAQP exit flag {exitflag})")
    v = e0 * v0 + e @ w
    a = d @ w + d0 * v0
    y = np.concatenate(([y0], trap @ w + trap0))
    return ReferenceOptimum(True, float(fval + const), duration, t, y, v, a)


def _grid_loss(n: int, dt: float, v0: float, power: PowerModel
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                          np.ndarray, Any]:
    """The loss on a grid of ``n`` steps of ``dt`` [s] as a QP in the inner velocities ``w``:
    the maps ``V = e0·v0 + E w`` (velocities) and ``a = D w + d0·v0`` (accelerations), and
    ``loss = ½wᵀHw + fᵀw + const`` [kJ] (the exact loss of a piecewise-linear velocity, the
    ``c2`` term a constant of a rest-at-target motion)."""
    m = n - 1
    c1, c3 = power.c1, power.c3
    # velocity at all grid points: V = e0 v0 + E w, with V_n = 0
    e = np.zeros((n + 1, m))
    e[1:n, :] = np.eye(m)
    e0 = np.zeros(n + 1)
    e0[0] = 1.0
    d = (e[1:] - e[:-1]) / dt  # accelerations: D w + d0 v0
    d0 = (e0[1:] - e0[:-1]) / dt
    # loss = dt Σ c1 (V_k² + V_k V_{k+1} + V_{k+1}²)/3 + c3 a_k²  =  Vᵀ S V + dt c3 |a|²
    s = np.zeros((n + 1, n + 1))
    k = np.arange(n)
    s[k, k] += c1 * dt / 3
    s[k + 1, k + 1] += c1 * dt / 3
    s[k, k + 1] += c1 * dt / 6
    s[k + 1, k] += c1 * dt / 6
    h = 2.0 * (e.T @ s @ e + c3 * dt * d.T @ d)
    f = 2.0 * (e.T @ s @ e0 + c3 * dt * d.T @ d0) * v0
    const = v0 * v0 * (e0 @ s @ e0 + c3 * dt * d0 @ d0) - power.c2 * v0 * v0 / 2.0
    return e, e0, d, d0, h, f, const


def _model_optimum(model: AxisModel, power: PowerModel, y0: float, v0: float, target: float,
                   duration: float, dt: float) -> ReferenceOptimum:
    """:func:`reference_optimum` on a model other than the rigid one (see the module)."""
    y0 = _checks.within("y0", y0, -model.ymax, model.ymax, "m")
    v0 = _checks.within("v0", v0, -model.vmax, model.vmax, "m/s")
    target = _checks.within("target", target, -model.ymax, model.ymax, "m")
    dt = _checks.positive("dt", dt)
    duration = _checks.positive("duration", duration)
    n = max(2, math.ceil(duration / dt * (1.0 - 1e-12)))
    dt = duration / n
    x0 = model.state(y0, v0)
    t = np.arange(n + 1) * dt
    t[-1] = duration
    empty = np.zeros(0)
    if model.min_time_bound(x0, target) > duration:  # no motion can: no QP to ask
        return ReferenceOptimum(False, math.inf, duration, empty, empty, empty, empty)
    box = np.asarray(model.state_max)
    lo = np.broadcast_to(-box, (n, model.n)).copy()
    hi = -lo
    lo[-1] = hi[-1] = target * model.rest  # at rest at the target at the end
    exitflag, u, states, loss = fine_qp(model, power, x0, dt, lo, hi)
    if exitflag != 1:
        if exitflag == -1:
            return ReferenceOptimum(False, math.inf, duration, empty, empty, empty, empty)
        raise RuntimeError(f"reference QP failed (DAQP exit flag {exitflag})")
    acc = u if model.acceleration is None else states[:, model.acceleration]
    return ReferenceOptimum(True, loss, duration, t, states[:, model.position],
                            states[:, model.velocity], np.asarray(acc), states, u)


def fine_qp(model: AxisModel, power: PowerModel, x0: np.ndarray, dt: float, lo: np.ndarray,
            hi: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, float]:
    """Least loss of ``n`` held inputs of ``dt`` [s] from ``x0`` with ``lo <= x_s <= hi``.

    ``lo, hi`` have shape (n, n_x), for the states after samples ``1 … n`` (``±inf``: free;
    ``lo == hi``: an equality); the input keeps ``|u| <= û``. Returns DAQP's exit flag (1:
    optimal, -1: infeasible), the inputs, the states at samples ``0 … n`` and the exact loss
    [kJ] (:meth:`AxisModel.step_cost`).
    """
    n, nx = lo.shape
    phi, gam = model.sample_maps(dt, np.ones(n, dtype=int))  # x_1 … x_n
    q = model.step_cost(power, dt)
    # ∫a·v = Δ(v²/2) on the rigid and jerk-limited axes: fixed by the ends, left out of the
    # objective (it would make it non-convex for some c2) and kept in the loss reported
    q_obj = model.step_cost(PowerModel(power.c0, power.c1, 0.0, power.c3), dt) \
        if model.work_is_kinetic else q
    # z_k = [x_k; u_k] = Zu_k u + Zx_k x0, k = 0 … n-1
    zu = np.zeros((n, nx + 1, n))
    zu[1:, :nx, :] = gam[:-1]
    zu[np.arange(n), nx, np.arange(n)] = 1.0
    zx = np.zeros((n, nx + 1))
    zx[0, :nx] = x0
    zx[1:, :nx] = phi[:-1] @ x0
    h = 2.0 * np.einsum("kai,ab,kbj->ij", zu, q_obj, zu, optimize=True)
    f = 2.0 * np.einsum("kai,ab,kb->i", zu, q_obj, zx, optimize=True)
    free = phi @ x0  # (n, nx)
    keep = (np.isfinite(lo) | np.isfinite(hi)).ravel()
    rows = gam.reshape(n * nx, n)[keep]
    r_hi = (hi - free).ravel()[keep]
    r_lo = (lo - free).ravel()[keep]
    # solved for w = u/û (a jerk of thousands of m/s³ against metres: scaled, DAQP's absolute
    # tolerances mean the same on every row)
    sc = model.input_max
    bu = np.concatenate([np.ones(n), np.minimum(r_hi, 1e30)])
    bl = np.concatenate([-np.ones(n), np.maximum(r_lo, -1e30)])
    sense = np.zeros(bu.size, dtype=np.intc)
    sense[n:][(lo == hi).ravel()[keep]] = 5

    import daqp

    w, _, exitflag, _ = daqp.solve(h * sc * sc, f * sc, rows * sc, bu, bl, sense,
                                   primal_tol=1e-9, iter_limit=50000)
    u = w * sc
    states = np.vstack([x0, free + gam @ u])
    z = np.column_stack([states[:-1], u])
    return int(exitflag), u, states, float(np.einsum("ki,ij,kj->", z, q, z))


def model_move_bound(model: AxisModel, power: PowerModel, y0: float, v0: float, target: float,
                     window: float, deadline: float | None = None, *, tol: float = 1e-3,
                     rest_tol: float = 1e-3, sample_dt: float = 1e-3) -> float | None:
    """Least loss [kJ] of any motion of a force-driven model on what ``move`` scores.

    The motions are those of the loop's plant: the force held over each loop step of
    ``sample_dt`` [s] within ``|u| <= û`` (the state boxes are relaxed away). From the glide
    state of ``(y0, v0)``: the position of interest within ``tol`` [m] of ``target`` from the
    sample nearest the deadline to the window's end, and at the window's end at rest at the
    target (positions within ``tol``, every other state within ``rest_tol``). None if no such
    motion exists.
    """
    _checks.instance("model", model, AxisModel)
    if model.acceleration is not None:
        raise InputError("model", f"must be force-driven (a plant); a {model.kind} model is not")
    window = _checks.positive("window", window)
    sample_dt = _checks.positive("sample_dt", sample_dt)
    tol = _checks.nonnegative("tol", tol)
    n = max(1, round(window / sample_dt))
    x0 = model.state(_checks.within("y0", y0, -model.ymax, model.ymax, "m"),
                     _checks.within("v0", v0, -model.vmax, model.vmax, "m/s"))
    # the state boxes are left out: a relaxation, so still a lower bound (they do not bind on
    # the moves scored, and their thousands of rows would make the QP slow)
    lo = np.full((n, model.n), -np.inf)
    hi = -lo
    if deadline is not None:
        k = min(max(round(_checks.nonnegative("deadline", deadline) / sample_dt), 1), n)
        p = model.position
        lo[k - 1:, p] = np.maximum(lo[k - 1:, p], target - tol)
        hi[k - 1:, p] = np.minimum(hi[k - 1:, p], target + tol)
    end = target * model.rest
    slack = np.where(model.rest != 0.0, tol, rest_tol)
    lo[-1] = np.maximum(lo[-1], end - slack)
    hi[-1] = np.minimum(hi[-1], end + slack)
    flag, _, _, loss = fine_qp(model, power, x0, sample_dt, lo, hi)
    if flag == -1:
        return None
    if flag != 1:
        raise RuntimeError(f"bound QP failed (DAQP exit flag {flag})")
    return loss
