"""The closed loop on any axis model (:func:`eomotion.loop.sim.simulate` dispatches here).

Used when the generator plans on, or the plant is, an :class:`~eomotion.core.models.AxisModel`
other than the rigid one. The generator's reference is interpolated at the loop rate with its
own model and held input (exact ZOH: ``x(τ + dt) = Ad x(τ) + Bd u``); the tracking loop
controls the *motor side*: its error is the motor reference minus the measured motor
position, and its feed-forward is the reference's planned force per mass (the held input of a
force-driven model, the mean acceleration over the loop step of a jerk-limited one). The plant
is the rigid one of :mod:`eomotion.loop.sim` (with its friction and mass error) or a force-driven
model stepped exactly. What the trace calls ``y`` is the plant's position of interest (the load
of a two-mass plant); ``v`` and ``a`` are the motor's, which the power model reads. The energy
of a model plant is the exact integral of each held loop step (Van Loan,
:meth:`AxisModel.step_cost`).
"""

from __future__ import annotations

import numpy as np

from eomotion.core.models import AxisModel
from eomotion.loop.sim import Trace, _plant_step, _viscous_coefficients


def run_model(gen, ref_model: AxisModel, command, steps, n_sub, y0, v0, loop, plant, power,
              noise) -> Trace:
    """The loop of :func:`eomotion.loop.sim.simulate` on models (see the module docstring)."""
    dt = loop.dt
    kp, kd, ki = loop.gains()
    n = steps + 1
    t = np.arange(n) * dt
    ys, vs, acc = np.empty(n), np.empty(n), np.empty(n)
    yr, vr, uff, uu = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tg = np.empty(n)
    status = np.empty(n, dtype=object)

    pm = plant.model if plant.model is not None else AxisModel.rigid(
        gen.axis.amax, gen.axis.vmax, gen.axis.ymax)
    rigid_plant = pm.is_rigid
    q, m, coul = plant.quantisation, plant.mass_ratio, plant.coulomb
    ideal = plant.nominal
    coeffs = _viscous_coefficients(plant.viscous / m, dt)
    ad_p, bd_p = pm.discrete(dt)
    generic_ref = not ref_model.is_rigid
    ad_r, bd_r = ref_model.discrete(dt)
    rm = ref_model

    xp = pm.state(y0, v0)  # plant
    xs = np.empty((steps, pm.n))  # its states at the loop instants (the exact energy's)
    xr = rm.state(y0, v0)  # reference at the current loop instant
    held = 0.0
    sp = None
    y_m0 = xp[pm.motor_position]
    y_m0 = y_m0 if q == 0.0 else round(y_m0 / q) * q
    err_prev = y0 - (y_m0 + (noise[0] if noise is not None else 0.0))
    integ = 0.0
    for k in range(steps):
        j = k % n_sub
        if j == 0:
            if sp is not None:  # start the step from the generator's own state
                xr = np.array(sp.state) if generic_ref else np.array([sp.y, sp.v])
            tgt, ttg = command(k * dt)
            sp = gen.step(tgt, ttg)
            held = sp.u if generic_ref else sp.a
            stat = sp.status
        x_next = ad_r @ xr + bd_r * held
        if generic_ref and rm.acceleration is not None:
            ff = (x_next[rm.velocity] - xr[rm.velocity]) / dt
        else:
            ff = held
        xs[k] = xp
        ys[k] = xp[pm.position]
        vs[k] = xp[pm.velocity]
        yr[k], vr[k], uff[k], tg[k], status[k] = xr[rm.position], xr[rm.velocity], ff, tgt, stat
        y_m = xp[pm.motor_position]
        y_m = y_m if q == 0.0 else round(y_m / q) * q
        if noise is not None:
            y_m += noise[k]
        err = xr[rm.motor_position] - y_m
        u = ff + kp * err + kd * (err - err_prev) / dt + ki * integ
        err_prev = err
        integ += err * dt
        v_before = xp[pm.velocity]
        if rigid_plant and not ideal:
            y_new, v_new = _plant_step(xp[0], xp[1], u, m, coeffs, coul)
            xp = np.array([y_new, v_new])
        else:
            xp = ad_p @ xp + bd_p * u
        uu[k], acc[k] = u, (xp[pm.velocity] - v_before) / dt
        xr = x_next
    assert sp is not None  # steps >= 1: the generator stepped at least once
    ys[steps], vs[steps] = xp[pm.position], xp[pm.velocity]
    yr[steps], vr[steps] = xr[rm.position], xr[rm.velocity]
    uff[steps], tg[steps], status[steps] = uff[steps - 1], tgt, stat
    uu[-1], acc[-1] = uu[-2], acc[-2]
    if rigid_plant:
        step_e = power.step_losses(vs[:-1], acc[:-1], dt, drive=uu[:-1]) + power.c0 * dt
    else:
        z = np.column_stack([xs, uu[:-1]])
        step_e = np.einsum("ki,ij,kj->k", z, pm.step_cost(power, dt), z) + power.c0 * dt
    energy = np.concatenate(([0.0], np.cumsum(step_e)))
    return Trace(t=t, y=ys, v=vs, a=acc, y_ref=yr, v_ref=vr, u_ff=uff, u=uu, target=tg,
                 status=status, power=power.power(vs, uu), energy=energy, power_model=power)
