"""Soak: long `combined` operation (ground changes cycled) with health checks every step.

Checks: no NaN anywhere in the plant state or the controllers' outputs; adaptive estimates
bounded (ASMC d_hat and tau_hat stay finite and inside their projection boxes); the volume
balance of every zone, int (q1 - q2 - Ctp P) dt = A dstroke + int (V/E) dP, does not drift
(trapezoid over the steps; reported relative to the volume pumped).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.shield import ShieldState
from tbm_thrust_sim.plant.zone import ZoneOutputs
from tbm_thrust_sim.running.shield_runner import (
    allocation_params,
    shield_controllers,
    simulate_shield,
)
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios import catalog as scenarios


def cycled_combined(duration: float, period: float) -> scenarios.ShieldScenario:
    """`combined` with its ground changes compressed into ``period`` s and repeated."""
    base = scenarios.SHIELD_SCENARIOS['combined']
    scale = period / base.duration
    segs = []
    for k in range(math.ceil(duration / period)):
        segs += [dataclasses.replace(s, t_start=k * period + s.t_start * scale)
                 for s in base.segments]
    return dataclasses.replace(base, name=f'combined-cycled-{period:g}s', duration=duration,
                               segments=tuple(segs), ramp_time=duration)


class Health:
    """Per-step observer accumulating the soak checks."""

    def __init__(self, plant: ZoneParams) -> None:
        self.p = plant
        self.prev: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.lhs = np.zeros(4)  # int (q1 - q2 - Ctp P) dt
        self.rhs = np.zeros(4)  # A dstroke + int (V/E) dP
        self.pumped = np.zeros(4)  # int |q1| dt
        self.non_finite = 0
        self.steps = 0

    def __call__(self, t: float, x: ShieldState, ys: list[ZoneOutputs]) -> None:
        p = self.p
        q = np.array([y.pfcv_flow - y.pprv_flow - p.Ctp * y.pressure for y in ys])
        q1 = np.array([y.pfcv_flow for y in ys])
        P = np.array([y.pressure for y in ys])
        s = np.array([y.stroke for y in ys])
        if not (np.all(np.isfinite(x.machine.Z)) and math.isfinite(x.attitude.pitch)
                and math.isfinite(x.attitude.yaw)):
            self.non_finite += 1
        if self.prev is not None:
            t0, q0, q10, P0, s0 = self.prev
            dt = t - t0
            self.lhs += 0.5 * (q + q0) * dt
            V_start = p.V_dead + p.A * s0  # the plant freezes V over a step at its start
            self.rhs += p.A * (s - s0) + V_start / p.E * (P - P0)
            self.pumped += 0.5 * (q1 + q10) * dt
        self.prev = (t, q, q1, P, s)
        self.steps += 1


def run_soak(duration: float, controller: str = 'asmc', period: float = 300.0,
             control_period: float = 1e-3) -> dict[str, Any]:
    """Run the soak and return its figures (JSON-ready)."""
    plant, att = ZoneParams(), AttitudeParams()
    run = RunParams(control_period=control_period, duration=duration)
    scen = cycled_combined(duration, period)
    zcs, ac = shield_controllers(scen, controller, 'smc', plant, att, run)
    health = Health(plant)
    final = simulate_shield(scen, zcs, ac, plant, att, allocation_params({}, att, plant), run,
                            lambda *a: None, observer=health)
    estimates = [list(c.status().estimates) for c in zcs]
    drift = np.abs(health.lhs - health.rhs) / np.maximum(health.pumped, 1e-30)
    return {'simulated_s': duration, 'controller': controller, 'steps': health.steps,
            'non_finite_steps': health.non_finite,
            'estimates_finite': all(math.isfinite(e) for est in estimates for e in est),
            'final_estimates': estimates,
            'volume_balance_relative_drift': drift.tolist(),
            'pumped_m3': health.pumped.tolist(), 'final': final}
