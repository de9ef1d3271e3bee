"""The joint QP of :class:`~eomotion.machines.bus_mpc.BusEOMPC`: the axes' energy QPs of one
horizon and the DC link as one convex QP, linearised at a point (the method is in
:mod:`eomotion.machines.bus_mpc`'s docstring). A mixin: the planner holds the state it reads
(the link's charge, the clock, the caches, the warm start)."""

from __future__ import annotations

from typing import Any

import numpy as np

_REG = 1e-6
"""A tie-breaker on the link's variables [1/kJ] (DAQP wants a positive-definite Hessian)."""
_NEAR = 0.05
"""An axis' row enters the joint QP at once if the independent plan is within this share of
its range from a bound (else only if the solution crosses it)."""
_NEAR_POWER = 0.25
"""A power row enters at once if the independent plan's power is within this share of the
peak limit."""
_CROSS_TOL = 1e-7
"""How far a left-out row may be crossed before it is added [its unit]."""
_GENERATION_ROUNDS = 6
"""Rounds of adding crossed rows at most."""


class LinkQP:
    """The link's QP parts of the planner (see the module's docstring)."""

    axes: list[Any]
    machine: Any
    ts: float
    cap_kJ: float
    store_use_s: float
    iterations: int
    _clock: float
    _active: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    _weights: list[np.ndarray]
    _spill_weight: float
    _maps_cache: dict[tuple[int, int, bytes], tuple[np.ndarray, ...]]

    def _cost(self, k: int, tau: float) -> np.ndarray:
        raise NotImplementedError

    def _energy_maps(self, k: int, qp: Any) -> tuple[np.ndarray, ...]:
        """Block ``j``'s ``z_j = Zu_j u + Zx_j x0`` (block-start state and input), its cost
        ``Q_j`` and the same ``z`` at the block's end: arrays of shape (m, n+1, m),
        (m, n+1, n), (m, n+1, n+1), (m, n+1, m), (m, n+1, n)."""
        phi_end, gam_end = qp.block_maps()
        m, n = gam_end.shape[0], phi_end.shape[1]
        zu = np.zeros((m, n + 1, m))
        zx = np.zeros((m, n + 1, n))
        zu[1:, :n, :] = gam_end[:-1]
        zx[0, :n, :] = np.eye(n)
        zx[1:, :n, :] = phi_end[:-1]
        zu[np.arange(m), n, np.arange(m)] = 1.0
        key = (k, int(qp.samples), qp.blocks.tobytes())
        cached = self._maps_cache.get(key)
        if cached is not None:
            return cached
        taus = qp.blocks * self.ts
        q = np.stack([self._cost(k, float(t)) for t in taus])
        zue = np.zeros((m, n + 1, m))
        zxe = np.zeros((m, n + 1, n))
        zue[:, :n, :] = gam_end
        zxe[:, :n, :] = phi_end
        zue[np.arange(m), n, np.arange(m)] = 1.0
        # and half-way through each block: x(t + τ/2) = A_h x + B_h u
        model = self.axes[k].model
        zum, zxm = np.zeros((m, n + 1, m)), np.zeros((m, n + 1, n))
        for j, t in enumerate(taus):
            a_h, b_h = model.discrete(float(t) / 2.0)
            zum[j, :n, :] = a_h @ zu[j, :n, :] + np.outer(b_h, np.eye(m)[j])
            zxm[j, :n, :] = a_h @ zx[j, :n, :]
        zum[np.arange(m), n, np.arange(m)] = 1.0
        maps = (zu, zx, q, zue, zxe, zum, zxm)
        if len(self._maps_cache) > 4096:  # a long run: horizons of old moves
            self._maps_cache.clear()
        self._maps_cache[key] = maps
        return maps

    def _powers(self, k: int, maps: tuple[np.ndarray, ...], x0: np.ndarray, u: np.ndarray
                ) -> np.ndarray:
        """Axis ``k``'s power [kW] at every block's start, end and middle (its input held)."""
        w = self._weights[k]
        out = []
        for zz_u, zz_x in ((maps[0], maps[1]), (maps[3], maps[4]), (maps[5], maps[6])):
            zz = zz_u @ u + zz_x @ x0
            out.append(np.einsum("ka,ab,kb->k", zz, w, zz))
        return np.concatenate(out)

    def _block_energies(self, maps: tuple[np.ndarray, ...], x0: np.ndarray, u: np.ndarray
                        ) -> np.ndarray:
        zu, zx, q = maps[:3]
        z = zu @ u + zx @ x0  # (m, n+1)
        return np.einsum("ka,kab,kb->k", z, q, z)

    def _joint_qp(self, moving: list[int], qps: list[Any], maps: dict[int, Any],
                  x0: dict[int, np.ndarray], u_bar: dict[int, np.ndarray],
                  fixed: np.ndarray, tau: np.ndarray, peak_kW: float, p_fixed: float
                  ) -> dict[int, np.ndarray] | None:
        """One convex QP of the joint problem, ``E_ik`` and ``P_i`` linearised at ``u_bar``."""
        import daqp

        m = tau.size
        n_u = m * len(moving)
        nv = n_u + 2 * m + 1  # [w (scaled inputs) …, e_1 … e_m, b_0 … b_{m-1}, s]
        h = np.zeros((nv, nv))
        f = np.zeros(nv)
        lb, ub = np.empty(nv), np.empty(nv)
        rows, rlo, rhi, rsense = [], [], [], []
        bal = np.zeros((m, nv))
        const = fixed.astype(float).copy()
        scales = []
        pow_rows = np.zeros((3 * m, nv))
        pow_const = np.full(3 * m, p_fixed)
        t_start = np.concatenate(([0.0], np.cumsum(tau)[:-1])) + self._clock
        t_end = t_start + tau
        fam_v: list[np.ndarray] = []  # each constraint's family and time: the warm start's map
        time_v: list[np.ndarray] = []
        fam_r: list[np.ndarray] = []
        time_r: list[np.ndarray] = []
        for slot, k in enumerate(moving):
            pr = qps[k][1]
            sc = pr.umax
            scales.append(sc)
            sl = slice(slot * m, (slot + 1) * m)
            h[sl, sl] = pr.h * np.outer(sc, sc)
            f[sl] = pr.f * sc
            lb[sl], ub[sl] = -1.0, 1.0
            fam_v.append(np.full(m, 1000 * (k + 1)))
            time_v.append(t_start)
            kinds, times = qps[k][0].row_keys
            fam_r.append(1000 * (k + 1) + 1 + kinds)
            time_r.append(times + self._clock)
            a = np.zeros((pr.a.shape[0], nv))
            a[:, sl] = pr.a * sc[None, :]
            rows.append(a)
            rlo.append(pr.lo)
            rhi.append(pr.hi)
            rsense.append(pr.sense)
            zu, zx, q, zue, zxe, zum, zxm = maps[k]
            z = zu @ u_bar[k] + zx @ x0[k]
            e_bar = np.einsum("ka,kab,kb->k", z, q, z)
            grad = 2.0 * np.einsum("ka,kab,kbj->kj", z, q, zu)  # dE_k/du, (m, m)
            bal[:, sl] = grad * sc[None, :]
            const += e_bar - grad @ u_bar[k]
            w = self._weights[k]
            for half, (zz_u, zz_x) in enumerate(((zu, zx), (zue, zxe), (zum, zxm))):
                zz = zz_u @ u_bar[k] + zz_x @ x0[k]
                p_bar = np.einsum("ka,ab,kb->k", zz, w, zz)
                g_p = 2.0 * np.einsum("ka,ab,kbj->kj", zz, w, zz_u)
                rows_h = slice(half * m, (half + 1) * m)
                pow_rows[rows_h, sl] = g_p * sc[None, :]
                pow_const[rows_h] += p_bar - g_p @ u_bar[k]
        ie, ib = n_u + np.arange(m), n_u + m + np.arange(m)
        h[ie, ie] = h[ib, ib] = _REG
        f[ib] = self._spill_weight
        lb[ie], ub[ie] = 0.0, self.machine.bus.storage_kJ
        lb[ib], ub[ib] = 0.0, 1e6
        # s >= e_m − P_s·R: the charge left at the horizon's end beyond what the standby
        # draws in the R seconds after it is as good as burnt
        i_s = nv - 1
        h[i_s, i_s] = _REG
        f[i_s] = 1.0
        lb[i_s], ub[i_s] = 0.0, 1e6
        # g_k = e_{k+1} − e_k + Σ E_k + b_k >= 0 (and <= P̂·τ_k)
        bal[np.arange(m), ie] = 1.0
        bal[np.arange(1, m), ie[:-1]] = -1.0
        bal[np.arange(m), ib] = 1.0
        lo = -const
        lo[0] += self.cap_kJ
        n_axis_rows = sum(r.shape[0] for r in rows)
        rows.append(bal)
        rlo.append(lo)
        rhi.append(peak_kW * tau + lo)
        rsense.append(np.zeros(m, dtype=np.intc))
        # the bus power at every block's start, end and middle, below the peak (the
        # capacitors can only lower the grid's share)
        rows.append(pow_rows)
        rlo.append(np.full(3 * m, -1e6))
        rhi.append(peak_kW - pow_const)
        rsense.append(np.zeros(3 * m, dtype=np.intc))
        left = np.zeros((1, nv))
        left[0, i_s], left[0, ie[-1]] = 1.0, -1.0
        rows.append(left)
        rlo.append(np.array([-p_fixed * self.store_use_s]))
        rhi.append(np.array([1e6]))
        rsense.append(np.zeros(1, dtype=np.intc))
        a_all = np.vstack(rows)
        bu = np.concatenate([ub, *rhi])
        bl = np.concatenate([lb, *rlo])
        sense = np.concatenate([np.zeros(nv, dtype=np.intc), *rsense]).astype(np.intc)
        fam = np.concatenate([*fam_v, np.full(m, 1), np.full(m, 2), [7], *fam_r,
                              np.full(m, 3), np.repeat([4, 5, 6], m), [8]])
        when = np.concatenate([*time_v, t_end, t_start, t_end[-1:], *time_r, t_start, t_start,
                               t_end, t_start + tau / 2, t_end[-1:]])
        # constraint generation: the rows near binding at the linearisation point first, the
        # rest only if the solution crosses them (most of an axis' boxes never bind)
        z_bar = np.concatenate([*(u_bar[k] / scales[s] for s, k in enumerate(moving)),
                                np.zeros(2 * m + 1)])
        r_bar = a_all @ z_bar
        span = np.maximum(bu[nv:] - bl[nv:], 1e-9)
        near = (np.minimum(r_bar - bl[nv:], bu[nv:] - r_bar) <= _NEAR * span) | \
            (sense[nv:] != 0)
        near[n_axis_rows:] |= True  # the balance rows always: they carry the bus
        power_start = n_axis_rows + m
        near[power_start:-1] = r_bar[power_start:-1] >= bu[nv + power_start:-1] - \
            _NEAR_POWER * np.maximum(np.abs(bu[nv + power_start:-1]), 1e-3)
        near[-1] = True
        x = None
        for _ in range(_GENERATION_ROUNDS):
            rows_k = np.flatnonzero(near)
            keep = np.concatenate([np.arange(nv), nv + rows_k])
            sense_k = sense[keep]
            warm = self._warm_sense(sense_k, fam[keep], when[keep], nv)
            x, _, flag, info = daqp.solve(h, f, a_all[rows_k], bu[keep], bl[keep], warm,
                                          primal_tol=1e-7, iter_limit=5000)
            if flag != 1 and warm is not sense_k:  # a warm start DAQP could not use: cold
                x, _, flag, info = daqp.solve(h, f, a_all[rows_k], bu[keep], bl[keep],
                                              sense_k, primal_tol=1e-7, iter_limit=5000)
            self.iterations += int(info.get("iterations", 0))
            if flag != 1 or not np.all(np.isfinite(x)):
                self._active = None
                return None
            lam = np.asarray(info["lam"])
            self._active = (fam[keep], when[keep], (lam != 0.0).astype(np.intc)
                            | ((lam < 0.0) * 2).astype(np.intc))
            r = a_all @ x
            crossed = ~near & ((r > bu[nv:] + _CROSS_TOL) | (r < bl[nv:] - _CROSS_TOL))
            if not crossed.any():
                break
            near |= crossed
        else:
            return None
        assert x is not None
        return {k: x[slot * m:(slot + 1) * m] * scales[slot]
                for slot, k in enumerate(moving)}
    def _warm_sense(self, sense: np.ndarray, fam: np.ndarray, when: np.ndarray, nv: int
                    ) -> np.ndarray:
        """``sense`` with the last joint QP's active set mapped onto this one: each
        constraint takes the flags of the last one of its family nearest in time (within
        5 ms); ``sense`` itself where there is none to map (or more than ``nv`` actives)."""
        if self._active is None:
            return sense
        old_fam, old_when, old_flags = self._active
        warm = sense.copy()
        # one sorted key per constraint: its family, then its time after now (< 1000 s)
        old_key = old_fam * 1e3 + (old_when - self._clock)
        new_key = fam * 1e3 + (when - self._clock)
        order = np.argsort(old_key, kind="stable")
        keys = old_key[order]
        pos = np.searchsorted(keys, new_key)
        left = np.clip(pos - 1, 0, keys.size - 1)
        right = np.clip(pos, 0, keys.size - 1)
        pick = np.where(np.abs(keys[left] - new_key) <= np.abs(keys[right] - new_key),
                        left, right)
        near = np.abs(keys[pick] - new_key) <= 5e-3  # same family, within 5 ms
        take = near & (sense == 0)  # equality rows keep their own flags
        warm[take] = old_flags[order[pick[take]]]
        if int(np.count_nonzero(warm & 1)) >= nv:
            return sense
        return warm
