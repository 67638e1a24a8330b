#!/usr/bin/env bash
# Set up (idempotent), build, and run the whole test suite with CTest.
# Extra arguments go to ctest, e.g. ./test.sh -R theorem1 or ./test.sh -L unit
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/setup.sh"
build="${RECTIFY_BUILD_DIR:-$root/build}"
exec ctest --test-dir "$build" --output-on-failure -j"$(nproc)" "$@"
