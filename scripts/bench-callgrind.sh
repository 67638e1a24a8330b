#!/usr/bin/env bash
# Instructions per call of rectify_step (6 joints) and rectify_submit_measurement,
# counted by valgrind's callgrind: repeatable on a shared, noisy machine, where
# wall-clock figures are not. Usage: scripts/bench-callgrind.sh [build-dir]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-${RECTIFY_BUILD_DIR:-$root/build}}"
bench="$build/apps/rectify-bench"
[ -x "$bench" ] || { echo "error: $bench not built (run ./test.sh or scripts/setup.sh)" >&2; exit 2; }
calls=20000
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

# inclusive instructions of symbol $2 in case $1, divided by the calls made to it ($3)
count() {
  valgrind --tool=callgrind --callgrind-out-file="$out/$1.cg" "$bench" --calls "$calls" --only "$1" >/dev/null 2>&1
  callgrind_annotate --inclusive=yes "$out/$1.cg" 2>/dev/null |
    awk -v sym="$2" -v n="$3" '$0 ~ "[ :]" sym "([ \\[]|$)" { gsub(",", "", $1); printf "%.0f", $1 / n; exit }'
}
# each step case makes 10000 warm-up steps plus the timed ones
printf '%-58s %6s instructions/call\n' "rectify_step, 6 joints, analytic Jacobian callback" "$(count callback rectify_step $((10000 + calls)))"
printf '%-58s %6s instructions/call\n' "  of which the analytic Jacobian callback" "$(count callback er10l_jacobian_tool $((10000 + calls)))"
printf '%-58s %6s instructions/call\n' "rectify_step, 6 joints, Jacobian given (memcpy callback)" "$(count given rectify_step $((10000 + calls)))"
printf '%-58s %6s instructions/call\n' "  of which rectify_dls_solve" "$(count given rectify_dls_solve $((10000 + calls)))"
printf '%-58s %6s instructions/call\n' "rectify_submit_measurement" "$(count measure rectify_submit_measurement "$calls")"
printf '%-58s %6s instructions/call\n' "rectify_step, PREDICTIVE, analytic Jacobian callback" "$(count predictive rectify_step $((10000 + calls)))"
printf '%-58s %6s instructions/call\n' "rectify_submit_measurement, PREDICTIVE, 120 ms old" "$(count predictive-measure rectify_submit_measurement "$calls")"
printf '%-58s %6s instructions/call\n' "rectify_step, SEAM_MODEL 35 mm ahead, analytic callbacks" "$(count seam rectify_step $((10000 + calls)))"
printf '%-58s %6s instructions/call\n' "  of which the seam model's fit (rectify_seam_locate)" "$(count seam rectify_seam_locate $((10000 + calls)))"
