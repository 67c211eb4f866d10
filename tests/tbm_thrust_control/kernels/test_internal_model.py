"""The internal model of a periodic moment (kernels.attitude_kernel.internal_model): the
resonant term k_r (w0 sin phi + s cos phi) / (s^2 + w0^2) on the attitude error, exact for
an error held over each step; against its transfer function, and in a closed loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tbm_thrust_control.estimators.attitude_observer import internal_model_arrays
from tbm_thrust_control.kernels import attitude_kernel as ak
from tbm_thrust_control.laws.attitude_smc import AttitudePidParams

H = 1e-3
W0 = 10.0


def _arrays(k: float, phi: float, w0: float = W0) -> tuple[np.ndarray, np.ndarray]:
    p = dataclasses.replace(AttitudePidParams(), internal_model_gain=k,
                            internal_model_omega=w0, internal_model_phase=phi)
    return ak.MC.pack(internal_model_arrays(p, H), dt=H), np.zeros(ak.MS_N)


@pytest.mark.parametrize('w', [3.0, 25.0])
@pytest.mark.parametrize('phi', [0.0, -1.876])
def test_the_response_to_a_sinusoid_is_the_transfer_functions(w: float, phi: float) -> None:
    """Away from w0 the steady-state output to e = sin(w t) has the gain and phase of
    R(jw) = (w0 sin phi + jw cos phi) / (w0^2 - w^2), to the half step of the hold, behind
    the input washout a (1 - 1/z) / (1 - a/z), a = exp(-w_w h)."""
    cfg, st = _arrays(1.0, phi)
    n = round(60.0 / H)
    t = np.arange(n) * H
    out = np.array([ak.internal_model(cfg, st, 0, math.sin(w * tk)) for tk in t])
    last = slice(n - round(2 * math.pi / w * 5 / H), n)  # five periods at the end
    # least squares fit of a sin + b cos (+ the free oscillation at w0, which the
    # start leaves undamped: fitted out too)
    basis = np.stack([np.sin(w * t[last]), np.cos(w * t[last]),
                      np.sin(W0 * t[last]), np.cos(W0 * t[last])], axis=1)
    a, b, *_ = np.linalg.lstsq(basis, out[last], rcond=None)[0]
    got = complex(a, b)  # a sin + b cos = Im((a + jb) e^{jwt})
    expected = (W0 * math.sin(phi) + 1j * w * math.cos(phi)) / (W0**2 - w**2)
    expected *= np.exp(-1j * w * H / 2)  # the hold: half a step late
    a, zi = cfg[ak.MC_IM_HP], np.exp(-1j * w * H)  # the washout a (1 - 1/z) / (1 - a/z)
    expected *= a * (1 - zi) / (1 - a * zi)
    assert abs(got - expected) <= 0.01 * abs(expected)


def test_at_its_frequency_the_gain_is_unbounded() -> None:
    """e = sin(w0 t): the output grows linearly (a resonance), |M(T)| ~ T/2."""
    cfg, st = _arrays(1.0, 0.0)
    amp = []
    for k in range(round(40.0 / H)):
        ak.internal_model(cfg, st, 0, math.sin(W0 * k * H))
        if k in (round(10.0 / H), round(20.0 / H), round(40.0 / H) - 1):
            amp.append(abs(st[ak.MS_IM + 1]))
    assert amp[1] > 1.8 * amp[0]
    assert amp[2] > 3.5 * amp[0]


def test_a_periodic_moment_is_rejected_in_a_closed_loop() -> None:
    """J theta'' = M + w sin(w0 t), M = -(kp theta + kd theta') + M_r: with the internal
    model (phi from the loop's phase at w0) the error's amplitude at w0 falls by more than
    100x against the PD loop alone, which leaves w / |J w0^2 - kp + j kd w0|."""
    J, kp, kd, w = 6.2e6, 4e8, 1e8, 20e3  # a 8 rad/s PD loop on seed 001's shield
    # phase of the loop's sensitivity-weighted plant G S = 1 / (-J w0^2 + kp + j kd w0)
    phi = float(np.angle(1.0 / (-J * W0**2 + kp + 1j * kd * W0)))

    def run(k: float) -> float:
        cfg, st = _arrays(k, phi)
        th = om = 0.0
        tail = []
        for n in range(round(60.0 / H)):
            t = n * H
            m = -(kp * th + kd * om) + ak.internal_model(cfg, st, 0, -th)
            sub = 10  # the body integrated finer than the control step, the moment held
            for j in range(sub):
                acc = (m + w * math.sin(W0 * (t + j * H / sub))) / J
                om += acc * H / sub
                th += om * H / sub
            if t > 50.0:
                tail.append(abs(th))
        return max(tail)

    alone = run(0.0)
    assert alone == pytest.approx(w / abs(-J * W0**2 + kp + 1j * kd * W0), rel=0.05)
    assert run(3e8) < alone / 100


def test_the_washout_leaves_no_stiffness_at_dc() -> None:
    """A constant error gives no lasting moment (the resonant term alone would settle at
    k_r sin(phi)/w0 e, a negative stiffness)."""
    cfg, st = _arrays(1.0, -1.876)
    out = [ak.internal_model(cfg, st, 0, 1e-3) for _ in range(round(20.0 / H))]
    assert abs(np.mean(out[-round(2 * math.pi / W0 / H):])) < 1e-3 * 1e-3 / W0
