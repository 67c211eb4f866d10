#!/usr/bin/env bash
# Set up .venv/ at the repo root with both packages installed (editable) and the test tools,
# then run the Table 2 scenario (seed 000) with the PID baseline and plot it.
#   ./scripts/setup.sh            set up, run, plot
#   ./scripts/setup.sh --no-run   set up only (what CI uses)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
python="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$python" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet \
  -e ros2_ws/src/tbm_thrust_control \
  -e ros2_ws/src/tbm_thrust_sim \
  -r requirements-dev.txt
echo "setup: .venv ready ($(.venv/bin/python --version))"
if [ "${1:-}" = "--no-run" ]; then
  exit 0
fi
out="runs/speed-regulation-pid"
.venv/bin/tbm-sim run speed-regulation --controller pid --out "$out"
.venv/bin/tbm-sim analyze "$out"
.venv/bin/tbm-sim plot "$out"
echo "setup: bag, run.json and plot are in $root/$out"
