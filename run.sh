#!/usr/bin/env bash
# Set up (idempotent), build, and run the main job: the paper's experiment on the
# simulated ER10L-C10 (rectify-experiment). Arguments go to it (--help lists them).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/setup.sh"
build="${RECTIFY_BUILD_DIR:-$root/build}"
exec "$build/apps/experiment/rectify-experiment" "$@"
