"""The soil's rotational reaction relative to the bore (attitude.bore_memory): the moment
K (theta - theta_b), and the bore following the shield over its memory of advance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant import machine_kernel as mk
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.shield import ShieldModel
from tbm_thrust_sim.plant.zone import Ground

GROUNDS = [Ground(a=2e8, b=100e3)] * 4


def _step(model: ShieldModel, moments: tuple[float, float], n: int = 200) -> np.ndarray:
    x = model.initial_state()
    for k in range(n):
        x = model.step(x, [0.3] * 4, [0.8] * 4, GROUNDS, k * model.h, moments)
    return np.asarray(x.machine.S)


def test_the_bore_acts_as_the_moment_K_times_its_angle() -> None:
    """With the bore at (b_p, b_y) and a memory too long to move it, the shield moves as one
    about the fixed axis with the extra moments K (b_p, b_y) (no variations: K = k_theta)."""
    att = AttitudeParams()
    bore = (2e-3, -1.5e-3)
    held = dataclasses.replace(att, bore_memory=1000.0)
    a = ShieldModel(ZoneParams(), held, 1e-3, False, 'ideal-moment', 0.1, (1e-3, 0.5e-3),
                    bore=bore)
    b = ShieldModel(ZoneParams(), att, 1e-3, False, 'ideal-moment', 0.1, (1e-3, 0.5e-3))
    K = att.k_theta
    Sa = _step(a, (1e5, -2e4))
    Sb = _step(b, (1e5 + K * bore[0], -2e4 + K * bore[1]))
    assert abs(Sa[2] - Sb[2]) < 1e-9  # rad
    assert abs(Sa[4] - Sb[4]) < 1e-9
    # and the bore is felt: without it the shield turns otherwise
    Sc = _step(b, (1e5, -2e4))
    assert abs(Sa[2] - Sc[2]) > 1e-6
    assert abs(Sa[4] - Sc[4]) > 1e-6


def test_the_bore_follows_a_held_attitude_exponentially_over_its_memory() -> None:
    """d theta_b/dx = (theta - theta_b)/L_b: after X of advance at a constant attitude the
    bore's lag is exp(-X / L_b) of what it was (explicit steps of 1.2 um: 1e-6 of it)."""
    L_b, dx, n = 4.25, 1.2e-6, 2_000_000  # 2.4 m of advance
    body = np.zeros(15)
    body[mk.B_BORE_INV] = 1.0 / L_b
    theta, psi = 3e-3, -2e-3
    for _ in range(n):
        mk.bore_follow(body, dx, theta, psi)
    lag = math.exp(-n * dx / L_b)
    assert math.isclose(theta - body[mk.B_BORE_PITCH], theta * lag, rel_tol=1e-6)
    assert math.isclose(psi - body[mk.B_BORE_YAW], psi * lag, rel_tol=1e-6)
    # with no memory (seed 001's setting) the bore stays
    body[mk.B_BORE_INV] = 0.0
    before = body.copy()
    mk.bore_follow(body, dx, theta, psi)
    assert np.array_equal(body, before)


def test_a_shield_in_its_bore_feels_no_rotational_soil_reaction() -> None:
    """The shield starts in its bore: with the bore following, the soil's moment at the
    start is K (theta0 - theta_b) = 0 while about the fixed axis it is -K theta0."""
    att = AttitudeParams()
    follow = dataclasses.replace(att, bore_memory=4.25)
    th0 = 2e-3
    a = ShieldModel(ZoneParams(), follow, 1e-3, False, 'ideal-moment', 0.1, (th0, 0.0))
    b = ShieldModel(ZoneParams(), att, 1e-3, False, 'ideal-moment', 0.1, (th0, 0.0))
    assert a.machine.bore == (th0, 0.0)
    Sa = _step(a, (0.0, 0.0), 50)
    Sb = _step(b, (att.k_theta * th0, 0.0), 50)  # the fixed axis's -K theta0 cancelled
    assert abs(Sa[2] - Sb[2]) < 1e-9
