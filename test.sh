#!/usr/bin/env bash
# Set up (idempotent), build, and run the whole test suite with CTest.
# Extra arguments go to ctest, e.g. ./test.sh -R theorem1 or ./test.sh -L unit
# When tests fail, the last lines say which and why (scripts/failure_summary.sh),
# the sanitized tree's too (the suite ctest runs inside sanitize_suite).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/setup.sh"
build="${RECTIFY_BUILD_DIR:-$root/build}"
started="$(mktemp)"
trap 'rm -f "$started"' EXIT
status=0
ctest --test-dir "$build" --output-on-failure -j"$(nproc)" "$@" || status=$?
if ((status != 0)); then
  echo "test.sh: ctest exited $status"
  "$root/scripts/failure_summary.sh" "$build" "$started"
  "$root/scripts/failure_summary.sh" "$build/sanitize" "$started"
fi
exit "$status"
