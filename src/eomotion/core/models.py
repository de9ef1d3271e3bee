"""The axis model as a value: continuous LTI dynamics, boxes, exact ZOH, blocking, rest.

One frozen :class:`AxisModel` is read by the generators, the loop, the QPs and the reference
optimum alike; nothing else derives the dynamics. A model is

``ẋ = A x + B u``, ``|x_i| <= x̂_i`` (``inf`` = no box), ``|u| <= û``,

with named states, the index of the *position of interest* (what a move brings to the target
and the metrics judge), of the *motor velocity* and of the *equivalent acceleration* (the state
or, when ``acceleration is None``, the input) that the power model reads:
``P = c0 + c1·v_m² + c2·a·v_m + c3·a²``. "At rest at ``y``" is the equilibrium ``x = y·r`` with
``r`` the model's one rest direction (``A r = 0``, position component 1). Constructors:

- :meth:`AxisModel.rigid` — the double integrator ``(y, v)``, input acceleration (the paper's
  axis and the default everywhere);
- :meth:`AxisModel.jerk_limited` — ``(y, v, a)``, input jerk ``|j| <= ĵ``, ``|a| <= â``;
- :meth:`AxisModel.two_mass` — motor and load on a spring and damper, ``(y_m, v_m, y_l, v_l)``,
  input force per total mass; the load's position is the one of interest;
- :meth:`AxisModel.from_matrices` — a user's ``A, B`` with named states and boxes.

Discretisation is scipy's exact zero-order hold (:func:`scipy.signal.cont2discrete`); the exact
loss of a held step is Van Loan's integral of the quadratic form (:meth:`AxisModel.step_cost`),
both computed once per step length and cached.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks, _model_io
from eomotion.core._model_checks import (
    FREQUENCY_RANGE,
    _check_blocks,
    _check_controllable,
    _check_matrices,
    _square_pair,
    _tuple2,
)
from eomotion.core._zoh import _discrete, _power, _step_cost
from eomotion.core.errors import InputError, InputTypeError

KINDS = _model_io.KINDS
"""The kinds of model, as written in a model file's ``"kind"``."""
__all__ = ["DAMPING_RANGE", "DEFLECTION_MAX", "FREQUENCY_RANGE", "KINDS", "LOAD_SHARE_RANGE",
           "AxisModel", "as_model"]

DAMPING_RANGE = (0.0, 0.5)
"""Accepted two-mass damping ratios ζ [-]: up to where EOMPC's loss under the Table 1 power
model stays convex at every corner (at 40 Hz with a load share of 0.5 it is not at ζ = 1,
it is at 0.7: the damper's work makes the ``c2`` term count, see
:attr:`AxisModel.work_is_kinetic`)."""
LOAD_SHARE_RANGE = (0.05, 0.95)
"""Accepted two-mass load shares of the total mass [-]."""
DEFLECTION_MAX = 0.1
"""Most deflection of a two-mass spring under full force, as a share of the stroke ŷ."""

@dataclass(frozen=True)
class AxisModel:
    """A linear servo axis: continuous LTI dynamics with symmetric boxes (see the module).

    Build one with a constructor (:meth:`rigid`, :meth:`jerk_limited`, :meth:`two_mass`,
    :meth:`from_matrices`); the fields are its complete, hashable description.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    a_c : tuple of tuple of float, shape (n, n)
        Continuous ``A``.
    b_c : tuple of float, shape (n,)
        Continuous ``B`` (one input).
    states : tuple of str
        State names.
    input_name : str
        Name of the input (``"u"`` acceleration or force per mass, ``"j"`` jerk).
    position : int
        Index of the position of interest [m].
    motor_position, velocity : int
        Indices of the motor's position [m] and velocity [m/s] (the side the loop drives and
        the power model reads).
    acceleration : int or None
        Index of the equivalent-acceleration state [m/s²]; None: the input is it.
    state_max : tuple of float
        Box ``|x_i| <= state_max[i]`` (``inf``: none).
    input_max : float
        Box of the input ``|u| <= input_max``.
    params : tuple of (str, float)
        The constructor's parameters (for :meth:`to_dict`).
    """

    kind: str
    a_c: tuple[tuple[float, ...], ...]
    b_c: tuple[float, ...]
    states: tuple[str, ...]
    input_name: str
    position: int
    motor_position: int
    velocity: int
    acceleration: int | None
    state_max: tuple[float, ...]
    input_max: float
    params: tuple[tuple[str, Any], ...] = ()

    # -- constructors ------------------------------------------------------------------------

    @classmethod
    def rigid(cls, amax: float = 30.0, vmax: float = 3.0, ymax: float = 1.9) -> AxisModel:
        """The double integrator ``(y, v)`` with input acceleration, |u| <= â [m/s²],
        |v| <= v̂ [m/s], |y| <= ŷ [m]: the paper's axis (``Axis()``). The limits must lie
        in the ranges of :func:`eomotion.core.axis.check_limits` (``ValueError`` naming the field,
        its value and the range)."""
        from eomotion.core.axis import check_limits

        amax, vmax, ymax = check_limits(amax, vmax, ymax)
        return cls("rigid", ((0.0, 1.0), (0.0, 0.0)), (0.0, 1.0), ("y", "v"), "u",
                   0, 0, 1, None, (ymax, vmax), amax,
                   (("amax", amax), ("vmax", vmax), ("ymax", ymax)))

    @classmethod
    def jerk_limited(cls, amax: float = 30.0, vmax: float = 3.0, ymax: float = 1.9,
                     jmax: float = 2000.0) -> AxisModel:
        """The triple integrator ``(y, v, a)`` with input jerk: |j| <= ĵ [m/s³], |a| <= â,
        |v| <= v̂, |y| <= ŷ. At rest means ``v = a = 0``.

        The limits as for :meth:`rigid`, the ramp ``â/ĵ`` in
        :data:`~eomotion.core.axis.JERK_RAMP_RANGE`."""
        from eomotion.core.axis import check_jerk, check_limits

        amax, vmax, ymax = check_limits(amax, vmax, ymax)
        jmax = check_jerk(jmax, amax)
        a = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        return cls("jerk_limited", a, (0.0, 0.0, 1.0), ("y", "v", "a"), "j", 0, 0, 1, 2,
                   (ymax, vmax, amax), jmax,
                   (("amax", amax), ("vmax", vmax), ("ymax", ymax), ("jmax", jmax)))

    @classmethod
    def two_mass(cls, amax: float = 30.0, vmax: float = 3.0, ymax: float = 1.9,
                 frequency_hz: float = 8.0, damping: float = 0.02,
                 load_share: float = 0.3) -> AxisModel:
        """Motor and load masses ``m_m + m_l = 1`` on a spring and a damper.

        States ``(y_m, v_m, y_l, v_l)``; the input is the drive force per total mass
        ``u = F/m`` [m/s²] (so â keeps its meaning). With ``m_l = load_share``,
        ``μ = m_m·m_l``, the spring ``k = (2π f)²·μ`` and the damper ``d = 2ζ·2πf·μ`` act on the
        deflection ``y_l − y_m``. Boxes: |u| <= â, |v_m|, |v_l| <= v̂, |y_m|, |y_l| <= ŷ. The
        load's position is the one of interest; at rest means both velocities zero and no
        deflection.

        Parameters
        ----------
        frequency_hz : float
            Frequency ``f`` [Hz] of the mode (of the motor held by the load and vice versa:
            ``2πf = √(k/μ)``), in :data:`FREQUENCY_RANGE` (up to 0.8 of the MPCs' Nyquist
            rate, 50 Hz at Ts = 10 ms).
        damping : float
            Damping ratio ``ζ`` [-], in :data:`DAMPING_RANGE`.
        load_share : float
            Load share of the total mass ``m_l`` [-], in :data:`LOAD_SHARE_RANGE`.

        Notes
        -----
        The limits as for :meth:`rigid`; the deflection full force holds,
        ``â/((2πf)²·m_m)``, at most :data:`DEFLECTION_MAX`·ŷ.
        """
        from eomotion.core.axis import check_limits

        amax, vmax, ymax = check_limits(amax, vmax, ymax)
        f = _checks.within("frequency_hz", frequency_hz, *FREQUENCY_RANGE, "Hz")
        zeta = _checks.within("damping", damping, *DAMPING_RANGE)
        s = _checks.within("load_share", load_share, *LOAD_SHARE_RANGE)
        mm, ml = 1.0 - s, s
        mu = mm * ml
        w = 2.0 * math.pi * f
        sag = amax / (w * w * mm)  # the deflection that full force holds
        if sag > DEFLECTION_MAX * ymax:
            raise InputError("frequency_hz", message=(
                f"amax/((2π·frequency_hz)²·(1 − load_share)) (the spring's "
                f"deflection under full force) must be at most "
                f"{DEFLECTION_MAX:g}·ymax = {DEFLECTION_MAX * ymax:g} m, got "
                f"{sag:g} m (amax {amax:g} m/s², frequency_hz {f:g}, load_share "
                f"{s:g}): a stiffer spring or a lower amax"))
        k, d = w * w * mu, 2.0 * zeta * w * mu
        a = ((0.0, 1.0, 0.0, 0.0),
             (-k / mm, -d / mm, k / mm, d / mm),
             (0.0, 0.0, 0.0, 1.0),
             (k / ml, d / ml, -k / ml, -d / ml))
        return cls("two_mass", a, (0.0, 1.0 / mm, 0.0, 0.0), ("y_m", "v_m", "y_l", "v_l"), "u",
                   2, 0, 1, None, (ymax, vmax, ymax, vmax), amax,
                   (("amax", amax), ("vmax", vmax), ("ymax", ymax), ("frequency_hz", f),
                    ("damping", zeta), ("load_share", s)))

    @classmethod
    def from_matrices(cls, a: Any, b: Any, *, states: tuple[str, ...] | list[str],
                      position: int, velocity: int, state_max: Any, input_max: float,
                      motor_position: int | None = None, acceleration: int | None = None,
                      input_name: str = "u") -> AxisModel:
        """A user's continuous model ``ẋ = A x + B u``.

        Parameters
        ----------
        a : array_like, shape (n, n)
        b : array_like, shape (n,) or (n, 1)
        states : sequence of str, length n
            State names.
        position, velocity : int
            Indices of the position of interest and of the motor velocity.
        state_max : array_like, shape (n,)
            Symmetric boxes (> 0; ``inf`` for none).
        input_max : float
            Input box (> 0).
        motor_position : int or None
            Index of the motor's position (default ``position``).
        acceleration : int or None
            Index of the equivalent-acceleration state (default: the input).

        Notes
        -----
        Raises ``ValueError`` for shapes that do not match, NaN or infinite entries, an
        uncontrollable pair, no single rest direction with a nonzero position, or limits
        outside the accepted ranges: the boxes of the position, the velocity and the
        equivalent acceleration (the input's, without one) as for :meth:`rigid`, the input of a
        model with an acceleration state as a jerk (:meth:`jerk_limited`), every eigenvalue
        of ``a`` at most ``2π·40`` rad/s in size (:data:`FREQUENCY_RANGE`).
        """
        am, bm = _square_pair(a, b)
        n = am.shape[0]
        if not isinstance(states, list | tuple):
            raise InputTypeError("states", (
                f"must be a list of {n} names, got {type(states).__name__}"))
        if not isinstance(input_name, str):
            raise InputTypeError("input_name", f"must be a string, got {type(input_name).__name__}")
        names = tuple(states)
        if len(names) != n or not all(isinstance(s, str) and s for s in names):
            raise InputError("states", f"must name the {n} states, got {states!r}")
        for name, idx in (("position", position), ("velocity", velocity),
                          ("motor_position", motor_position), ("acceleration", acceleration)):
            if idx is not None:
                _checks.integer(name, idx, lo=0, hi=n - 1)
        box = np.asarray(state_max, dtype=float)
        if box.shape != (n,) or np.any(np.isnan(box)) or np.any(box <= 0.0):
            raise InputError("state_max", f"must hold {n} numbers > 0 (inf for none), "
                                          f"got {state_max!r}")
        input_max = _checks.positive("input_max", input_max)
        for name, idx in (("position", position), ("velocity", velocity),
                          ("acceleration", acceleration)):
            if idx is not None and not np.isfinite(box[idx]):
                raise InputError("state_max", (
                    f"must box the {name} state {names[idx]!r} "
                    f"(a finite limit: the generators plan within it), got inf"))
        _check_controllable(am, bm)
        model = cls("matrices", _tuple2(am), tuple(float(x) for x in bm), names,
                    str(input_name), int(position),
                    int(position if motor_position is None else motor_position), int(velocity),
                    None if acceleration is None else int(acceleration),
                    tuple(float(x) for x in box), input_max,
                    (("a", _tuple2(am)), ("b", tuple(float(x) for x in bm)),
                     ("states", names), ("position", int(position)),
                     ("velocity", int(velocity)),
                     ("state_max", tuple(float(x) for x in box)), ("input_max", input_max),
                     ("motor_position", motor_position), ("acceleration", acceleration),
                     ("input_name", str(input_name))))
        model.rest  # noqa: B018 -- raises if there is no single rest direction
        _check_matrices(model)
        return model

    # -- what the model is -------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.states)

    @functools.cached_property
    def A(self) -> np.ndarray:
        """Continuous ``A``, shape (n, n) (read-only)."""
        a = np.array(self.a_c)
        a.setflags(write=False)
        return a

    @functools.cached_property
    def B(self) -> np.ndarray:
        """Continuous ``B``, shape (n,) (read-only)."""
        b = np.array(self.b_c)
        b.setflags(write=False)
        return b

    @property
    def is_rigid(self) -> bool:
        """Whether this is the double integrator of :meth:`rigid`."""
        return self.kind == "rigid"

    @property
    def amax(self) -> float:
        """Equivalent-acceleration limit â [m/s²]."""
        return self.input_max if self.acceleration is None else self.state_max[self.acceleration]

    @property
    def vmax(self) -> float:
        """Motor-velocity limit v̂ [m/s]."""
        return self.state_max[self.velocity]

    @property
    def ymax(self) -> float:
        """Stroke of the position of interest ŷ [m]."""
        return self.state_max[self.position]

    @property
    def jmax(self) -> float:
        """Jerk limit ĵ [m/s³] (``inf`` unless the input is the jerk)."""
        return self.input_max if self.acceleration is not None else math.inf

    def axis(self) -> Any:
        """The limits as an :class:`~eomotion.core.axis.Axis` (â, v̂, ŷ)."""
        return self._axis

    @functools.cached_property
    def _axis(self) -> Any:
        from eomotion.core.axis import Axis

        return Axis(self.amax, self.vmax, self.ymax)

    @functools.cached_property
    def _load_share(self) -> float:
        return float(dict(self.params).get("load_share", 0.0))

    @functools.cached_property
    def _rest_list(self) -> list[float]:
        return [float(r) for r in self.rest]

    @functools.cached_property
    def rest(self) -> np.ndarray:
        """The rest direction ``r`` (``A r = 0``, ``r[position] = 1``), shape (n,)."""
        from scipy.linalg import null_space

        null = null_space(self.A, rcond=1e-10).T
        if null.shape[0] != 1 or abs(null[0, self.position]) < 1e-9:
            raise InputError("a", (
                f"must have exactly one rest direction (A r = 0) with a nonzero "
                f"position {self.states[self.position]!r}; it has "
                f"{null.shape[0]}"))
        r = null[0] / null[0, self.position]
        r[np.abs(r) < 1e-9] = 0.0
        r.setflags(write=False)
        return r

    @functools.cached_property
    def glide(self) -> np.ndarray:
        """The state velocity of a rigid glide: ``d`` with ``A d = r`` (least norm), so that
        ``x = y·r + v·d`` moves at speed ``v`` with no deflection and no acceleration."""
        d, *_ = np.linalg.lstsq(self.A, self.rest, rcond=None)
        d[np.abs(d) < 1e-9] = 0.0
        d.setflags(write=False)
        return d

    def state(self, y: float, v: float = 0.0) -> np.ndarray:
        """The state gliding at ``v`` [m/s] through position ``y`` [m] (``reset(y, v)``)."""
        return y * self.rest + v * self.glide

    def rest_state(self, y: float) -> np.ndarray:
        """The state at rest at ``y`` [m]."""
        return y * self.rest

    def settled(self, x: np.ndarray, target: float, tol: float) -> bool:
        """Whether ``x`` is within ``tol`` (every component) of rest at ``target``."""
        for xi, ri in zip(x.tolist() if isinstance(x, np.ndarray) else x, self._rest_list):
            if abs(xi - target * ri) > tol:
                return False
        return True

    def min_time_bound(self, x: np.ndarray, target: float) -> float:
        """A lower bound [s] on the time to rest at ``target`` from ``x``.

        Rigid and jerk-limited: the rigid bang-bang time from ``(y, v)`` (a jerk limit only
        slows). Two-mass: that of the centre of mass, a double integrator under |u| <= â and
        |v| <= v̂ that must come to rest at the target too. A user's model: 0.
        """
        vm = self.vmax
        if self.kind in ("rigid", "jerk_limited"):
            y, v = float(x[self.position]), float(x[self.velocity])
        elif self.kind == "two_mass":
            s = self._load_share
            y = (1.0 - s) * float(x[0]) + s * float(x[2])
            v = (1.0 - s) * float(x[1]) + s * float(x[3])
        else:
            return 0.0
        return self._axis.min_time(y, max(-vm, min(vm, v)), target)

    # -- discretisation ----------------------------------------------------------------------

    def discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold model at step ``dt`` [s]: ``x⁺ = Ad x + Bd u``."""
        return _discrete(self, _checks.positive("dt", dt))

    def step(self, x: np.ndarray, u: float, dt: float) -> np.ndarray:
        """The state after ``dt`` [s] with ``u`` held."""
        ad, bd = self.discrete(dt)
        return ad @ x + bd * u

    def blocked(self, ts: float, blocks: Any) -> tuple[np.ndarray, np.ndarray]:
        """Blocked model: block ``k`` lasts ``blocks[k]·ts`` with its input held (Eq. 11-12).

        Returns ``A_k = Ad^{b_k}``, shape (m, n, n), and ``B_k = Σ_{i<b_k} Ad^i Bd``,
        shape (m, n).
        """
        b = _check_blocks(blocks)
        ad, bd = self.discrete(ts)
        a_out, b_out = np.empty((b.size, self.n, self.n)), np.empty((b.size, self.n))
        for k, m in enumerate(b.tolist()):
            a_out[k], b_out[k] = _power(ad, bd, m)
        return a_out, b_out

    def sample_maps(self, ts: float, blocks: Any) -> tuple[np.ndarray, np.ndarray]:
        """The state after every sample of a blocking, as ``x_s = Φ_s x0 + Γ_s u``.

        Returns ``Φ``, shape (K, n, n), and ``Γ``, shape (K, n, m), for ``s = 1 … K``
        (``K = Σ blocks``, ``m`` blocks, ``u`` the block inputs).
        """
        b = _check_blocks(blocks)
        ad, bd = self.discrete(ts)
        k_all, n = int(b.sum()), self.n
        powers = np.empty((k_all + 1, n, n))  # Ad^0 … Ad^K
        powers[0] = np.eye(n)
        for s in range(k_all):
            powers[s + 1] = ad @ powers[s]
        # input held at sample t reaches sample s > t as Ad^(s−1−t) Bd; a block's column is
        # a difference of the prefix sums C[j] = Σ_{i<j} Ad^i Bd
        prefix = np.concatenate([np.zeros((1, n)), np.cumsum(powers[:-1] @ bd, axis=0)])
        start = np.concatenate(([0], np.cumsum(b)[:-1]))
        s_idx = np.arange(1, k_all + 1)[:, None]
        hi = np.clip(s_idx - start[None, :], 0, None)
        lo = s_idx - np.minimum((start + b)[None, :], s_idx)
        lo = np.where(hi == 0, 0, lo)
        gam = np.transpose(prefix[hi] - prefix[lo], (0, 2, 1))
        return powers[1:], gam

    @functools.cached_property
    def work_is_kinetic(self) -> bool:
        """Whether ``∫ a·v_m dt`` is the change of ``v_m²/2`` (``v̇_m = a`` exactly: the rigid
        and the jerk-limited axis): the ``c2`` term is then fixed by the start and the end of a
        move, and left out of the QPs' objectives (with it, the loss need not be convex)."""
        a, b, n = self.A, self.B, self.n
        target = np.zeros(n)
        if self.acceleration is None:
            return bool(np.all(a[self.velocity] == 0.0) and b[self.velocity] == 1.0)
        target[self.acceleration] = 1.0
        return bool(np.all(a[self.velocity] == target) and b[self.velocity] == 0.0)

    def position_states(self) -> np.ndarray:
        """Which states are positions (their rest component is not zero), shape (n,)."""
        return self.rest != 0.0

    def affine_states(self) -> np.ndarray:
        """Which states move affinely in time over a held step (``c A² = 0``, ``c A B = 0``):
        their box holds between samples whenever it holds at the block ends."""
        a, b = self.A, self.B
        a2 = a @ a
        return np.array([np.allclose(a2[i], 0.0) and abs(a[i] @ b) == 0.0
                         for i in range(self.n)])

    # -- energy ------------------------------------------------------------------------------

    def power_weights(self, power: Any) -> np.ndarray:
        """The power ``[x; u]ᵀ W [x; u]`` without ``c0``, shape (n+1, n+1) [kW]."""
        n = self.n
        ea = np.zeros(n + 1)
        ea[n if self.acceleration is None else self.acceleration] = 1.0
        ev = np.zeros(n + 1)
        ev[self.velocity] = 1.0
        w = (power.c1 * np.outer(ev, ev) + power.c3 * np.outer(ea, ea)
             + 0.5 * power.c2 * (np.outer(ev, ea) + np.outer(ea, ev)))
        return w

    def step_cost(self, power: Any, dt: float) -> np.ndarray:
        """The exact loss of a held step: ``∫₀^dt P dt − c0·dt = zᵀ Q z``, ``z = [x0; u]``.

        Van Loan's method: with ``F = [[A, B], [0, 0]]`` and ``W`` of :meth:`power_weights`,
        ``expm([[−Fᵀ, W], [0, F]]·dt) = [[·, E12], [0, E22]]`` and ``Q = E22ᵀ E12`` [kJ].
        """
        from eomotion.core.power import PowerModel

        power = _checks.instance("power", power, PowerModel)
        dt = _checks.positive("dt", dt)
        return _step_cost(self, power, dt)

    # -- files -------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """The model as a JSON-able dict ``{"kind": …, parameters…}``."""
        return _model_io.to_dict(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = "model") -> AxisModel:
        """A model from :meth:`to_dict`'s form; ``ValueError`` naming ``source`` and the key."""
        makers: dict[str, Any] = {"rigid": cls.rigid, "jerk_limited": cls.jerk_limited,
                                  "two_mass": cls.two_mass, "matrices": cls.from_matrices}
        return _model_io.from_dict(makers, data, source)

    @classmethod
    def load(cls, path: Any) -> AxisModel:
        """Read a model file (JSON of :meth:`to_dict`)."""
        return _model_io.load(cls.from_dict, path)

def as_model(axis: Any) -> AxisModel:
    """An :class:`AxisModel` from an ``Axis`` (the rigid model of its limits) or a model."""
    from eomotion.core.axis import Axis

    if isinstance(axis, AxisModel):
        return axis
    if axis is None:
        return AxisModel.rigid()
    if isinstance(axis, Axis):
        return AxisModel.rigid(axis.amax, axis.vmax, axis.ymax)
    raise InputTypeError("axis", f"must be an Axis or an AxisModel, got {type(axis).__name__}")
