"""The controller's nominal model of a zone: the plant values it believes (``--set
nominal.<name>``, default the plant's), its second-order valve models driven by its own
commands (seed 000 eqs. 1, 7), and the cascade kernel's configuration built from them.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.linalg import expm

from tbm_thrust_control.kernels import cascade_kernel as ck
from tbm_thrust_control.kernels import estimator_kernel as ek
from tbm_thrust_control.spec import InputError


@dataclasses.dataclass(frozen=True)
class ZoneNominal:
    """The plant values the machine mode uses (SI), from the plant's ZoneParams by name."""

    A: float
    Ctp: float
    K_sv: float
    omega_n: float
    zeta_n: float
    K_sp: float
    K_r: float
    E: float
    V_dead: float
    omega_m: float
    zeta_m: float

    @classmethod
    def from_plant(cls, p: Mapping[str, float]) -> ZoneNominal:
        """From ZoneParams fields (SI) as a mapping."""
        try:
            return cls(**{f.name: float(p[f.name]) for f in dataclasses.fields(cls)})
        except KeyError as exc:
            raise InputError('the machine mode needs the plant parameter '
                             f'{exc.args[0]!r}') from None

    def relief_pole(self, stroke: float) -> float:
        """p_c = K_r E / (V_dead + A s), 1/s (kernels.cascade_kernel.relief_pole)."""
        return ck.relief_pole(cascade_cfg(self, 0.0), float(stroke))


def cascade_cfg(n: ZoneNominal, margin: float, bandwidth: float = 0.0, dt: float = 0.0,
                 feedforward: float = 0.0) -> np.ndarray:
    """The cascade kernel's configuration (kernels.cascade_kernel slots)."""
    return ck.CFG.pack(a=n.A, ctp=n.Ctp, k_sv=n.K_sv, k_sp=n.K_sp, k_r=n.K_r, e=n.E,
                       v_dead=n.V_dead, margin=margin, w_c=bandwidth, k_ff=feedforward, dt=dt)


def valve_zoh(K: float, omega: float, zeta: float, tau: float) -> np.ndarray:
    """Exact zero-order-hold map of y'' = w^2 (K u - y) - 2 zeta w y' over tau (seed 000
    eqs. 1, 7): the 3x3 expm of the augmented system, (y, y', u) -> (y, y', u) after tau.
    Memoized (a fresh copy each call): scipy's expm takes ~20 ms here and a run builds the
    same few maps dozens of times (controllers, their estimators, swaps)."""
    return _valve_zoh(float(K), float(omega), float(zeta), float(tau)).copy()


@functools.lru_cache(maxsize=256)
def _valve_zoh(K: float, omega: float, zeta: float, tau: float) -> np.ndarray:
    aug = np.zeros((3, 3))
    aug[0, 1] = 1.0
    aug[1, 0] = -omega**2
    aug[1, 1] = -2.0 * zeta * omega
    aug[1, 2] = omega**2 * K
    return np.asarray(expm(aug * tau))


class ValveModel:
    """The controller's nominal model of a second-order valve (seed 000 eq. 7), driven by its
    own commands: y'' = w^2 (K u - y) - 2 zeta w y', exact for a held command
    (kernels.estimator_kernel.valve_step). ``batch`` members step side by side (arrays of
    that length in and out) through the same kernel, so a member equals the single model to
    the last bit. ``state``/``slot``: the (y, y') live at state[..., slot], state[..., slot + 1]
    of an estimator's state array (a view), else in an array of its own."""

    def __init__(self, K: float, omega: float, zeta: float, dt: float,
                 batch: int | None = None, *, state: np.ndarray | None = None,
                 slot: int = 0) -> None:
        self.m = np.ascontiguousarray(valve_zoh(K, omega, zeta, dt)[:2].ravel())
        """(m0 .. m5): the first two rows of the exact map, as the kernel takes them."""
        if state is None:
            state = np.zeros(2) if batch is None else np.zeros((batch, 2))
            slot = 0
        self._st, self._slot = state, slot
        self._batch = state.ndim == 2

    @property
    def y(self) -> Any:
        """The modelled output y (a float, or an array for a batch)."""
        if self._batch:
            return self._st[:, self._slot].copy()
        return float(self._st[self._slot])

    @y.setter
    def y(self, value: Any) -> None:
        self._st[..., self._slot] = value

    @property
    def yd(self) -> Any:
        """The modelled rate y'."""
        if self._batch:
            return self._st[:, self._slot + 1].copy()
        return float(self._st[self._slot + 1])

    @yd.setter
    def yd(self, value: Any) -> None:
        self._st[..., self._slot + 1] = value

    value = property(lambda self: self.y, doc='The modelled output y.')
    rate = property(lambda self: self.yd, doc="The modelled rate y'.")

    def update(self, u: Any) -> None:
        """Advance one period with the (clipped) command u held."""
        if self._batch:
            ek.valve_step_batch(self.m, self._st, self._slot,
                               np.broadcast_to(np.asarray(u, dtype=float), self._st.shape[:1]))
        else:
            ek.valve_step(self.m, self._st, self._slot, float(u))
