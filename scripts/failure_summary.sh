#!/usr/bin/env bash
# Prints, for each test that failed in the last ctest run of a build tree, its
# name and the last lines of its output that say why (FAIL, gtest failures,
# sanitizer reports, timeouts). A long CI log is often kept only by its head
# and tail: this puts the why at the tail.
#
#   scripts/failure_summary.sh BUILD_TREE [NEWER_THAN_FILE]
#
# With NEWER_THAN_FILE, a tree whose last run is older than that file is
# skipped (a nested tree not run this time). Exit 0 always.
set -uo pipefail
tree="${1:?usage: failure_summary.sh BUILD_TREE [NEWER_THAN_FILE]}" since="${2:-}"
failed="$tree/Testing/Temporary/LastTestsFailed.log" log="$tree/Testing/Temporary/LastTest.log"
[ -s "$failed" ] || exit 0
[ -z "$since" ] || [ "$failed" -nt "$since" ] || exit 0
echo "failed in $tree: $(cut -d: -f2- "$failed" | paste -sd' ')"
[ -f "$log" ] || exit 0
awk -v keep=3 '
  /^[0-9]+\/[0-9]+ Test: / { name = $3; n = 0; tail1 = tail2 = ""; in_out = 0; next }
  /^Output:$/ { in_out = 1; next }
  /^<end of output>$/ { in_out = 0; next }
  in_out {
    if ($0 ~ /^-+$/) next
    tail1 = tail2; tail2 = substr($0, 1, 240)
    if ($0 ~ /FAIL|Failure|\[  FAILED  \]|ERROR: |runtime error|Sanitizer|timed out/) { line[n % keep] = tail2; n++ }
    next
  }
  /^Test (Failed|Passed)/ {
    if (name != "" && $0 !~ /^Test Passed/) {
      printf "  %s:\n", name
      if (n == 0) { line[0] = tail1; line[1] = tail2; n = 2 }
      for (i = (n > keep ? n - keep : 0); i < n; i++) if (line[i % keep] != "") printf "    %s\n", line[i % keep]
    }
    name = ""
  }
' "$log"
exit 0
