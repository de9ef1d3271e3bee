"""Problem A on any :class:`~eomotion.core.models.AxisModel`, condensed from its blocked matrices.

For a blocking of ``m`` blocks (``K`` samples of ``Ts``) the decision is the block inputs ``u``
(held over each block). The model gives the state after every sample,
``x_s = Φ_s x0 + Γ_s u`` (:meth:`AxisModel.sample_maps`). Constraints:

- the input box ``|u_k| <= û``;
- every state box at *every sample* ``s = 1 … K``, not only at block ends (a state that moves
  affinely in time over a held step, :meth:`AxisModel.affine_states`, needs only the block ends);
  the boxes are narrowed by :data:`BOX_MARGIN` so that the solver's tolerance never carries an
  applied step past them;
- at rest at the target at the end: ``x_K = y_des·r`` (every velocity, acceleration and spring
  deflection zero, the position of interest at the target).

Objectives: the exact loss ``Σ_k z_kᵀ Q(τ_k) z_k`` with ``z_k = [x at the start of block k; u_k]``
and ``Q`` from :meth:`AxisModel.step_cost` (EOMPC), or the time-optimal
``Σ_k τ_k (y_k − y_des)² + ε Σ_k τ_k u_k²`` on the position of interest at the block ends
(TOMPC; :data:`~eomotion.generators.mpc.condensed.FAST_EFFORT_WEIGHT`). The parameter is
``p = (y_des, x0)``; as in :class:`~eomotion.generators.mpc.condensed.CondensedQP` the linear term
is folded into the bounds by a change of variable, so a solve forms two bound vectors only.

The energy Hessian is kept as its parts ``H = c1·H1 + c2·H2 + c3·H3`` (:attr:`ModelQP.parts`),
linear in the coefficients.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space

from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators.mpc.condensed import (
    FAST_EFFORT_WEIGHT,
    QPProblem,
    QPStatus,
    _make_backend,
)

INNER_SAMPLES = 2
"""Samples at the start of every horizon whose inner points are boxed too (the step applied,
and the one after it, so that the next plan starts from a state that can keep its boxes)."""
INNER_POINTS = 10
"""Points per sample (its end included) at which those samples are boxed."""
BOX_MARGIN = 4e-7
"""Narrowing of the state boxes in the QP [the box's unit]: more than the solver's primal
tolerance (1e-7), so that the applied steps keep the true boxes, and less than half the MPC's
settling tolerance (1e-6), so that a target on a box's edge is still reached (within the
tolerance, then at rest exactly)."""


class ModelQP:
    """Problem A for one blocking on a model, with its solver workspace.

    Parameters
    ----------
    model : AxisModel
        Dynamics and boxes.
    ts : float
        Base sample time [s].
    blocks : ndarray of int, shape (m,)
        Block lengths [samples]; the axis settles at the end of the last block.
    objective : PowerModel or "fast"
        The exact loss (EOMPC) or the time-optimal objective (TOMPC).
    backend : str
        ``"daqp"`` or ``"qpoases"``.
    free_end : bool
        At rest *anywhere* inside the stroke at the end, not at the target (the approach
        toward a target no horizon reaches: the time-optimal objective then closes the
        distance as fast as the boxes allow). Default False.
    """

    def __init__(self, model: AxisModel, ts: float, blocks: np.ndarray,
                 objective: PowerModel | str, backend: str = "daqp", *,
                 free_end: bool = False) -> None:
        b = np.asarray(blocks, dtype=int)
        m = b.size
        tau = b * ts
        self.model, self.ts, self.blocks, self.n = model, ts, b, m
        self.tau = tau
        self.samples = int(b.sum())
        self.settle_time = self.samples * ts
        phi, gam = model.sample_maps(ts, b)
        ends = np.cumsum(b) - 1  # sample index of each block end
        self._phi_end, self._gam_end = phi[ends], gam[ends]

        a_mat, p_mat, hi_arr, n_box = self._constraints(phi, gam, ends, free_end)
        h, f = self._objective(objective, phi, gam, ends)
        self.h = 0.5 * (h + h.T)
        self._f = f
        self.power = objective if isinstance(objective, PowerModel) else None

        # the solver works on w = u/û (a jerk of thousands of m/s³ beside states of metres:
        # scaled, its absolute tolerances mean the same on every row)
        sc = self._scale = model.input_max
        h_w, f_w, a_mat = self.h * sc * sc, f * sc, a_mat * sc
        uc = -np.linalg.solve(h_w, f_w)
        self._bu0 = np.concatenate([np.ones(m), hi_arr])
        self._bl0 = -self._bu0
        # [ũ; rows]: ũ + Uc p within ±û; A(ũ + Uc p) + P p within the boxes
        self._g = -np.vstack([uc, a_mat @ uc + p_mat])
        self._p_mat = p_mat
        self._uc = uc
        self.a_mat = a_mat / sc
        self._bl, self._bu = np.empty(m + hi_arr.size), np.empty(m + hi_arr.size)
        sense = np.zeros(m + hi_arr.size, dtype=np.intc)
        sense[m + n_box:] = 5  # equalities
        self.sense = sense
        self._n_box = n_box
        self._solver = _make_backend(backend, h_w, a_mat, self._bu0, self._bl0, sense)

    def _constraints(self, phi: np.ndarray, gam: np.ndarray, ends: np.ndarray, free_end: bool
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The constraint rows ``A u + P p`` (the state boxes, then the terminal equality) and
        their upper bounds, with the number of box rows (the rows of the module docstring)."""
        model, ts, b = self.model, self.ts, self.blocks
        n = model.n
        # state rows: every sample for non-affine boxed states, block ends for affine ones
        box = np.asarray(model.state_max)
        affine = model.affine_states()
        is_end = np.zeros(self.samples, dtype=bool)
        is_end[ends] = True
        keep = np.isfinite(box)[None, :] & (is_end[:-1, None] | ~affine[None, :])  # (K-1, n)
        margin = BOX_MARGIN
        rows_g = gam[:-1][keep]  # row order: by sample, then by state
        rows_p = np.concatenate([np.zeros((int(keep.sum()), 1)), phi[:-1][keep]], axis=1)
        hi_box = np.broadcast_to(box - margin, keep.shape)[keep]
        is_pos = np.broadcast_to(model.position_states(), keep.shape)[keep]
        # inside the first INNER_SAMPLES samples too, at INNER_POINTS points each: the step
        # applied keeps its boxes between samples, and ends where the next one can
        inner_g, inner_p, inner_hi, inner_pos = self._inner_rows(model, ts, b, box, affine)
        # what each row is, for a planner that maps an active set onto the next horizon: the
        # state it boxes (inner points: 100 + state; ends: 200 + row) and when [s]
        sample, state = np.nonzero(keep)
        kinds = [state, 100 + self._inner_kinds, 200 + np.arange(0)]
        times = [(sample + 1) * ts, self._inner_times]
        rows_g = np.vstack([rows_g, inner_g])
        rows_p = np.vstack([rows_p, inner_p])
        hi_box = np.concatenate([hi_box, inner_hi])
        is_pos = np.concatenate([is_pos, inner_pos])
        if free_end:
            # at rest somewhere: x_K on the rest direction (Nᵀ x_K = 0, N ⟂ r), its position
            # of interest inside the narrowed stroke
            rows_g = np.vstack([rows_g, gam[-1][model.position]])
            rows_p = np.vstack([rows_p, np.concatenate([[0.0], phi[-1][model.position]])])
            hi_box = np.concatenate([hi_box, [box[model.position] - margin]])
            is_pos = np.concatenate([is_pos, [True]])
            perp = null_space(model.rest[None, :]).T  # (n − 1, n)
            end_g, end_p = perp @ gam[-1], np.column_stack([np.zeros(n - 1), perp @ phi[-1]])
        else:  # x_K − y_des·r = 0 (the last sample is the terminal equality)
            end_g, end_p = gam[-1], np.column_stack([-model.rest, phi[-1]])
        self.free_end = free_end
        self._pos_rows = np.flatnonzero(is_pos)
        n_end = end_g.shape[0] + (1 if free_end else 0)
        kinds[2] = 200 + np.arange(n_end)
        times.append(np.full(n_end, self.samples * ts))
        self.row_keys = (np.concatenate(kinds).astype(int), np.concatenate(times))
        """Each constraint row's kind and time [s] (see above)."""
        n_box = rows_g.shape[0]
        a_mat = np.vstack([rows_g, end_g])
        p_mat = np.vstack([rows_p, end_p])
        hi_arr = np.concatenate([hi_box, np.zeros(end_g.shape[0])])
        return a_mat, p_mat, hi_arr, n_box


    def _objective(self, objective: PowerModel | str, phi: np.ndarray, gam: np.ndarray,
                   ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``H`` and ``F`` of the objective ``½uᵀHu + (F p)ᵀu`` (the energy objective's parts
        kept, for :meth:`set_power`)."""
        model, tau = self.model, self.tau
        m, n = self.n, model.n
        # objective ½uᵀHu + (F p)ᵀu
        f = np.zeros((m, n + 1))
        self.parts: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if isinstance(objective, PowerModel):
            start_phi = np.concatenate([np.eye(n)[None], phi[ends[:-1]]])  # x at block starts
            start_gam = np.concatenate([np.zeros((1, n, m)), gam[ends[:-1]]])
            z_u = np.concatenate([start_gam, np.zeros((m, 1, m))], axis=1)  # (m, n+1, m)
            z_u[np.arange(m), n, np.arange(m)] = 1.0
            z_x = np.concatenate([start_phi, np.zeros((m, 1, n))], axis=1)  # (m, n+1, n)
            parts_h, parts_f = [], []
            for c in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
                unit = PowerModel(0.0, c[0], c[1], c[2])
                q = np.stack([model.step_cost(unit, float(t)) for t in tau])
                parts_h.append(2.0 * np.einsum("kai,kab,kbj->ij", z_u, q, z_u, optimize=True))
                parts_f.append(2.0 * np.einsum("kai,kab,kbj->ij", z_u, q, z_x, optimize=True))
            self.parts = (parts_h[0], parts_h[1], parts_h[2])
            self._parts_f = (parts_f[0], parts_f[1], parts_f[2])
            h, f[:, 1:] = self._combine(objective)
        elif objective == "fast":
            gy = self._gam_end[:, model.position, :]  # (m, m)
            py = self._phi_end[:, model.position, :]  # (m, n)
            wt = gy.T * tau[None, :]
            h = 2.0 * (wt @ gy + FAST_EFFORT_WEIGHT * np.diag(tau))
            f[:, 0] = -2.0 * wt.sum(axis=1)
            f[:, 1:] = 2.0 * wt @ py
        else:
            raise InputError("objective", f"must be a PowerModel or 'fast', got {objective!r}")
        return h, f

    def _inner_rows(self, model: AxisModel, ts: float, blocks: np.ndarray, box: np.ndarray,
                    affine: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Box rows of the non-affine boxed states at the inner points of the first samples."""
        m, n = blocks.size, model.n
        k_in = min(INNER_SAMPLES, int(blocks.sum()))
        cut, left = [], k_in  # the blocking of the first k_in samples
        for blk in blocks.tolist():
            if left == 0:
                break
            cut.append(min(blk, left))
            left -= cut[-1]
        phi, gam = model.sample_maps(ts / INNER_POINTS, np.array(cut) * INNER_POINTS)
        inner = np.arange(phi.shape[0]) % INNER_POINTS != INNER_POINTS - 1  # not sample ends
        rows = np.isfinite(box) & ~affine
        sel_phi = phi[inner][:, rows, :].reshape(-1, n)
        sel_gam = np.zeros((sel_phi.shape[0], m))
        sel_gam[:, :len(cut)] = gam[inner][:, rows, :].reshape(-1, len(cut))
        hi = np.tile(box[rows] - BOX_MARGIN, int(inner.sum()))
        pos = np.tile(model.position_states()[rows], int(inner.sum()))
        point_t = (np.arange(phi.shape[0]) + 1) * ts / INNER_POINTS
        self._inner_kinds = np.tile(np.flatnonzero(rows), int(inner.sum()))
        self._inner_times = np.repeat(point_t[inner], int(rows.sum()))
        return (sel_gam, np.concatenate([np.zeros((sel_phi.shape[0], 1)), sel_phi], axis=1),
                hi, pos)

    def _combine(self, power: PowerModel) -> tuple[np.ndarray, np.ndarray]:
        """``H`` and the ``x0`` columns of ``F`` for ``power``, from the kept parts."""
        assert self.parts is not None
        c1, c2, c3 = power.c1, power.c2, power.c3
        if self.model.work_is_kinetic:
            c2 = 0.0  # ∫a·v = Δ(v²/2): fixed by the start and the rest at the end
        (h1, h2, h3), (f1, f2, f3) = self.parts, self._parts_f
        h = c1 * h1 + c2 * h2 + c3 * h3
        # a tie-breaker far below the loss (a motion the loss cannot tell apart)
        h = h + 1e-9 * np.trace(h) / self.n * np.eye(self.n)
        if np.linalg.eigvalsh(0.5 * (h + h.T))[0] <= 0.0:
            raise InputError("power", (
                f": c2 = {power.c2!r} makes the loss non-convex on this "
                f"{self.model.kind} model (|c2| must stay below about "
                f"2·√(c1·c3) = {2 * (power.c1 * power.c3) ** 0.5:.3g})"))
        return h, c1 * f1 + c2 * f2 + c3 * f3

    def set_power(self, power: PowerModel) -> None:
        """Re-weight the energy objective for another power model without condensing again
        (the Hessian is linear in the coefficients: the kept parts are recombined, the
        variable shift redone); the constraints and the solver's warm start stay."""
        if self.parts is None:
            raise InputError("set_power", "needs the energy objective (power model)")
        if not isinstance(power, PowerModel):
            raise InputTypeError("power", f"must be a PowerModel, got {type(power).__name__}")
        h, fx = self._combine(power)
        f = np.zeros((self.n, self.model.n + 1))
        f[:, 1:] = fx
        self.h = 0.5 * (h + h.T)
        self._f = f
        sc = self._scale
        uc = -np.linalg.solve(self.h * sc * sc, f * sc)
        self._g = -np.vstack([uc, self.a_mat * sc @ uc + self._p_mat])
        self._uc = uc
        self._solver.set_hessian(self.h * sc * sc)
        self.power = power

    def solve_state(self, x0: np.ndarray, target: float, stroke: float | None = None
                    ) -> tuple[QPStatus, np.ndarray]:
        """Least-loss (or time-optimal) block inputs from ``x0`` to rest at ``target``.

        ``stroke`` [m], if wider than the model's ŷ, widens every position box to ±stroke (the
        way back from a start that could not stop inside the stroke).
        """
        p = np.empty(self.model.n + 1)
        p[0] = target
        p[1:] = x0
        shift = self._g @ p
        np.add(self._bl0, shift, out=self._bl)
        np.add(self._bu0, shift, out=self._bu)
        if stroke is not None and stroke > self.model.ymax:
            rows = self.n + self._pos_rows
            self._bu[rows] += stroke - self.model.ymax
            self._bl[rows] -= stroke - self.model.ymax
        status, w = self._solver.solve(self._bl, self._bu)
        return status, (w + self._uc @ p) * self._scale

    def cold_start(self) -> None:
        """Forget the solver's warm start."""
        self._solver.cold_start(self.sense)

    def problem(self, x0: np.ndarray, target: float) -> QPProblem:
        """The QP from ``x0`` toward ``target`` in the model's inputs themselves (no variable
        shift, no scaling), for a planner that solves it together with others."""
        m = self.n
        p = np.concatenate(([target], np.asarray(x0, dtype=float)))
        shift = self._p_mat @ p
        return QPProblem(self.h, self._f @ p, np.full(m, self._scale), self.a_mat,
                         self._bl0[m:] - shift, self._bu0[m:] - shift, self.sense[m:])

    def block_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """The states at the block ends as ``phi @ x0 + gam @ u``: ``phi`` of shape
        (m, n, n), ``gam`` of shape (m, n, m)."""
        return self._phi_end, self._gam_end

    def states(self, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Planned states at the block ends, shape (m, n)."""
        return self._phi_end @ x0 + self._gam_end @ u
