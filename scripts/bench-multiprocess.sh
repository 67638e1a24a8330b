#!/usr/bin/env bash
# Multi-process benchmark (README, "Measured performance"), run inside its own private
# network namespace (`unshare --net`: loopback only, 224.0.0.0/4 routed to lo,
# LCM ttl=0), so no packet leaves it:
#   (a) real time: rectify-sim --mode realtime at the scenario's 250 Hz servo
#       rate for --duration-s (default 60 s) against rectify-controller;
#       state-to-command latency p50/p99/max, missed servo deadlines and
#       command timeouts, from rectify-sim's --summary-json;
#   (b) lockstep: the whole 500 mm paper run (scenarios/paper.toml, ~101 s
#       simulated) over LCM; real-time factor = simulated / wall;
#   (c) the same run in one process (rectify-run), real-time factor.
# Numbers are printed, never asserted (speed is not a test).
#
#   scripts/bench-multiprocess.sh [--build DIR] [--venv DIR] [--duration-s S] [--scenario FILE] [--keep DIR]
# --keep: write the summaries (a.json, b.json, c.json) and logs into DIR and keep them.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD=$ROOT/build
VENV=$ROOT/.venv
DURATION=60
SCENARIO=$ROOT/scenarios/paper.toml
KEEP=
while [[ $# -gt 0 ]]; do
  case $1 in
    --build) BUILD=$(cd "$2" && pwd); shift 2 ;;
    --venv) VENV=$(cd "$2" && pwd); shift 2 ;;
    --duration-s) DURATION=$2; shift 2 ;;
    --scenario) SCENARIO=$(realpath "$2"); shift 2 ;;
    --keep) mkdir -p "$2"; KEEP=$(cd "$2" && pwd); shift 2 ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
done
SIM=$BUILD/apps/sim/rectify-sim
CTL=$BUILD/apps/controller/rectify-controller
RUN=$BUILD/apps/run/rectify-run
PY=$VENV/bin/python
for f in "$SIM" "$CTL" "$RUN" "$PY"; do
  [[ -x $f ]] || { echo "error: $f not found (build first, or pass --build / --venv)" >&2; exit 2; }
done
[[ -x /usr/bin/time ]] || { echo "error: /usr/bin/time (GNU time) not found; scripts/setup.sh installs it" >&2; exit 2; }

# Into a private network namespace (re-executing this script there).
if [[ ${RECTIFY_BENCH_PRIVATE_NETNS:-} != 1 ]]; then
  args=(--build "$BUILD" --venv "$VENV" --duration-s "$DURATION" --scenario "$SCENARIO")
  [[ -n $KEEP ]] && args+=(--keep "$KEEP")
  export RECTIFY_BENCH_PRIVATE_NETNS=1
  if unshare --net true 2>/dev/null; then
    exec unshare --net "$0" "${args[@]}"
  elif unshare --user --map-root-user --net true 2>/dev/null; then
    exec unshare --user --map-root-user --net "$0" "${args[@]}"
  fi
  echo "error: network namespaces are not permitted here; this benchmark runs LCM multicast only inside" \
       "its own private namespace" >&2
  exit 77
fi
ip link set lo up
ip route add 224.0.0.0/4 dev lo
URL="udpm://239.255.76.67:7667?ttl=0"

if [[ -n $KEEP ]]; then OUT=$KEEP; else OUT=$(mktemp -d /tmp/rectify-bench-mp.XXXXXX); fi
PIDS=()
cleanup() {
  local p
  for p in "${PIDS[@]}"; do pkill -P "$p" 2>/dev/null || true; kill "$p" 2>/dev/null || true; done
  [[ -n $KEEP ]] || rm -rf "$OUT"
}
trap cleanup EXIT

# Wait until the controller announces itself on RECTIFY_STATUS.
wait_for_controller() {
  "$PY" - "$URL" <<'EOF'
import sys, time, lcm
lc = lcm.LCM(sys.argv[1]); seen = []
lc.subscribe("RECTIFY_STATUS", lambda c, d: seen.append(1))
end = time.monotonic() + 30
while not seen and time.monotonic() < end:
    lc.handle_timeout(50)
sys.exit(0 if seen else 1)
EOF
}

echo "rectify multi-process benchmark: $(nproc) CPUs ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))," \
     "load average $(cut -d' ' -f1-3 /proc/loadavg); scenario $(basename "$SCENARIO")"

# (a) real time
echo "(a) real time, ${DURATION} s ..."
# Peak RSS of each process (KiB, GNU time) into <name>.rss. A background
# process's PID is then its GNU time's: signals go to time's child (pkill -P).
TIME=(/usr/bin/time -f %M -o)
"${TIME[@]}" "$OUT/a.ctl.rss" "$CTL" -q -s "$SCENARIO" --lcm-url "$URL" >"$OUT/a.ctl.out" 2>"$OUT/a.ctl.err" &
PIDS+=($!); CTL_PID=$!
wait_for_controller || { echo "error: rectify-controller did not start:"; cat "$OUT/a.ctl.err"; exit 1; }
"${TIME[@]}" "$OUT/a.sim.rss" "$SIM" -q -s "$SCENARIO" --lcm-url "$URL" --mode realtime --duration-s "$DURATION" \
  --summary-json "$OUT/a.json" 2>"$OUT/a.sim.err"
pkill -TERM -P "$CTL_PID"; wait "$CTL_PID" || true

# (b) lockstep, the whole paper run
echo "(b) lockstep, whole run ..."
"${TIME[@]}" "$OUT/b.ctl.rss" "$CTL" -q -s "$SCENARIO" --lcm-url "$URL" --exit-at-end >"$OUT/b.ctl.out" 2>"$OUT/b.ctl.err" &
PIDS+=($!); CTL_PID=$!
"${TIME[@]}" "$OUT/b.sim.rss" "$SIM" -q -s "$SCENARIO" --lcm-url "$URL" --mode lockstep --summary-json "$OUT/b.json" 2>"$OUT/b.sim.err"
wait "$CTL_PID"

# (c) one process
echo "(c) one process (rectify-run), whole run ..."
"$RUN" -q -s "$SCENARIO" --summary-json "$OUT/c.json" >/dev/null

"$PY" - "$OUT" "$OUT/a.sim.err" <<'EOF'
import json, os, sys
out = sys.argv[1]
a, b, c = (json.load(open(os.path.join(out, n + ".json"))) for n in "abc")
print()
print("(a) real time, %.1f s simulated in %.1f s wall, %d ticks at 250 Hz:" %
      (a["simulated_s"], a["wall_s"], a["ticks"]))
print("    state-to-command latency  p50 %8.0f us   p99 %8.0f us   max %8.0f us" %
      (a["latency_p50_us"], a["latency_p99_us"], a["latency_max_us"]))
print("    missed servo deadlines    %d of %d ticks (%.3f %%); command timeouts %d; rejected commands %d" %
      (a["missed_deadlines"], a["ticks"], 100.0 * a["missed_deadlines"] / max(1, a["ticks"]),
       a["command_timeouts"], a["rejected_commands"]))
for n, r in (("(b) lockstep over LCM  ", b), ("(c) one process        ", c)):
    print("%s %6.1f s simulated in %6.2f s wall: real-time factor %5.1f  (RMS measured %.4f mm, true %.4f mm)" %
          (n, r["simulated_s"], r["wall_s"], r["simulated_s"] / r["wall_s"], r["rms_measured_mm"], r["rms_true_mm"]))
same = all(b[k] == c[k] for k in ("rms_measured_mm", "max_measured_mm", "rms_true_mm", "max_true_mm",
                                  "samples_measured", "samples_invalid", "ticks"))
print("    lockstep and one-process results identical: %s" % ("yes" if same else "NO"))
err = open(sys.argv[2]).read().strip()
if err:
    print("rectify-sim (a) stderr:\n  " + "\n  ".join(err.splitlines()[:10]))
EOF
