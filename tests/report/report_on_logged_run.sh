#!/usr/bin/env bash
# rectify-report on a log recorded in this test: a lockstep run (sim and
# controller over LCM in a private network namespace) is recorded with
# lcm-logger; the report of that log must equal the sim's own summary,
# exactly, and the plot must be written. Exit 77 (skip) where network
# namespaces are not permitted.
#   report_on_logged_run.sh BUILD_DIR VENV SCENARIO WORKDIR
set -euo pipefail
build="$1" venv="$2" scenario="$3" work="$4"
if [ -z "${RECTIFY_IN_NETNS:-}" ]; then
  if ! unshare -n true 2>/dev/null; then
    echo "SKIP: network namespaces are not permitted here (unshare -n failed); this test needs root"
    exit 77
  fi
  exec env RECTIFY_IN_NETNS=1 unshare -n "$0" "$@"
fi
ip link set lo up
ip route add 224.0.0.0/4 dev lo
# Only loopback in here: nothing can leave the namespace.
links="$(ip -o link show | awk -F': ' '{print $2}')"
[ "$links" = "lo" ] || { echo "FAIL: unexpected interfaces in the test namespace: $links"; exit 1; }
export LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=0&recv_buf_size=8388608'
lcm_bin="$("$venv/bin/python" -c 'import lcm; print(lcm.LCM_BIN_DIR)')"

record_run() {
  rm -rf "$work"; mkdir -p "$work"
  "$lcm_bin/lcm-logger" --flush-interval 20 -f "$work/run.lcm" >/dev/null 2>&1 &
  logger=$!
  nice -n 10 "$build/apps/controller/rectify-controller" -s "$scenario" --exit-at-end -q &
  ctl=$!
  # The controller says hello until the robot talks: once that is in the log,
  # the logger is listening and nothing the sim sends can be missed at the start.
  for _ in $(seq 100); do
    grep -aq RECTIFY_STATUS "$work/run.lcm" 2>/dev/null && break
    sleep 0.1
  done
  grep -aq RECTIFY_STATUS "$work/run.lcm" || { echo "FAIL: lcm-logger recorded nothing in 10 s"; exit 1; }
  # Paced (real-time factor $1) and below the logger's priority, so the
  # logger (whose queue LCM caps at 30) keeps up on a loaded machine.
  nice -n 10 "$build/apps/sim/rectify-sim" -s "$scenario" --mode lockstep --max-rtf "$1" --summary-json "$work/sim.json" -q
  wait $ctl
  sleep 0.3
  kill -INT $logger; wait $logger 2>/dev/null || true
  "$build/apps/report/rectify-report" "$work/run.lcm" --summary-json "$work/report.json" --plot "$work/run.png"
}

trap 'kill $logger 2>/dev/null || true' EXIT
# lcm-logger 1.5.3 drops messages silently when it falls behind; a log with
# fewer ticks or sensor samples than the sim ran is the logger's loss, not
# the report's: record again (at most 3 times, each slower) and say so. (Not
# state_published: the sim publishes its first state twice.)
attempt=0
for max_rtf in 3 1.5 1; do
  attempt=$((attempt + 1))
  record_run "$max_rtf"
  complete=$("$venv/bin/python" -c "import json,sys; s=json.load(open('$work/sim.json')); r=json.load(open('$work/report.json')); print(int(r['ticks'] == s['ticks'] and r['samples_measured'] == s['samples_measured']))")
  [ "$complete" = 1 ] && break
  echo "note: lcm-logger dropped messages (attempt $attempt, --max-rtf $max_rtf); recording again if attempts are left"
done
"$venv/bin/python" - "$work" <<'PY'
import json, sys
work = sys.argv[1]
sim = json.load(open(f"{work}/sim.json"))
rep = json.load(open(f"{work}/report.json"))
keys = ["rms_measured_mm", "max_measured_mm", "rms_true_mm", "max_true_mm", "rms_true_z_mm",
        "samples_measured", "samples_invalid", "ticks_moving"]
bad = [(k, sim[k], rep[k]) for k in keys if sim[k] != rep[k]]
if bad:
    sys.exit(f"FAIL: report of the log differs from the live summary: {bad}")
if not rep["have_truth"] or rep["ticks"] != sim["ticks"]:
    sys.exit(f"FAIL: report saw {rep['ticks']} ticks (sim {sim['ticks']}), truth {rep['have_truth']}")
png = open(f"{work}/run.png", "rb").read()
if png[:8] != b"\x89PNG\r\n\x1a\n" or len(png) < 20000:
    sys.exit(f"FAIL: plot missing or too small ({len(png)} bytes)")
print(f"report of the logged run equals the live summary: RMS measured {rep['rms_measured_mm']:.4f} mm, "
      f"true {rep['rms_true_mm']:.4f} mm over {rep['ticks']} ticks; plot {len(png)} bytes")
PY
