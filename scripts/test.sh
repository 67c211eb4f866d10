#!/usr/bin/env bash
# The test command: lint (ruff), type-check the core (mypy), then the test suite (pytest).
# Runs against .venv/ made by ./scripts/setup.sh. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
py=.venv/bin/python
core=(ros2_ws/src/tbm_thrust_sim/tbm_thrust_sim ros2_ws/src/tbm_thrust_control/tbm_thrust_control)
echo "== ruff"
"$py" -m ruff check "${core[@]}" tests scripts
echo "== mypy (core)"
"$py" -m mypy "${core[@]}"
echo "== pytest"
"$py" -m pytest "$@"
