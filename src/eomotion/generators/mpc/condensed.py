"""Problem A (Eq. 10) condensed to the inputs only (Eq. 18-22), one value per blocking.

For a blocking ``b`` of ``n`` blocks (block ``k`` lasts ``τ_k = b_k·Ts``, block ends at
``t_k = τ_0 + … + τ_{k-1}``) the decision is ``u = (u_0 … u_{n-1})``, held over each block.
From the start state ``(y0, v0)`` the velocities and positions at the block ends are

``v_k = v0 + Σ_{i<k} τ_i u_i``
``y_k = y0 + t_k v0 + Σ_{i<k} τ_i (t_k − t_{i+1} + τ_i/2) u_i``          (k = 1 … n)

The axis must be at rest at the target at the end of the last block (``v_n = 0``,
``y_n = y_des``: Eq. 10g-10h with the blocks after the settling index dropped, since their
inputs are zero and their states are fixed). Limits: ``|u_k| <= â``, ``|v_k| <= v̂``,
``|y_k| <= ŷ`` at every block end (Eq. 10f). The position between block ends is a parabola;
its extreme lies at a block end or where ``v = 0`` inside a block, so for the stroke the
block-end check is exact except inside a block where the motion reverses.

The energy objective is the *exact* loss of the blocked motion,
``Σ_k τ_k [c1 (v_k² + v_k v_{k+1} + v_{k+1}²)/3 + c3 u_k²]`` (the paper's Eq. 16 uses a
rectangle rule on ``v``). The ``c2·a·v`` term integrates to ``c2 (v_n² − v0²)/2``, a constant
once ``v_n = 0`` is imposed, so it does not change the optimum and is added back only when the
planned loss is reported.

The time-optimal objective (``"fast"``) is ``Σ_k τ_k (y_k − y_des)² + ε Σ_k τ_k u_k²``: at the
least settling time few motions are feasible, and among them it takes the one that closes
the distance earliest, so that the next re-plan can settle one sample sooner. (A pure
least-effort objective ``Σ τ_k u_k²`` picks the gentlest of them instead; the motion then
lags the time-optimal one and loses a sample whenever the coarse blocks of a long horizon
cannot resolve the bang-bang switch.) ``ε`` = ``FAST_EFFORT_WEIGHT`` only breaks ties.

Everything that does not depend on the state is computed here once: the Hessian, the
constraint matrix, the coefficients that map ``(y0, v0, y_des)`` onto the bounds (the linear
term of the objective is folded into them by a change of variable), and the solver workspace.
A solve only forms the two bound vectors.
"""

from __future__ import annotations

import contextlib
import enum
import io
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core.axis import Axis
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.power import PowerModel

FAST_EFFORT_WEIGHT = 1e-6
"""Weight ε [s⁴] of the input regularisation in the time-optimal objective."""
ITER_LIMIT = 2000
"""DAQP's iterations per solve unless a generator's per-step cap gives fewer."""
_DAQP_ITERLIMIT = -4
"""DAQP's exit flag of a solve that ran out of iterations."""


@dataclass(frozen=True)
class QPProblem:
    """A Problem-A QP from one state, in its inputs: ``min ½uᵀHu + fᵀu`` with
    ``|u| <= umax`` and ``lo <= A u <= hi`` (``sense`` 5 on the equality rows)."""

    h: np.ndarray
    f: np.ndarray
    umax: np.ndarray
    a: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    sense: np.ndarray


class QPStatus(enum.Enum):
    """Outcome of one Problem-A solve."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    FAILED = "failed"
    CAPPED = "capped"
    """The iteration limit the solve was given ran out before an answer."""


class CondensedQP:
    """Problem A for one blocking, with its solver workspace.

    Parameters
    ----------
    axis : Axis
        Limits.
    ts : float
        Base sample time [s].
    blocks : ndarray of int, shape (n,)
        Block lengths [samples]; the axis settles at the end of the last block.
    objective : PowerModel or "fast"
        A power model: the exact loss (EOMPC). ``"fast"``: the time-optimal objective of
        TOMPC (see the module docstring).
    backend : str
        ``"daqp"`` (default) or ``"qpoases"`` (CasADi's qpOASES, for cross-checks).
    """

    def __init__(self, axis: Axis, ts: float, blocks: np.ndarray,
                 objective: PowerModel | str, backend: str = "daqp") -> None:
        b = np.asarray(blocks, dtype=int)
        n = b.size
        tau = b * ts
        t_end = np.cumsum(tau)  # t_1 … t_n
        t_start = t_end - tau  # t_0 … t_{n-1}
        self.axis, self.ts, self.blocks, self.n = axis, ts, b, n
        self.tau, self.t_end = tau, t_end
        self.settle_time = float(t_end[-1])
        self.samples = int(b.sum())

        # row k-1 holds v_k and y_k (k = 1 … n)
        lv = np.tri(n, n) * tau[None, :]
        ly = np.tri(n, n) * tau[None, :] * (t_end[:, None] - (t_start + tau)[None, :]
                                             + tau[None, :] / 2.0)
        self.lv, self.ly = lv, ly
        self.a_mat = np.vstack([lv, ly])
        self.row_keys = (np.repeat([1, 0], n), np.concatenate([t_end, t_end]))
        """Each constraint row's kind (1: a velocity, 0: a position) and time [s], for a
        planner that maps an active set onto the next horizon."""

        # The objective is ½uᵀHu + (F·p)ᵀu + const with p = (y_des, y0, v0).
        f = np.zeros((n, 3))
        self._parts: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if isinstance(objective, PowerModel):
            # velocities at all block boundaries: W = (v_0 … v_n) = 1·v0 + M u (v0 in every one)
            m = np.vstack([np.zeros((1, n)), lv])
            s = np.zeros((n + 1, n + 1))
            idx = np.arange(n)
            w = tau / 3.0  # the c1 term per unit c1
            s[idx, idx] += w
            s[idx + 1, idx + 1] += w
            s[idx, idx + 1] += w / 2.0
            s[idx + 1, idx] += w / 2.0
            # H and F are linear in (c1, c3): H = c1·H1 + c3·H3, F = c1·F1 (kept, for
            # set_power)
            h1 = 2.0 * (m.T @ s @ m)
            f1 = np.zeros((n, 3))
            f1[:, 2] = 2.0 * (m.T @ s.sum(axis=1))
            self._parts = (0.5 * (h1 + h1.T), 2.0 * np.diag(tau), f1)
            h, f = self._combine(objective)
        elif objective == "fast":
            # Σ τ_k (y_k − y_des)² + ε Σ τ_k u_k², y − y_des = (y0 − y_des) + t v0 + Ly u
            wt = ly.T * tau[None, :]
            h = 2.0 * (wt @ ly + FAST_EFFORT_WEIGHT * np.diag(tau))
            f[:, 0] = -2.0 * wt.sum(axis=1)
            f[:, 1] = 2.0 * wt.sum(axis=1)
            f[:, 2] = 2.0 * wt @ t_end
        else:
            raise InputError("objective", f"must be a PowerModel or 'fast', got {objective!r}")
        self.h = 0.5 * (h + h.T)
        self._f = f
        self.power = objective if isinstance(objective, PowerModel) else None

        # Shifting the variable, u = ũ + Uc·p with Uc = −H⁻¹F, removes the linear term
        # (½ũᵀHũ + const), so a solve changes only the bounds; those become base + G·p over
        # [ũ (n); v rows (n); y rows (n)].
        uc = -np.linalg.solve(self.h, f)
        amax, vmax, ymax = axis.amax, axis.vmax, axis.ymax
        self._bu0 = np.concatenate([np.full(n, amax), np.full(n, vmax), np.full(n, ymax)])
        self._bl0 = -self._bu0
        self._bu0[[2 * n - 1, 3 * n - 1]] = self._bl0[[2 * n - 1, 3 * n - 1]] = 0.0  # equalities
        g = np.zeros((3 * n, 3))
        g[3 * n - 1, 0] = 1.0  # y_n = y_des
        g[2 * n:, 1] = -1.0  # y rows: − y0
        g[n:2 * n, 2] = -1.0  # v rows: − v0
        g[2 * n:, 2] = -t_end  # y rows: − t_k v0
        self._g_base = g.copy()
        g -= np.vstack([uc, self.a_mat @ uc])  # the variable shift
        self._g, self._uc = g, uc
        self._bl, self._bu = np.empty(3 * n), np.empty(3 * n)
        sense = np.zeros(3 * n, dtype=np.intc)
        sense[[2 * n - 1, 3 * n - 1]] = 5  # equalities
        self.sense = sense
        self._solver = _make_backend(backend, self.h, self.a_mat, self._bu0, self._bl0, sense)

    def _combine(self, power: PowerModel) -> tuple[np.ndarray, np.ndarray]:
        """``(H, F)`` of the energy objective for ``power`` from the kept parts."""
        assert self._parts is not None
        h1, h3, f1 = self._parts
        return power.c1 * h1 + power.c3 * h3, power.c1 * f1

    @property
    def objective_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(H1, H3, F1)`` with ``H = c1·H1 + c3·H3`` and ``F = c1·F1`` (energy objective
        only): the objective is linear in the coefficients (``c0`` and ``c2`` are constants
        of a rest-at-target plan)."""
        if self._parts is None:
            raise InputError("objective_parts", "needs the energy objective (power model)")
        return self._parts

    def set_power(self, power: PowerModel) -> None:
        """Re-weight the energy objective for another power model, without condensing again.

        Combines the kept parts into ``H`` and ``F``, redoes the variable shift (one ``n × n``
        solve) and hands the solver the new Hessian; the constraints, their matrix and the
        solver's warm start stay. Solves afterwards equal those of a QP built with ``power``.
        """
        if self._parts is None:
            raise InputError("set_power", "needs the energy objective (power model)")
        if not isinstance(power, PowerModel):
            raise InputTypeError("power", f"must be a PowerModel, got {type(power).__name__}")
        if power.c1 <= 0.0 and power.c3 <= 0.0:
            raise InputError("power", (
                f"must have c1 > 0 or c3 > 0, got c1 = {power.c1!r}, "
                f"c3 = {power.c3!r}"))
        h, f = self._combine(power)
        self.h = 0.5 * (h + h.T)
        self._f = f
        uc = -np.linalg.solve(self.h, f)
        self._g = self._g_base - np.vstack([uc, self.a_mat @ uc])
        self._uc = uc
        self._solver.set_hessian(self.h)
        self.power = power

    def bounds(self, y0: float, v0: float, target: float, stroke: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of ``[ũ; v rows; y rows]`` for a start state and target.

        ``stroke`` [m], if wider than the axis' ŷ, widens the position limits to ±stroke (the
        way back into the stroke from outside it). The returned arrays are buffers reused by
        the next call.
        """
        shift = self._g.dot((target, y0, v0))
        np.add(self._bl0, shift, out=self._bl)
        np.add(self._bu0, shift, out=self._bu)
        if stroke is not None and stroke > self.axis.ymax:
            n, extra = self.n, stroke - self.axis.ymax
            self._bu[2 * n:3 * n - 1] += extra
            self._bl[2 * n:3 * n - 1] -= extra
        return self._bl, self._bu

    def solve(self, y0: float, v0: float, target: float, stroke: float | None = None
              ) -> tuple[QPStatus, np.ndarray]:
        """Least-loss (or least-effort) inputs reaching ``target`` at rest at the horizon's end.

        Returns the status and the block inputs ``u`` [m/s²]. ``stroke`` as for
        :meth:`bounds`.
        """
        bl, bu = self.bounds(y0, v0, target, stroke)
        status, x = self._solver.solve(bl, bu)
        return status, x + self._uc.dot((target, y0, v0))

    def solve_state(self, state: tuple[float, float], target: float,
                    stroke: float | None = None) -> tuple[QPStatus, np.ndarray]:
        """:meth:`solve` from ``state = (y0, v0)`` (the form Problem B calls on any model)."""
        return self.solve(state[0], state[1], target, stroke)

    def cold_start(self) -> None:
        """Forget the solver's warm start (the active set of the last solve): the next solve
        is exactly that of a fresh workspace."""
        self._solver.cold_start(self.sense)

    def problem(self, state: tuple[float, float], target: float) -> QPProblem:
        """The QP from ``state = (y0, v0)`` toward ``target`` in the inputs themselves (no
        variable shift), for a planner that solves it together with others."""
        n = self.n
        p = np.array([target, state[0], state[1]])
        rows_lo = self._bl0[n:] + self._g_base[n:] @ p
        rows_hi = self._bu0[n:] + self._g_base[n:] @ p
        return QPProblem(self.h, self._f @ p, np.full(n, self.axis.amax), self.a_mat,
                         rows_lo, rows_hi, self.sense[n:])

    def block_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """The states ``(y, v)`` at the block ends as ``phi @ x0 + gam @ u``: ``phi`` of shape
        (n, 2, 2), ``gam`` of shape (n, 2, n)."""
        n = self.n
        phi = np.zeros((n, 2, 2))
        phi[:, 0, 0] = phi[:, 1, 1] = 1.0
        phi[:, 0, 1] = self.t_end
        gam = np.stack([self.ly, self.lv], axis=1)
        return phi, gam

    def planned_loss(self, u: np.ndarray, v0: float) -> float:
        """Exact loss [kJ] of the planned blocked motion (c2 term included), for the energy QP."""
        if self.power is None:
            raise InputError("planned_loss", "needs the energy objective (power model)")
        return self.power.loss(u, self.tau, v0)

    def positions(self, u: np.ndarray, y0: float, v0: float) -> np.ndarray:
        """Planned positions at the block ends [m]."""
        return y0 + self.t_end * v0 + self.ly @ u

    def velocities(self, u: np.ndarray, v0: float) -> np.ndarray:
        """Planned velocities at the block ends [m/s]."""
        return v0 + self.lv @ u


def _make_backend(name: str, h: np.ndarray, a: np.ndarray, bu: np.ndarray, bl: np.ndarray,
                  sense: np.ndarray) -> _DAQP | _QPOases:
    if name == "daqp":
        return _DAQP(h, a, bu, bl, sense)
    if name == "qpoases":
        return _QPOases(h, a, bu, bl, sense)
    raise InputError("backend", f"must be 'daqp' or 'qpoases', got {name!r}")


class _DAQP:
    """DAQP through its persistent workspace: set up once, then only the bounds change.

    The active set of the previous solve of the same QP is kept as the warm start (DAQP keeps
    it when ``sense`` is not passed again).
    """

    def __init__(self, h: np.ndarray, a: np.ndarray, bu: np.ndarray, bl: np.ndarray,
                 sense: np.ndarray) -> None:
        import daqp

        self._n = h.shape[0]
        self.model = daqp.Model()
        # 1e-7: tight enough that the generator's exact clipping of the applied input changes
        # it by at most that much, loose enough for the degenerate vertices of bang-bang plans
        # (a rest-at-target end with every input at the limit), which DAQP calls infeasible at
        # 1e-9.
        self.model.settings = {"primal_tol": 1e-7, "iter_limit": ITER_LIMIT}
        self._limit = ITER_LIMIT
        exitflag, _ = self.model.setup(h, np.zeros(h.shape[0]), a, bu.copy(), bl.copy(), sense)
        if exitflag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {exitflag}")
        self._sense: np.ndarray | None = None
        self.iterations = 0
        """DAQP iterations of the last solve."""
        self.lam: np.ndarray = np.zeros(0)
        """The multipliers of the last solve (bounds, then rows): its active set."""

    def cold_start(self, sense: np.ndarray) -> None:
        self._sense = sense.copy()
        self.lam = np.zeros(0)  # no own working set to keep

    def warm(self, sense: np.ndarray) -> None:
        """Start the next solve from the working set ``sense`` marks (DAQP's sense bits)."""
        self._sense = sense

    def set_limit(self, limit: int) -> None:
        """At most ``limit`` iterations for the next solves."""
        if limit != self._limit:
            self.model.settings = {"iter_limit": limit}
            self._limit = limit

    def set_hessian(self, h: np.ndarray) -> None:
        flag = self.model.update(H=h)
        if flag < 0:
            raise RuntimeError(f"DAQP update of the Hessian failed with exit flag {flag}")

    def solve(self, bl: np.ndarray, bu: np.ndarray) -> tuple[QPStatus, np.ndarray]:
        if self._sense is not None:  # passing sense overrides the warm start
            flag = self.model.update(bupper=bu, blower=bl, sense=self._sense)
            self._sense = None
        else:
            flag = self.model.update(bupper=bu, blower=bl)
        if flag < 0:
            self.iterations = 0
            return QPStatus.FAILED, np.zeros(self._n)
        x, _, exitflag, info = self.model.solve()
        self.iterations = info["iterations"]
        # (DAQP leaves the multipliers as they were where a solve fails: its own working set
        # is then unknown)
        self.lam = info["lam"] if exitflag > 0 else np.zeros(0)
        if exitflag == 1:
            return QPStatus.OPTIMAL, x
        if exitflag == -1:
            return QPStatus.INFEASIBLE, x
        if exitflag == _DAQP_ITERLIMIT:
            return QPStatus.CAPPED, x
        return QPStatus.FAILED, x


@contextlib.contextmanager
def _quiet_c_output() -> Iterator[None]:
    """Silence qpOASES's banner and error messages.

    CasADi routes its plugins' printing through Python's ``sys.stdout``; anything written
    by C++ directly goes to file descriptors 1 and 2. Both are muted.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


class _QPOases:
    """CasADi's qpOASES (the paper's solver), for cross-checking and latency comparison.

    qpOASES prints a banner and its infeasibility messages from C++; they are silenced per
    call, which is part of the latency this backend is measured with.
    """

    def __init__(self, h: np.ndarray, a: np.ndarray, bu: np.ndarray, bl: np.ndarray,
                 sense: np.ndarray) -> None:
        try:
            import casadi
        except ImportError:
            raise InputError("backend",
                "'qpoases' needs CasADi: pip install 'eomotion[qpoases]'") from None
        n = h.shape[0]
        self.n = n
        self.h, self.a, self.g = casadi.DM(h), casadi.DM(a), casadi.DM.zeros(n)
        opts: dict[str, Any] = {"printLevel": "none", "error_on_fail": False}
        with _quiet_c_output():
            self.solver = casadi.conic("qp", "qpoases",
                                       {"h": self.h.sparsity(), "a": self.a.sparsity()}, opts)

    iterations = 0
    lam: np.ndarray = np.zeros(0)

    def cold_start(self, sense: np.ndarray) -> None:
        pass  # every call through CasADi starts afresh

    def warm(self, sense: np.ndarray) -> None:
        pass

    def set_limit(self, limit: int) -> None:
        pass  # qpOASES through CasADi: no per-solve cap

    def set_hessian(self, h: np.ndarray) -> None:
        import casadi

        self.h = casadi.DM(h)

    def solve(self, bl: np.ndarray, bu: np.ndarray) -> tuple[QPStatus, np.ndarray]:
        n = self.n
        with _quiet_c_output():
            sol = self.solver(h=self.h, g=self.g, a=self.a, lbx=bl[:n], ubx=bu[:n],
                              lba=bl[n:], uba=bu[n:])
        x = np.asarray(sol["x"]).ravel()
        stats = self.solver.stats()
        if stats.get("success", False):
            return QPStatus.OPTIMAL, x
        status = str(stats.get("return_status", ""))
        if "infeas" in status.lower():
            return QPStatus.INFEASIBLE, x
        return QPStatus.FAILED, x
