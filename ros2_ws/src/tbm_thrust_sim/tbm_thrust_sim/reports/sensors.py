"""The paper-000 report's section on measured signals: issue-3 targets and valve effort with
the ideal and the realistic sensors (tbm_thrust_sim.plant.sensors), side by side."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from tbm_thrust_sim.plant.sensors import PRESETS

EFFORT_GOAL = 0.05
"""Fraction of steps (after the first second) a valve command may sit at a limit."""
CONTROLLERS = ('asmc', 'pid', 'pid-paper')
SCENARIOS = ('speed-regulation', 'load-step', 'load-disturbance')


def _cell(t: Any) -> str:
    if t.measured is None:
        return 'not settled (**no**)'
    return f'{t.measured:.2f} {t.unit}' + ('' if t.met else ' (**no**)')


def sensor_section(ideal: dict[tuple[str, str], dict[str, Any]],
                   real: dict[tuple[str, str], dict[str, Any]],
                   effort: dict[tuple[str, str, str], dict[str, Any]], *,
                   targets: Callable[..., Sequence[Any]], seed: int) -> str:
    """Markdown: the targets of `asmc` and `pid` under both sensor sets, and valve effort;
    ``targets(metrics, None, controller)`` lists a controller's targets (the report's own),
    ``seed`` is the sensors' noise seed of the realistic runs."""
    p = PRESETS['realistic'].sensors
    lines = ['', '## Measured like a real machine: realistic sensors', '',
             f'The same runs with the `realistic` preset (seed {seed}): chamber pressure '
             f'σ {p.pressure_sigma / 1e5:g} bar, resolution {p.pressure_resolution / 1e5:g} bar, '
             f'{p.pressure_delay * 1e3:g} ms late; stroke σ {p.stroke_sigma * 1e6:g} µm, '
             f'resolution {p.stroke_resolution * 1e6:g} µm, {p.stroke_delay * 1e3:g} ms late '
             '(docs/MODEL.md, "Sensors"). Every controller reads only these and its own '
             'commands: speed from its load-line observer, valve states from its nominal valve '
             'models (docs/CONTROL.md, "What the controllers know").', '',
             '| target | asmc ideal | asmc realistic | pid ideal | pid realistic | limit |',
             '|---|---|---|---|---|---|']
    columns = [targets(m, None, c) for c in ('asmc', 'pid') for m in (ideal, real)]
    for row in zip(*columns, strict=True):
        lines.append(f'| {row[0].text} | ' + ' | '.join(_cell(t) for t in row)
                     + f' | ≤ {row[0].limit:g} {row[0].unit} |')
    missed = {f'{c} {s}': [t for t in targets(m, None, c) if not t.met]
              for c in ('asmc', 'pid') for s, m in (('ideal', ideal), ('realistic', real))}
    rms = {c: max(seg['rms_ss'] for seg in real['speed-regulation', c]['speed'])
           for c in ('asmc', 'pid')}
    lines += ['', 'With the realistic sensors the true speed ripples at steady state (RMS, '
              + ', '.join(f'{c} {v * 1e3:.4f} mm/s' for c, v in rms.items()) + '): an '
              'overshoot below about 3× that is the noise\'s peak over the segment, not a '
              'response to the step.']
    lines += ['', 'Targets missed: ' + ('; '.join(
        f'{k}: ' + ', '.join(f'{t.text} ({_cell(t)} vs ≤ {t.limit:g} {t.unit})' for t in v)
        for k, v in missed.items() if v) or 'none') + '.', '',
        '### Valve effort', '',
        'Counted every control step (1 kHz) by the runner: the fraction of steps after the '
        f'first second with a command at 0 or 1 (goal ≤ {EFFORT_GOAL:.0%}), and the '
        "command's total variation per second (a wear proxy).", '',
        '| scenario | controller | sensors | PFCV at a limit | PFCV TV (1/s) | PPRV at a limit '
        '| PPRV TV (1/s) | goal met |', '|---|---|---|---|---|---|---|---|']
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            for preset in ('ideal', 'realistic'):
                e = effort[preset, scen, ctrl]
                ok = all(e[v]['at_limit_fraction'] <= EFFORT_GOAL for v in ('pfcv', 'pprv'))
                lines.append(
                    f'| {scen} | {ctrl} | {preset} | '
                    f'{e["pfcv"]["at_limit_fraction"]:.2%} | '
                    f'{e["pfcv"]["total_variation_per_s"]:.3g} | '
                    f'{e["pprv"]["at_limit_fraction"]:.2%} | '
                    f'{e["pprv"]["total_variation_per_s"]:.3g} | {"yes" if ok else "**no**"} |')
    lines.append('')
    return '\n'.join(lines)
