#!/usr/bin/env bash
# Set up (idempotent), build, and run the main job. Arguments go to the main-job program.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/setup.sh"
build="${RECTIFY_BUILD_DIR:-$root/build}"
exec "$build/apps/rectify-demo" "$@"
