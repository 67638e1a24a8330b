#!/usr/bin/env bash
# Every benchmark in one command (scripts/bench.py --help): the step beside
# Eigen and KDL, callgrind instruction counts, the bare Bullet servo path, the
# in-process run, the paper grid, lockstep and real time over LCM, each
# program's peak RSS and the machine. Measured, never asserted.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="${RECTIFY_VENV:-$root/.venv}/bin/python"
[ -x "$py" ] || py=python3
exec "$py" "$root/scripts/bench.py" "$@"
