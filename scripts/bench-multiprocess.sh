#!/usr/bin/env bash
# Multi-process benchmark (README, "Measured performance"), run inside its own private
# network namespace (`unshare --net`: loopback only, 224.0.0.0/4 routed to lo,
# LCM ttl=0), so no packet leaves it:
#   (a) real time: rectify-sim --mode realtime at the scenario's 250 Hz servo
#       rate for --duration-s (default 60 s) against rectify-controller, four
#       times: idle and under load (one busy `yes > /dev/null` per CPU at
#       normal priority), each with normal scheduling and with the real-time
#       flags (--rt-priority 80 --lock-memory, the sim on CPU 0 and the
#       controller on CPU 1); state-to-command latency p50/p99/max, missed
#       servo deadlines, command timeouts and tick lateness from rectify-sim's
#       --summary-json, the controller's answer times from its summary;
#   (b) lockstep: the whole 500 mm paper run (scenarios/paper.toml, ~101 s
#       simulated) over LCM; real-time factor = simulated / wall;
#   (b_loop) the same with --loop-socket (the servo loop over a Unix socket,
#       every message still on LCM);
#   (b_loop_cpu) the same, sim on CPU 0 and controller on CPU 1 (--cpu), no
#       ROBOT_STATE (--no-robot-state: a scenario-mode controller ignores it);
#   (c) the same run in one process (rectify-run), real-time factor.
# Each (b*) and (c) run is repeated --repeats times (default 3); the median
# by wall time is kept (NAME.json), every real-time factor in NAME.rtfs.
# Numbers are printed, never asserted (speed is not a test).
#
#   scripts/bench-multiprocess.sh [--build DIR] [--venv DIR] [--duration-s S] [--scenario FILE] [--keep DIR]
#                                 [--runs a,a_rt,a_load,a_load_rt,b,b_loop,b_loop_cpu,c] [--repeats N]
# --runs: only these (e.g. --runs a_rt --duration-s 600: ten minutes idle, real-time flags).
# --keep: write the summaries (a.json, b.json, c.json) and logs into DIR and keep them.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD=$ROOT/build
VENV=$ROOT/.venv
DURATION=60
SCENARIO=$ROOT/scenarios/paper.toml
KEEP=
RUNS=a,a_rt,a_load,a_load_rt,b,b_loop,b_loop_cpu,c
REPEATS=3
while [[ $# -gt 0 ]]; do
  case $1 in
    --build) BUILD=$(cd "$2" && pwd); shift 2 ;;
    --venv) VENV=$(cd "$2" && pwd); shift 2 ;;
    --duration-s) DURATION=$2; shift 2 ;;
    --scenario) SCENARIO=$(realpath "$2"); shift 2 ;;
    --keep) mkdir -p "$2"; KEEP=$(cd "$2" && pwd); shift 2 ;;
    --runs) RUNS=$2; shift 2 ;;
    --repeats) REPEATS=$2; shift 2 ;;
    -h|--help) sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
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
  args=(--build "$BUILD" --venv "$VENV" --duration-s "$DURATION" --scenario "$SCENARIO" --runs "$RUNS"
        --repeats "$REPEATS")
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
LOAD_PIDS=()
# The documented load: one busy process per CPU at normal priority.
start_load() {
  local i
  for ((i = 0; i < $(nproc); i++)); do yes >/dev/null & LOAD_PIDS+=($!); done
}
stop_load() {
  [[ ${#LOAD_PIDS[@]} -eq 0 ]] || { kill "${LOAD_PIDS[@]}" 2>/dev/null; wait "${LOAD_PIDS[@]}" 2>/dev/null || true; }
  LOAD_PIDS=()
}
cleanup() {
  local p
  for p in "${PIDS[@]}"; do pkill -P "$p" 2>/dev/null || true; kill "$p" 2>/dev/null || true; done
  stop_load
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

# (a) real time: idle and under load, normal and real-time scheduling
TIME=(/usr/bin/time -f %M -o)
CTL_CPU=$(( $(nproc) > 1 ? 1 : 0 ))
wanted() { [[ ",$RUNS," == *",$1,"* ]]; }
realtime_run() {  # NAME normal|rt
  local name=$1 sim_rt=() ctl_rt=()
  wanted "$name" || return 0
  if [[ $2 == rt ]]; then
    sim_rt=(--rt-priority 80 --lock-memory --cpu 0)
    ctl_rt=(--rt-priority 80 --lock-memory --cpu "$CTL_CPU")
  fi
  echo "($name) real time, ${DURATION} s, $2 scheduling$([[ ${#LOAD_PIDS[@]} -gt 0 ]] && echo ', under load') ..."
  # Peak RSS of each process (KiB, GNU time) into <name>.rss. A background
  # process's PID is then its GNU time's: signals go to time's child (pkill -P).
  "${TIME[@]}" "$OUT/$name.ctl.rss" "$CTL" -s "$SCENARIO" --lcm-url "$URL" "${ctl_rt[@]}" \
    >"$OUT/$name.ctl.out" 2>"$OUT/$name.ctl.err" &
  PIDS+=($!); CTL_PID=$!
  wait_for_controller || { echo "error: rectify-controller did not start:"; cat "$OUT/$name.ctl.err"; exit 1; }
  # CPU time the hypervisor took from this VM meanwhile (/proc/stat steal, 1/100 s), beside the misses.
  local steal0; steal0=$(awk '/^cpu /{print $9}' /proc/stat)
  "${TIME[@]}" "$OUT/$name.sim.rss" "$SIM" -q -s "$SCENARIO" --lcm-url "$URL" --mode realtime \
    --duration-s "$DURATION" "${sim_rt[@]}" --summary-json "$OUT/$name.json" 2>"$OUT/$name.sim.err"
  echo $(( $(awk '/^cpu /{print $9}' /proc/stat) - steal0 )) >"$OUT/$name.steal"
  pkill -TERM -P "$CTL_PID"; wait "$CTL_PID" || true
}
realtime_run a normal
realtime_run a_rt rt
if wanted a_load || wanted a_load_rt; then
  start_load
  realtime_run a_load normal
  realtime_run a_load_rt rt
  stop_load
fi

# Keeps the median of NAME.1.json .. NAME.N.json by wall time as NAME.json
# (and its .rss files), every real-time factor in NAME.rtfs.
keep_median() {
  "$PY" - "$OUT" "$1" "$REPEATS" <<'EOF'
import json, os, shutil, sys
out, name, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
runs = [(json.load(open(os.path.join(out, f"{name}.{i}.json"))), i) for i in range(1, n + 1)]
median = sorted(runs, key=lambda r: r[0]["wall_s"])[len(runs) // 2][1]
shutil.copy(os.path.join(out, f"{name}.{median}.json"), os.path.join(out, f"{name}.json"))
for who in ("sim", "ctl"):
    src = os.path.join(out, f"{name}.{who}.{median}.rss")
    if os.path.exists(src):
        shutil.copy(src, os.path.join(out, f"{name}.{who}.rss"))
with open(os.path.join(out, f"{name}.rtfs"), "w") as f:
    f.write(" ".join("%.1f" % (r["simulated_s"] / r["wall_s"]) for r, _ in runs))
EOF
}

# (b*) lockstep, the whole paper run. lockstep_run NAME [both...] -- [sim only...] -- [controller only...]
lockstep_run() {
  local name=$1 both=() sim_only=() ctl_only=() i
  shift
  while [[ $# -gt 0 && $1 != -- ]]; do both+=("$1"); shift; done
  shift
  while [[ $# -gt 0 && $1 != -- ]]; do sim_only+=("$1"); shift; done
  shift
  ctl_only=("$@")
  wanted "$name" || return 0
  local how="${both[*]:-over LCM}"
  [[ ${#sim_only[@]} -eq 0 ]] || how+="; sim ${sim_only[*]}"
  [[ ${#ctl_only[@]} -eq 0 ]] || how+="; controller ${ctl_only[*]}"
  echo "($name) lockstep, whole run, $how; $REPEATS times ..."
  for ((i = 1; i <= REPEATS; i++)); do
    "${TIME[@]}" "$OUT/$name.ctl.$i.rss" "$CTL" -q -s "$SCENARIO" --lcm-url "$URL" --exit-at-end "${both[@]}" \
      "${ctl_only[@]}" >"$OUT/$name.ctl.out" 2>"$OUT/$name.ctl.err" &
    PIDS+=($!); CTL_PID=$!
    "${TIME[@]}" "$OUT/$name.sim.$i.rss" "$SIM" -q -s "$SCENARIO" --lcm-url "$URL" --mode lockstep \
      --summary-json "$OUT/$name.$i.json" "${both[@]}" "${sim_only[@]}" 2>"$OUT/$name.sim.err"
    wait "$CTL_PID"
  done
  keep_median "$name"
}
lockstep_run b -- --
lockstep_run b_loop --loop-socket "$OUT/loop.sock" -- --
lockstep_run b_loop_cpu --loop-socket "$OUT/loop.sock" -- --cpu 0 --no-robot-state -- --cpu "$CTL_CPU"

# (c) one process
if wanted c; then
  echo "(c) one process (rectify-run), whole run, $REPEATS times ..."
  for ((i = 1; i <= REPEATS; i++)); do "$RUN" -q -s "$SCENARIO" --summary-json "$OUT/c.$i.json" >/dev/null; done
  keep_median c
fi

"$PY" - "$OUT" <<'EOF'
import json, os, re, sys
out = sys.argv[1]
print()
for name, what in (("a", "idle"), ("a_rt", "idle"), ("a_load", "under load"), ("a_load_rt", "under load")):
    if not os.path.exists(os.path.join(out, name + ".json")):
        continue
    a = json.load(open(os.path.join(out, name + ".json")))
    print("(%s) real time, %s; %s: %.1f s simulated in %.1f s wall, %d ticks" %
          (name, what, a["realtime"], a["simulated_s"], a["wall_s"], a["ticks"]))
    print("    state-to-command latency  p50 %8.0f us   p99 %8.0f us   max %8.0f us" %
          (a["latency_p50_us"], a["latency_p99_us"], a["latency_max_us"]))
    print("    missed servo deadlines    %d of %d ticks (%.3f %%; %d before the first command); command timeouts %d;"
          " rejected commands %d" %
          (a["missed_deadlines"], a["ticks"], 100.0 * a["missed_deadlines"] / max(1, a["ticks"]),
           a["ticks_before_first_command"], a["command_timeouts"], a["rejected_commands"]))
    steal = open(os.path.join(out, name + ".steal")).read().strip()
    print("    tick start after its deadline p99 %d us, max %d us; late ticks %d; steal time %s0 ms" %
          (a["tick_lateness_p99_us"], a["tick_lateness_max_us"], a["late_ticks"], steal))
    ctl = open(os.path.join(out, name + ".ctl.out")).read()
    m = re.search(r"answer after its state was due p50 (\d+) us, p99 (\d+) us, max (\d+) us; later than (\d+) us"
                  r" \(deadline misses\): (\d+) of (\d+)",
                  ctl)
    if m:
        print("    controller: answer after due p50 %s us, p99 %s us, max %s us; over its %s us budget %s of %s" % m.groups())
        with open(os.path.join(out, name + ".ctl.json"), "w") as f:
            json.dump(dict(zip(("p50_us", "p99_us", "max_us", "budget_us", "over_budget", "answers"),
                               map(int, m.groups()))), f)
    for who in ("sim", "ctl"):
        err = open(os.path.join(out, f"{name}.{who}.err")).read().strip()
        if err:
            print(f"    rectify-{'sim' if who == 'sim' else 'controller'} stderr:\n      " +
                  "\n      ".join(err.splitlines()[:6]))
if not os.path.exists(os.path.join(out, "c.json")):
    sys.exit(0)
c = json.load(open(os.path.join(out, "c.json")))
keys = ("rms_measured_mm", "max_measured_mm", "rms_true_mm", "max_true_mm", "samples_measured", "samples_invalid",
        "ticks")
for n, what in (("b", "lockstep over LCM"), ("b_loop", "lockstep, --loop-socket"),
                ("b_loop_cpu", "lockstep, --loop-socket, --cpu"), ("c", "one process")):
    path = os.path.join(out, n + ".json")
    if not os.path.exists(path):
        continue
    r = json.load(open(path))
    rtfs = open(os.path.join(out, n + ".rtfs")).read().strip()
    print("%-12s %-30s %6.1f s simulated in %6.2f s wall: real-time factor %5.1f (runs: %s)%s" %
          ("(%s)" % n, what, r["simulated_s"], r["wall_s"], r["simulated_s"] / r["wall_s"], rtfs,
           "" if n == "c" else "; results identical to one process: %s" %
           ("yes" if all(r[k] == c[k] for k in keys) else "NO")))
EOF
