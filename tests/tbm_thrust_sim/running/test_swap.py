"""Bumpless controller swaps in the embedded runner (``--swap T=CONTROLLER``): on every pair
of pid, pid-paper and asmc at several instants of speed-regulation and load-step, the swapped
run stays within 0.01 mm/s and 0.5 bar of the unswapped run of the outgoing controller over
the 5 s after the swap; a swap without the hand-over (a fresh controller) does not.
(docs/ROS.md has the table at seven instants; here two, to keep the suite short.)"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_control.base import ZoneCommandData, ZoneController
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_control.swap import SwitchingController, handover_report
from tbm_thrust_sim import api
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate
from tbm_thrust_sim.scenarios import catalog as scenarios

H = 1e-3
WINDOW = 5.0
NAMES = ('pid', 'pid-paper', 'asmc')
_base: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}


class _Fresh:
    """A swap without hand-over: the incoming controller starts from its initial state."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.name = inner.name  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)

    def initialize(self, *args: object, **kwargs: object) -> None:
        pass


def _run(scn: str, ctrl: str, swap: tuple[float, str] | None = None, duration: float = 0.0,
         handover: bool = True) -> tuple[np.ndarray, np.ndarray, list[str]]:
    rp = RunParams(publish_rate=1000.0, duration=duration)
    c = build_controller(ctrl, {}, ZoneParams(), rp)
    if swap is not None:
        def make() -> object:
            new = build_controller(swap[1], {}, ZoneParams(), rp)
            return new if handover else _Fresh(new)
        c = SwitchingController(c, [(round(swap[0] / H), make)], H)  # type: ignore[list-item]
    v: list[float] = []
    p: list[float] = []
    names: list[str] = []

    def sink(topic: str, _type: str, msg: dict, _stamp: int) -> None:
        if topic.endswith('/state'):
            v.append(msg['speed'])
            p.append(msg['pressure'])
        elif topic.endswith('/controller_state'):
            names.append(msg['controller'])

    simulate(scenarios.get(scn), c, ZoneParams(), rp, sink)
    return np.array(v), np.array(p), names


def _deviation(scn: str, a: str, b: str, t: float, handover: bool = True
               ) -> tuple[float, float, list[str]]:
    if (scn, a) not in _base:
        _base[(scn, a)] = _run(scn, a, duration=t + WINDOW)[:2]
    va, pa = _base[(scn, a)]
    v, p, names = _run(scn, a, (t, b), t + WINDOW, handover)
    i0, i1 = round(t / H), round((t + WINDOW) / H)
    return (float(np.max(np.abs(v[i0:i1] - va[i0:i1]))),
            float(np.max(np.abs(p[i0:i1] - pa[i0:i1]))), names)


PAIRS = [(a, b) for a in NAMES for b in NAMES if a != b]


@pytest.mark.parametrize(('scn', 't'), [('speed-regulation', 20.0), ('load-step', 30.0)])
@pytest.mark.parametrize(('a', 'b'), PAIRS)
def test_swap_is_bumpless(scn: str, t: float, a: str, b: str) -> None:
    dv, dp, names = _deviation(scn, a, b, t)
    n = round(t / H)
    assert names[n - 1] == a  # the outgoing controller's last step
    assert names[n] == b  # the incoming one computes from the swap step on
    assert dv < 0.01e-3, f'{dv * 1e3:.4f} mm/s'
    assert dp < 0.5e5, f'{dp / 1e5:.3f} bar'


def test_a_swap_without_hand_over_bumps() -> None:
    """The bound above is one a naive swap breaks: pid -> pid-paper with zero integrators."""
    dv, dp, _ = _deviation('speed-regulation', 'pid', 'pid-paper', 20.0, handover=False)
    assert dv > 0.01e-3 or dp > 0.5e5


def test_swap_via_run_scenario_is_recorded(tmp_path: Path) -> None:
    api.run_scenario('speed-regulation', 'pid', tmp_path / 'r', progress=False,
                     sets=['run.duration=1.0'], swaps=['0.5=asmc'])
    info = json.loads((tmp_path / 'r' / 'run.json').read_text())
    assert [{k: v for k, v in sw.items() if k != 'parameters'} for sw in info['swaps']] == [
        {'t': 0.5, 'target': 'zone', 'controller': 'asmc'}]
    assert info['swaps'][0]['parameters']['h1'] == 1000.0  # the controller swapped in


def test_shield_swaps_zone_and_attitude(tmp_path: Path) -> None:
    api.run_scenario('attitude-rectification-zones', 'pid', tmp_path / 's', progress=False,
                     sets=['run.duration=0.3'], swaps=['0.1=zone:asmc', '0.2=attitude:pid'])
    info = json.loads((tmp_path / 's' / 'run.json').read_text())
    assert [s['target'] for s in info['swaps']] == ['zone', 'attitude']


@pytest.mark.parametrize(('scn', 'swap', 'words'), [
    ('speed-regulation', 'asmc', 'expected T=CONTROLLER'),
    ('speed-regulation', 'x=asmc', 'is not a number'),
    ('speed-regulation', '-1=asmc', '> 0 s'),
    ('speed-regulation', 'nan=asmc', 'finite'),
    ('speed-regulation', '1=foo', "unknown zone controller 'foo'"),
    ('speed-regulation', '1=attitude:pid', 'shield scenarios only'),
    ('speed-regulation', '500=asmc', 'run duration'),
    ('combined', '1=wheel:pid', "target 'wheel'"),
    ('combined', '1=attitude:asmc', "unknown attitude controller 'asmc'"),
])
def test_bad_swaps_are_one_line_errors(tmp_path: Path, scn: str, swap: str,
                                       words: str) -> None:
    with pytest.raises(InputError, match=words.replace('(', r'\(')) as exc:
        api.run_scenario(scn, 'pid', tmp_path / 'bad', progress=False, swaps=[swap])
    assert '\n' not in str(exc.value)
    assert not (tmp_path / 'bad').exists()


def _commands(scn: str, a: str, b: str | None, t: float, duration: float) -> np.ndarray:
    """(steps, 2) valve commands of a run of ``a`` swapped to ``b`` at t (None: unswapped)."""
    rp = RunParams(publish_rate=1000.0, duration=duration)
    c: ZoneController = build_controller(a, {}, ZoneParams(), rp)
    if b is not None:
        c = SwitchingController(c, [
            (round(t / H), lambda: build_controller(b, {}, ZoneParams(), rp))], H)
    u: list[tuple[float, float]] = []

    def sink(topic: str, _type: str, msg: dict, _stamp: int) -> None:
        if topic.endswith('/command'):
            u.append((msg['pfcv_input'], msg['pprv_input']))

    simulate(scenarios.get(scn), c, ZoneParams(), rp, sink)
    return np.array(u)


@pytest.mark.parametrize(('a', 'b'), [('asmc', 'pid'), ('pid', 'asmc'), ('asmc', 'pid-paper')])
def test_a_swap_during_a_transient_does_not_kick_the_command(a: str, b: str) -> None:
    """Swapped 0.5 s after the speed step of speed-regulation (the pressure still ramping):
    the PFCV command's change at the swap step is no larger than the larger of the outgoing
    controller's per-step changes before and the incoming one's after it (x 2), i.e. the
    hand-over adds no kick of its own (the estimators' different pressure views did)."""
    t = 50.5
    u = _commands('speed-regulation', a, b, t, t + 0.05)[:, 0]
    k = round(t / H)
    du = np.abs(np.diff(u))
    natural = max(du[k - 11:k - 1].max(), du[k:k + 10].max())
    assert du[k - 1] <= 2.0 * natural, (du[k - 1], natural)


@pytest.mark.parametrize(('scn', 'swap'), [('attitude-rectification', 'smc'),
                                           ('attitude-rectification-zones', 'smc'),
                                           ('attitude-rectification-zones', 'pid')])
def test_an_attitude_swap_does_not_kick_the_moments(tmp_path: Path, scn: str,
                                                    swap: str) -> None:
    """The moment demands' change at the swap step is no larger than 2x the larger natural
    per-step change before and after it — also for smc with c_i = 0 (the ideal-moment
    scenario), whose output no integrator can match: a decaying bias carries the rest."""
    from tbm_thrust_sim.bags import bag
    first = 'pid' if swap == 'smc' else 'smc'
    t = 3.0
    api.run_scenario(scn, 'pid', tmp_path / 'r', attitude_controller=first, progress=False,
                     sets=[f'run.duration={t + 0.02}', 'run.publish_rate=1000'],
                     swaps=[f'{t}=attitude:{swap}'])
    with bag.BagReader(tmp_path / 'r') as reader:
        m = np.array([list(r.msg.estimates)[-2:] for r in
                      reader.messages(['/tbm/attitude/controller_state'])])
    k = round(t / H)
    dm = np.abs(np.diff(m, axis=0))
    natural = np.maximum(dm[k - 11:k - 1].max(axis=0), dm[k:k + 10].max(axis=0))
    assert np.all(dm[k - 1] <= 2.0 * natural + 1.0), (dm[k - 1], natural)


_outgoing: dict[tuple[str, str], np.ndarray] = {}


@pytest.mark.parametrize(('scn', 'a', 't'), [
    ('load-step', 'pid', 100.5),  # 0.5 s after the down-step: the chamber above the relief
    ('load-step', 'pid', 100.2),
    ('speed-regulation', 'pid', 50.5),
])
def test_a_hand_over_into_asmc_during_a_transient_continues_smoothly(scn: str, a: str,
                                                                     t: float) -> None:
    """Over the swap step and the 50 after it, the PFCV and PPRV commands change per step by
    no more than 3x the largest change of the outgoing controller's unswapped run over the
    same steps (the swap step: 1e-6), where the incoming ASMC's own law kicked the PFCV by
    0.37 (100.5 s: it closes the valve the PID keeps feeding the open relief through)."""
    n = 50
    k = round(t / H)
    if (scn, a) not in _outgoing:
        _outgoing[(scn, a)] = _commands(scn, a, None, t, t + 0.06)
    ua = _outgoing[(scn, a)]
    u = _commands(scn, a, 'asmc', t, t + 0.06)
    np.testing.assert_array_equal(u[:k], ua[:k])
    for j in (0, 1):
        du = np.abs(np.diff(u[k - 1:k + n + 1, j]))
        natural = np.abs(np.diff(ua[k - 11:k + n + 1, j])).max()
        assert du[0] < 1e-6, (j, du[0])
        assert du.max() <= 3.0 * natural, (j, du.max(), natural)


def test_the_hand_over_log_line_states_the_measured_change() -> None:
    """The zone controller node's log line (item 6 of issue 26: it said "(bumpless)" when the
    PFCV jumped 0.95 in one step): the measured change against the step before."""
    before = ZoneCommandData(pfcv_input=0.373, pprv_input=0.2)
    kicked = handover_report(0, 'asmc', 100.5, before,
                             ZoneCommandData(pfcv_input=0.0, pprv_input=0.2), (0.0014, 0.0007))
    assert 'PFCV 0.3730 -> 0.0000' in kicked
    assert 'change 0.3730 / 0.0000; the step before 0.0014 / 0.0007' in kicked
    assert kicked.endswith('JUMP at the hand-over step')
    assert 'bumpless' not in kicked
    smooth = handover_report(0, 'asmc', 100.5, before,
                             ZoneCommandData(pfcv_input=0.3725, pprv_input=0.2), (0.0014, 0.0))
    assert smooth.endswith('no jump at the hand-over step')
