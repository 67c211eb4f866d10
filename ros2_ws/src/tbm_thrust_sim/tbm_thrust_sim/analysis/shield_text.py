"""The text ``tbm-sim analyze`` prints for a shield bag (:func:`format_shield`)."""

from __future__ import annotations

from typing import Any


def format_shield(result: dict[str, Any]) -> str:
    """Human-readable shield summary: attitude in mm/m (1 mm/m = 1e-3 rad), pressures in bar,
    strokes in m."""
    mm = 1e3
    lines = [f'bag: {result["bag"]} ({result["duration"]:.1f} s)'
             + ('  (TRUNCATED: metrics of the readable part)' if result['truncated'] else ''),
             *([f'note: {result["note"]}'] if result.get('note') else []),
             'attitude error = set point - actual (mm/m), after the transient:',
             f'  {"plane":6} {"transient s":>11} {"low":>8} {"high":>8} {"p-p":>8} '
             f'{"RMS":>8} {"peak init":>9} {"line Hz":>8} {"line amp":>8}']
    runs = result.get('runs') or [{'attitude': result['attitude']}]
    for k, plane, m in [(k, plane, m) for k, run in enumerate(runs)
                        for plane, m in run['attitude'].items()]:
        label = f'{k + 1}:{plane}' if len(runs) > 1 else plane
        lines.append(f'  {label:6} {m["transient"]:11.1f} {m["low"] * mm:+8.4f} '
                     f'{m["high"] * mm:+8.4f} {m["peak_to_peak"] * mm:8.4f} {m["rms"] * mm:8.4f} '
                     f'{m["peak_initial"] * mm:9.4f} {m["frequency"]:8.3f} '
                     f'{m["amplitude"] * mm:8.4f}'
                     + {'disturbance': '  (the disturbance w)',
                        'parameter variation': '  (the parameter variation: Δk(t) on the '
                                               'absolute attitude)'}.get(
                            m.get('forcing', 'disturbance' if m['explained'] else ''),
                            '  (NOT a forcing: the loop\'s own)'))
    lines.append('zones: pressure (bar) mean / min / max, stroke (m) start -> end, relief open')
    for zid, z in result['zones'].items():
        lines.append(f'  zone {zid}: {z["pressure_mean"] / 1e5:7.2f} / '
                     f'{z["pressure_min"] / 1e5:7.2f} / {z["pressure_max"] / 1e5:7.2f}   '
                     f'{z["stroke_start"]:.4f} -> '
                     f'{z["stroke_end"]:.4f}   {100 * z["relief_open_fraction"]:.0f} %')
    for ev in result['events']:
        lines.append(f'  event t = {ev["t"]:.3f} s: {ev["name"]}: {ev["message"]}')
    return '\n'.join(lines)
