#!/usr/bin/env python3
"""Long soak of `combined` operation: `.venv/bin/python scripts/soak.py --hours 24`.

Prints and writes (docs/soak/<hours>h.json) the health figures of tbm_thrust_sim.sweeps.soak. The
test suite runs the same checks on a short horizon (tests/tbm_thrust_sim/sweeps/test_soak.py).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tbm_thrust_sim.sweeps.soak import run_soak


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--hours', type=float, default=24.0)
    parser.add_argument('--controller', default='asmc')
    parser.add_argument('--control-period', type=float, default=1e-3)
    args = parser.parse_args()
    t0 = time.monotonic()
    result = run_soak(args.hours * 3600.0, args.controller,
                      control_period=args.control_period)
    result['wall_time_s'] = round(time.monotonic() - t0, 1)
    out = Path(__file__).resolve().parent.parent / 'docs' / 'soak' / f'{args.hours:g}h.json'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + '\n')
    print(json.dumps(result, indent=2))
    ok = result['non_finite_steps'] == 0 and result['estimates_finite'] and max(
        result['volume_balance_relative_drift']) < 1e-6
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
