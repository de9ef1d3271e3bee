"""Identifying a power model from logs (Sect. 2.2): differentiate, regress, select terms.

1. **Log.** CSV with columns ``t`` [s], ``y`` [m], ``P`` [kW], or ``t``, ``v`` [m/s],
   ``a`` [m/s²], ``P``. Time must increase strictly and be (near) uniformly sampled.
2. **Differentiator.** Savitzky–Golay (``scipy.signal.savgol_filter``, quadratic, 5
   samples): a centred least-squares polynomial, so it has no lag, is exact for quadratics
   (a constant-acceleration stretch), and at 1 kHz blurs a step of acceleration over ±2 ms
   only. With a 1 µm encoder its acceleration noise is a few tenths of m/s², whose variance is
   negligible against the squared accelerations of a motion (errors in a regressor bias its
   coefficient by var(noise)/var(signal)). Longer windows blur the steps of PTOS moves more:
   on a 200 s synthetic log (seed 1) 7 samples bias c1 by +4 %, 11 samples by +11 %; 5 by
   −1.2 % (``docs/identify.md``).
3. **Regression.** Ordinary least squares of ``P`` on the monomials of ``(v, a, |v|)`` up to
   degree 2 — ``1, v, a, |v|, v^2, a^2, a*v, a*|v|, v*|v|`` — with standard errors,
   t-statistics and two-sided p-values (``scipy.stats.t``).
4. **Backward elimination.** Repeatedly drop the weakest term — the largest p-value, or else
   the smallest contribution to the energy — while it is insignificant (p > 0.01) or
   negligible: ``Σ |c_j x_j| / Σ |P| < 1 %`` (its share of the power the meter saw; absolute
   values, because a term like ``a*v`` integrates to nearly nothing over rest-to-rest moves
   yet carries the mechanical power). The standby term ``1`` is always kept. On logs like the
   paper's this keeps exactly ``{1, v^2, a*v, a^2}``.

Online (:class:`OnlineEstimator`): a Kalman filter on the coefficients of the same terms,
fed at the loop rate from the drive's meter, for a model that drifts while the axis works.
"""

from __future__ import annotations

import csv
import io
import math
import os
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats
from scipy.signal import lfilter, savgol_filter

from eomotion import metering
from eomotion.core import _checks
from eomotion.core._io import MAX_CSV_BYTES, open_input
from eomotion.core.errors import InputError
from eomotion.core.power import COEFF_MAX, PowerModel

TERMS = ("1", "v", "a", "|v|", "v^2", "a^2", "a*v", "a*|v|", "v*|v|")
"""Candidate monomials, named as in the JSON output."""
SG_WINDOW, SG_ORDER = 5, 2
MIN_STEP_S = 1e-6
"""Shortest time step of a log [s]."""
LOG_RANGES = {"t": 1e7, "y": 1e3, "v": 1e3, "a": 1e6, "P": 1e6}
"""Largest magnitude of each log column (time [s], position [m], velocity [m/s],
acceleration [m/s²], power [kW]): far beyond any servo axis, well inside the range where the
regressors (squares and products) stay finite."""
LOG_UNITS = {"t": "time [s]", "y": "position [m]", "v": "velocity [m/s]",
             "a": "acceleration [m/s²]", "P": "power [kW]"}
P_DROP = 0.01
SHARE_DROP = 0.01
MIN_SAMPLES = 50


@dataclass(frozen=True)
class Log:
    """A power log: ``t`` [s], ``v`` [m/s], ``a`` [m/s²], ``P`` [kW], all of one length."""

    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    P: np.ndarray
    source: str = "log"


@dataclass(frozen=True)
class Fit:
    """The identified model.

    Attributes
    ----------
    terms : tuple of str
        The kept terms.
    coefficients : dict
        Kept term → coefficient [kW per unit of the term].
    stderr, t_stat, p_value : dict
        Per kept term.
    r2 : float
        Coefficient of determination of the final fit.
    samples : int
    dropped : tuple of (str, str)
        Eliminated terms in order, with the reason.
    """

    terms: tuple[str, ...]
    coefficients: dict
    stderr: dict
    t_stat: dict
    p_value: dict
    r2: float
    samples: int
    dropped: tuple[tuple[str, str], ...]

    def power_model(self) -> PowerModel:
        """The fit as a :class:`PowerModel` (c0, c1, c2, c3 from 1, v^2, a*v, a^2).

        Raises ``ValueError`` when other terms were kept (the MPC's objective has only these)
        or a coefficient is out of a PowerModel's range (e.g. a log in W rather than kW).
        """
        extra = [t for t in self.terms if t not in ("1", "v^2", "a*v", "a^2")]
        if extra:
            raise InputError("log", message=(
                f"the identified model keeps {', '.join(extra)}, which a "
                f"PowerModel (c0 + c1 v² + c2 a v + c3 a²) cannot hold"))
        c = self.coefficients
        try:
            return PowerModel(c0=c.get("1", 0.0), c1=c.get("v^2", 0.0), c2=c.get("a*v", 0.0),
                              c3=c.get("a^2", 0.0))
        except ValueError as exc:
            raise InputError("log", message=(
                f"the identified coefficients make no PowerModel: {exc} (is P "
                f"in kW, v in m/s and a in m/s²?)")) from None

    def to_dict(self) -> dict:
        """JSON-ready: terms, coefficients c0..c3 (as a PowerModel would hold them), all terms'
        statistics, r², samples."""
        names = {"1": "c0", "v^2": "c1", "a*v": "c2", "a^2": "c3"}
        return {"terms": list(self.terms),
                "coefficients": {names.get(t, t): self.coefficients[t] for t in self.terms},
                "stderr": {names.get(t, t): self.stderr[t] for t in self.terms},
                "t_stat": {names.get(t, t): self.t_stat[t] for t in self.terms},
                "p_value": {names.get(t, t): self.p_value[t] for t in self.terms},
                "r2": self.r2, "samples": self.samples,
                "dropped": [{"term": t, "reason": r} for t, r in self.dropped]}


def read_log(path: str | os.PathLike) -> Log:
    """Read and check a CSV log; any problem raises ``ValueError`` naming the file."""
    p = Path(path)
    name = f"log {str(p)!r}"
    header, data, row = _read_rows(p, name)
    has_va = {"t", "v", "a", "P"} <= set(header)
    if data.shape[0] < MIN_SAMPLES:
        raise InputError(name, f"has {data.shape[0]} rows; at least {MIN_SAMPLES} are "
                               f"needed")
    col = {h: data[:, i] for i, h in enumerate(header)}
    for h in ("t", "P") + (("v", "a") if has_va else ("y",)):
        bad = np.flatnonzero(~np.isfinite(col[h]))
        if bad.size:
            raise InputError(name, f": column {h} is not finite at row {row[bad[0]]}")
    t = col["t"]
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        what = "duplicate" if dt[k] == 0 else "decreasing"
        raise InputError(name, f": time is {what} at row {row[k + 1]} "
                               f"(t = {float(t[k + 1])!r})")
    if dt.min() < MIN_STEP_S:
        k = int(np.argmin(dt))
        raise InputError(name, f": time steps must be >= {MIN_STEP_S:g} s (a meter's sampling), "
                               f"got {float(dt[k]):g} s at row {row[k + 1]}")
    for h, hi in LOG_RANGES.items():
        if h in col and np.max(np.abs(col[h])) > hi:
            k = int(np.argmax(np.abs(col[h])))
            raise InputError(name, f": column {h} must be within ±{hi:g} (a servo axis' "
                                   f"{LOG_UNITS[h]}), got {float(col[h][k]):g} at row {row[k]}")
    if has_va:
        v, a = col["v"], col["a"]
    else:
        if np.max(np.abs(dt - np.median(dt))) > 0.01 * np.median(dt):
            raise InputError(name, f": differentiating y needs uniform sampling; steps range "
                                   f"from {dt.min():g} to {dt.max():g} s")
        v, a = differentiate(col["y"], float(np.median(dt)))
    return Log(t=t, v=v, a=a, P=col["P"], source=name)


def _read_rows(p: Path, name: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The header, the rows as floats (one row a line) and each row's line number in the
    file (the header's is 1); blank lines are skipped, any other row must have the header's
    fields, all of them numbers. Streams the file (a log may be hundreds of MB): the text of
    one row at a time, the numbers as float64."""
    values, lines = array("d"), array("q")
    try:
        with open_input(p, "log", max_bytes=MAX_CSV_BYTES) as raw, \
                io.TextIOWrapper(raw, encoding="utf-8", newline="") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader)]
            if not ({"t", "y", "P"} <= set(header) or {"t", "v", "a", "P"} <= set(header)):
                raise InputError(name, f"needs columns t, y, P or t, v, a, P; it has "
                                       f"{', '.join(header) or 'none'}")
            width = len(header)
            for fields in reader:
                if not fields:
                    continue
                if len(fields) != width:
                    raise InputError(name,
                        f": row {reader.line_num} has {len(fields)} fields, the header "
                        f"({', '.join(header)}) has {width}")
                try:
                    values.extend([float(x) for x in fields])
                except ValueError:
                    h, x = next((h, x) for h, x in zip(header, fields) if not _is_number(x))
                    raise InputError(name, f": row {reader.line_num}, column {h}: {x!r} is "
                                           f"not a number") from None
                lines.append(reader.line_num)
    except StopIteration:
        raise InputError(name, "is empty") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(name, f"is not a readable CSV file: {exc}") from None
    return header, np.frombuffer(values, dtype=float).reshape(-1, width), np.asarray(lines)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def differentiate(y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of uniformly sampled positions (Savitzky–Golay, no lag)."""
    v = savgol_filter(y, SG_WINDOW, SG_ORDER, deriv=1, delta=dt, mode="interp")
    a = savgol_filter(y, SG_WINDOW, SG_ORDER, deriv=2, delta=dt, mode="interp")
    return v, a


def regressors(v: np.ndarray, a: np.ndarray) -> dict[str, np.ndarray]:
    """The candidate monomials evaluated on the samples."""
    av = np.abs(v)
    return {"1": np.ones_like(v), "v": v, "a": a, "|v|": av, "v^2": v * v, "a^2": a * a,
            "a*v": a * v, "a*|v|": a * av, "v*|v|": v * av}


def _ols(x: np.ndarray, p: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float] | None:
    n, k = x.shape
    coef, _, rank, _ = np.linalg.lstsq(x, p, rcond=None)
    if rank < k:
        return None
    resid = p - x @ coef
    dof = max(n - k, 1)
    sigma2 = float(resid @ resid) / dof
    cov = sigma2 * np.linalg.inv(x.T @ x)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        tstat = np.where(se > 0, coef / se, np.inf)
    pval = 2.0 * stats.t.sf(np.abs(tstat), dof)
    tss = float(((p - p.mean()) ** 2).sum())
    r2 = 1.0 - float(resid @ resid) / tss if tss > 0 else 1.0
    return coef, se, tstat, pval, r2


def fit(log: Log, *, terms: tuple[str, ...] = TERMS, p_drop: float = P_DROP,
        share_drop: float = SHARE_DROP) -> Fit:
    """OLS with backward elimination (module docstring)."""
    reg = regressors(log.v, log.a)
    if float(np.ptp(log.P)) == 0.0 or float(np.ptp(log.v)) == 0.0:
        raise InputError("log", message=(
            f"{log.source}: the signal is constant (no motion, or a constant "
            f"power reading): nothing to identify"))
    kept = list(terms)
    dropped = []
    total = float(np.sum(np.abs(log.P)))
    while True:
        x = np.column_stack([reg[t] for t in kept])
        res = _ols(x, log.P)
        if res is None:
            raise InputError("log", message=(
                f"{log.source}: the regression is singular (terms "
                f"{', '.join(kept)} are not independent on this log)"))
        coef, se, tstat, pval, r2 = res
        share = np.array([float(np.sum(np.abs(c * reg[t]))) / total for c, t in zip(coef, kept)])
        candidates = [i for i, t in enumerate(kept) if t != "1"]
        weak = [i for i in candidates if pval[i] > p_drop or share[i] < share_drop]
        if not weak:
            break
        worst_p = max(weak, key=lambda i: pval[i])
        if pval[worst_p] > p_drop:
            i, why = worst_p, f"p = {pval[worst_p]:.3g} > {p_drop:g}"
        else:
            i = min(weak, key=lambda j: share[j])
            why = f"{share[i] * 100:.2g} % of the energy < {share_drop * 100:g} %"
        dropped.append((kept[i], why))
        kept.pop(i)
    return Fit(terms=tuple(kept),
               coefficients={t: float(c) for t, c in zip(kept, coef)},
               stderr={t: float(s) for t, s in zip(kept, se)},
               t_stat={t: float(s) for t, s in zip(kept, tstat)},
               p_value={t: float(s) for t, s in zip(kept, pval)},
               r2=float(r2), samples=int(log.P.size), dropped=tuple(dropped))


def model_energy(model: PowerModel, log: Log) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative energy [kJ] of a log, model-based and measured (trapezoid in time)."""
    p_model = np.asarray(model.power(log.v, log.a), dtype=float)
    dt = np.diff(log.t)
    return metering.log_energy(p_model, dt), metering.log_energy(log.P, dt)


@dataclass(frozen=True)
class Validation:
    """A model's energy against the meter's on one log (Fig. 2).

    Attributes
    ----------
    name : str
        The log's name.
    t : ndarray
        Times [s].
    model_kJ, measured_kJ : ndarray
        Cumulative energy [kJ], model-based and measured.
    """

    name: str
    t: np.ndarray
    model_kJ: np.ndarray
    measured_kJ: np.ndarray

    @property
    def error(self) -> float | None:
        """Total model energy over the measured one, minus 1; None without measured energy."""
        meas = float(self.measured_kJ[-1])
        return None if meas == 0 else float(self.model_kJ[-1]) / meas - 1.0

    def to_dict(self) -> dict:
        """JSON-ready totals."""
        return {"log": self.name, "model_kJ": float(self.model_kJ[-1]),
                "measured_kJ": float(self.measured_kJ[-1]), "error": self.error}


def validate(model: PowerModel, logs: Sequence[tuple[str, Log]]) -> list[Validation]:
    """:func:`model_energy` of ``model`` on each named log."""
    out = []
    for name, log in logs:
        e_model, e_meas = model_energy(model, log)
        out.append(Validation(name, log.t, e_model, e_meas))
    return out


# -- online estimation ---------------------------------------------------------------------

@dataclass(frozen=True)
class OnlineSettings:
    """Tuning of :class:`OnlineEstimator`, relative to the prior model.

    Parameters
    ----------
    prior_std : float
        Initial standard deviation of every coefficient, relative to its prior value [-].
        Default 0.3.
    drift_rate : float
        Random-walk rate of every coefficient, relative to its prior value per √s [1/√s]:
        the process noise of the Kalman filter. Default 0.004 (over 10 minutes ±10 % one
        sigma: a warming motor's copper loss or a drifting friction).
    noise : float
        Standard deviation of one meter sample as the filter assumes it [kW]. Default 0.01
        (10 W, twice the synthetic meter's 5 W: the lag and the Coulomb terms the model
        cannot hold are noise to it).
    max_std : float
        Upper bound of every coefficient's filter deviation and of its bias, relative to its
        prior [-] (so ``std()`` is at most √2 of it): a direction no sample excites (c1, c2,
        c3 at rest) stops growing there. Default 0.3.
    max_drift_rate : float
        Fastest linear drift of ``c0``, ``c1``, ``c3`` the reported deviation covers,
        relative to the prior per second [1/s] (:meth:`OnlineEstimator.bias`); it does not
        change the estimate. Default 0.005 (0.5 %/s: a copper loss warming at 1.3 K/s,
        0.39 %/K; 30 % a minute).
    max_coulomb : float
        Largest Coulomb friction force the reported deviation covers [N]: Eq. 4 has no term
        for it, its power goes into the other coefficients (mostly ``c1``). Default 2 (twice
        the synthetic meter's 1 N, as ``noise`` is twice its noise). With both 0 the
        deviation is the filter's own.
    lag : float
        Time constant of the meter's first-order lag [s] (0: none). The regressors are
        filtered with the same lag, so the meter's filtered power is still linear in the
        coefficients. Default 0.
    """

    prior_std: float = 0.3
    drift_rate: float = 0.004
    noise: float = 0.01
    max_std: float = 0.3
    lag: float = 0.0
    max_drift_rate: float = 0.005
    max_coulomb: float = 2.0

    def __post_init__(self) -> None:
        for name in ("prior_std", "drift_rate", "noise", "max_std"):
            _checks.positive(name, getattr(self, name))
        _checks.within("max_drift_rate", self.max_drift_rate, 0.0, 10.0, "1/s (relative)")
        _checks.within("max_coulomb", self.max_coulomb, 0.0, 1e4, "N")
        _checks.within("lag", self.lag, 0.0, 10.0, "s")
        if self.max_std < self.prior_std:
            raise InputError("max_std", f"must be >= prior_std = {self.prior_std!r}, got "
                                        f"{self.max_std!r}")


class OnlineEstimator:
    """Recursive estimate of (c0, c1, c2, c3) from measured power, velocity and acceleration.

    A Kalman filter on the coefficients (random walk, ``OnlineSettings.drift_rate``) with
    the meter's power as the measurement of ``c0 + c1 v² + c2 a·v + c3 a²``; the coefficients
    are scaled by the prior's so that all four are of order one. Samples arrive in blocks
    (those of one generator step, or a stretch at rest): the process noise of the block's
    duration is added, then all its samples are taken in at once in information form
    (``P⁻¹ += ΦᵀΦ/R``), which for a constant coefficient vector is exactly the sequential
    filter. Regularised in two ways against stretches that excite only some coefficients (at
    rest only ``c0``): the update moves the estimate only along excited directions (and along
    their correlations, which such a stretch itself removes), and every coefficient's
    variance is capped at ``max_std``, so an unexcited one neither drifts nor becomes a
    hair-trigger. After each block the estimate is projected onto ``c0, c1, c3 >= 0``.

    Parameters
    ----------
    prior : PowerModel
        Starting estimate and scale. Default ``PowerModel.table1()``. Coefficients of 0 are
        scaled as Table 1's.
    settings : OnlineSettings
        Default ``OnlineSettings()``.
    dt : float
        Sample period of the meter [s]. Default 1e-3.
    """

    def __init__(self, prior: PowerModel | None = None, settings: OnlineSettings | None = None,
                 *, dt: float = 1e-3) -> None:
        self.prior = _checks.instance("prior", prior, PowerModel, optional=True) \
            or PowerModel.table1()
        self.settings = _checks.instance("settings", settings, OnlineSettings, optional=True) \
            or OnlineSettings()
        self.dt = _checks.within("dt", dt, 1e-6, 1.0, "s")
        ref = np.array([getattr(PowerModel.table1(), c) for c in ("c0", "c1", "c2", "c3")])
        p = np.array([self.prior.c0, self.prior.c1, self.prior.c2, self.prior.c3])
        self._scale = np.where(np.abs(p) > 0, np.abs(p), ref)
        self._theta = p / self._scale
        s = self.settings
        self._cov = np.eye(4) * s.prior_std**2
        self._q = s.drift_rate**2  # per second, scaled units
        self._r = s.noise**2
        self._beta = 1.0 if s.lag == 0.0 else -math.expm1(-self.dt / s.lag)
        self._zi: np.ndarray | None = None  # lag filter state of the regressors
        self._lag_s = np.zeros((4, 4))  # d(error)/d(drift rate) of a linear drift [s]
        self._coulomb_s = np.zeros(4)  # d(error)/d(Coulomb force) [1/N]
        self._rate = np.array([1.0, 1.0, 0.0, 1.0]) * s.max_drift_rate  # c2 is the mass
        self.samples = 0
        self.time_s = 0.0

    def model(self) -> PowerModel:
        """The current estimate as a :class:`PowerModel` [kW …]."""
        c = np.clip(self._theta * self._scale, [0.0, 0.0, -COEFF_MAX, 0.0], COEFF_MAX)
        return PowerModel(c0=float(c[0]), c1=float(c[1]), c2=float(c[2]), c3=float(c[3]))

    def std(self) -> dict[str, float]:
        """One-sigma uncertainty of each coefficient [its unit], by name c0 … c3.

        ``√(filter_std² + bias²)``: the Kalman filter's own deviation (noise and random
        walk, :meth:`filter_std`) and the largest bias that what the filter does not model
        can leave (:meth:`bias`: a linear drift up to ``OnlineSettings.max_drift_rate``,
        Coulomb friction up to ``max_coulomb``). Meaning: if the truth stays within those
        allowances, ``|estimate − truth| ≤ 3·std`` with probability ≥ 99.5 % (a bias at most
        ``b`` and Gaussian noise of ``σ``: ``3√(σ² + b²) − b ≥ 2.83 σ``).
        """
        sd = np.sqrt(np.diag(self._cov) + self._bias() ** 2) * self._scale
        return {f"c{i}": float(x) for i, x in enumerate(sd)}

    def filter_std(self) -> dict[str, float]:
        """The Kalman filter's own one-sigma deviation [each coefficient's unit]: what the
        noise and the random walk of ``drift_rate`` leave, without any bias."""
        sd = np.sqrt(np.diag(self._cov)) * self._scale
        return {f"c{i}": float(x) for i, x in enumerate(sd)}

    def bias(self) -> dict[str, float]:
        """Largest bias [each coefficient's unit] of the estimate now from what the filter
        does not model: a linear drift of ``c0``, ``c1``, ``c3``, each no faster than
        ``OnlineSettings.max_drift_rate``, and Coulomb friction up to ``max_coulomb``.

        The update is linear: a drift at rates ``ρ`` (relative per second) leaves the error
        ``S·ρ`` and a Coulomb force ``γ`` the error ``T·γ``, the sensitivities ``S`` [s] (in
        effect the age of the information) and ``T`` [1/N] propagated block by block with
        the filter's own gains; the bound is ``|S|·ρ_max + |T|·γ_max``.
        """
        return {f"c{i}": float(x) for i, x in enumerate(self._bias() * self._scale)}

    def _bias(self) -> np.ndarray:
        # capped at max_std like the filter's own deviation: a coefficient no sample has
        # informed for long (c1 over a long rest) keeps std() at most √2·max_std of its prior
        b = np.abs(self._lag_s) @ self._rate + np.abs(self._coulomb_s) * self.settings.max_coulomb
        return np.minimum(b, self.settings.max_std)

    def update(self, v: np.ndarray, a: np.ndarray, p: np.ndarray) -> None:
        """Take in a block of consecutive samples.

        Parameters
        ----------
        v, a : ndarray, shape (n,)
            The axis' velocity [m/s] and acceleration (drive force per nominal mass) [m/s²].
        p : ndarray, shape (n,)
            The meter's power [kW] at the same samples.
        """
        v = np.asarray(v, dtype=float)
        a = np.asarray(a, dtype=float)
        p = np.asarray(p, dtype=float)
        n = v.size
        if a.shape != v.shape or p.shape != v.shape or v.ndim != 1:
            raise InputError("v", message=(
                f"v, a and p must be 1-D arrays of one length, got shapes "
                f"{v.shape}, {a.shape}, {p.shape}"))
        if n == 0:
            return
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(a)) and np.all(np.isfinite(p))):
            raise InputError("v", message="v, a and p must be finite")
        phi = np.vstack([np.ones(n), v * v, a * v, a * a]) * self._scale[:, None]
        # the power of 1 N of Coulomb friction [kW/N], a term Eq. 4 has none for: F_c·|v|
        # and copper's cross term 2·k_cu·m·a·F_c·sgn v, k_cu·m = c3/c2 (the prior's)
        psi = (np.abs(v) + 2.0 * self._scale[3] / self._scale[2] * a * np.sign(v)) / 1e3
        rows = np.vstack([phi, psi])
        if self._beta < 1.0:
            if self._zi is None:  # the meter starts settled: so do the regressors
                self._zi = (1.0 - self._beta) * rows[:, :1]
            rows, self._zi = lfilter([self._beta], [1.0, self._beta - 1.0], rows, axis=1,
                                     zi=self._zi)
        self._absorb(rows[:4], rows[4], p, n * self.dt)
        self.samples += n
        self.time_s += n * self.dt

    def rest(self, p: np.ndarray) -> None:
        """Take in meter samples [kW] of a stretch at rest (v = a = 0)."""
        p = np.asarray(p, dtype=float)
        self.update(np.zeros(p.size), np.zeros(p.size), p)

    def _absorb(self, phi: np.ndarray, psi: np.ndarray, p: np.ndarray,
                duration: float) -> None:
        s = self.settings
        pred = self._cov + np.eye(4) * (self._q * duration)
        info = np.linalg.inv(pred) + (phi @ phi.T) / self._r
        cov = np.linalg.inv(info)
        cov = 0.5 * (cov + cov.T)
        resid = p - phi.T @ self._theta
        theta = self._theta + cov @ (phi @ resid) / self._r
        # a linear drift: the truth moved by ρ·duration since the last block and by
        # -ρ·(time to the block's end) at each sample; the update is linear in that error
        ages = (np.arange(p.size)[::-1] * self.dt)[None, :]
        self._lag_s = cov @ (np.linalg.solve(pred, self._lag_s - duration * np.eye(4))
                             - (phi @ (phi * ages).T) / self._r)
        # unmodelled Coulomb friction γ [N]: the residual holds ψ·γ, the error moves by the
        # same gains
        self._coulomb_s = cov @ (np.linalg.solve(pred, self._coulomb_s) + phi @ psi / self._r)
        theta[[0, 1, 3]] = np.maximum(theta[[0, 1, 3]], 0.0)  # physical: c0, c1, c3 >= 0
        cap = s.max_std**2
        d = np.sqrt(np.minimum(1.0, cap / np.maximum(np.diag(cov), 1e-300)))
        self._cov = cov * d[:, None] * d[None, :]
        self._theta = theta
