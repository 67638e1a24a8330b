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
    awk -v sym="$2" -v n="$3" '!done && $0 ~ "[ :]" sym "([ \\[]|$)" { gsub(",", "", $1); printf "%.0f", $1 / n; done = 1 }'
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

# The in-process paper run against the bare servo path of the same arm, in
# instructions per servo tick: a stable form of the wall-clock share that
# scripts/bench.sh prints. The run is the whole 500 mm one, start-up and all
# (its costs that grow with the seam show only there); the servo path's is
# the inclusive count of BulletArm::step_servo_tick in rectify-bullet-bench.
run="$build/apps/run/rectify-run"
bare="$build/sim/rectify-bullet-bench"
if [ -x "$run" ] && [ -x "$bare" ]; then
  valgrind --tool=callgrind --callgrind-out-file="$out/run.cg" "$run" -q --summary-json "$out/run.json" >/dev/null 2>&1
  total=$(callgrind_annotate "$out/run.cg" 2>/dev/null | awk '!done && /PROGRAM TOTALS/ { gsub(",", "", $1); print $1; done = 1 }')
  ticks=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["ticks"])' "$out/run.json")
  loop=$((total / ticks))
  seconds=0.5 # per batch; the bench runs 7 batches
  valgrind --tool=callgrind --callgrind-out-file="$out/bare.cg" "$bare" -- "$root/urdf/er10l_c10.urdf" tcp "$seconds" \
    >/dev/null 2>&1
  servo_ticks=$(python3 -c "print(7 * round($seconds * 250))")
  servo=$(callgrind_annotate --inclusive=yes "$out/bare.cg" 2>/dev/null |
    awk -v n="$servo_ticks" '!done && /BulletArm::step_servo_tick\(\)/ { gsub(",", "", $1); printf "%.0f", $1 / n; done = 1 }')
  printf '%-58s %6s instructions/tick\n' "in-process paper run (500 mm), per servo tick" "$loop"
  printf '%-58s %6s instructions/tick\n' "bare Bullet servo path, per servo tick" "$servo"
  printf '%-58s %6s %%\n' "  bare servo path / in-process run" "$(python3 -c "print(round(100 * $servo / $loop))")"
fi
