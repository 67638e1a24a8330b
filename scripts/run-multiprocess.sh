#!/usr/bin/env bash
# Starts the simulated cell and the controller as separate LCM processes in
# real time (and lcm-spy with the project's types if --spy is given), then
# waits; Ctrl-C stops them all. The LCM URL keeps packets on this host (ttl=0).
#   scripts/run-multiprocess.sh [--spy] [--lockstep] [--loop-socket] [--log FILE] [-- extra rectify-sim flags]
# --loop-socket: the servo loop also over a Unix socket (in a private temporary directory).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${RECTIFY_BUILD_DIR:-$root/build}"
export LCM_DEFAULT_URL="${LCM_DEFAULT_URL:-udpm://239.255.76.67:7667?ttl=0&recv_buf_size=8388608}"
spy=0 mode=realtime log="" loop=()
while [ $# -gt 0 ]; do
  case "$1" in
    --spy) spy=1 ;;
    --lockstep) mode=lockstep ;;
    --loop-socket) loop_dir="$(mktemp -d "${TMPDIR:-/tmp}/rectify-loop.XXXXXX")"; loop=(--loop-socket "$loop_dir/loop.sock") ;;
    --log) log="$2"; shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    --) shift; break ;;
    *) echo "error: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
for exe in apps/sim/rectify-sim apps/controller/rectify-controller; do
  [ -x "$build/$exe" ] || { echo "error: $build/$exe not built: run ./test.sh or scripts/setup.sh" >&2; exit 2; }
done
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  [ -z "${loop_dir:-}" ] || rm -rf "$loop_dir"
}
trap cleanup EXIT INT TERM
if [ -n "$log" ]; then
  # The wheel's real binary: its .venv/bin wrapper does not pass signals on.
  lcm_bin="$("$root/.venv/bin/python" -c 'import lcm, os; print(os.path.realpath(os.path.join(os.path.dirname(lcm.__file__), "..", "bin")))')"
  "$lcm_bin/lcm-logger" -f "$log" >/dev/null & pids+=($!)
  sleep 0.3
fi
if [ "$spy" = 1 ]; then "$root/apps/rectify-spy" & pids+=($!); fi
"$build/apps/controller/rectify-controller" "${loop[@]}" & pids+=($!)
echo "LCM URL $LCM_DEFAULT_URL; sim in $mode mode (Ctrl-C stops everything)"
"$build/apps/sim/rectify-sim" --mode "$mode" "${loop[@]}" "$@"
if [ -n "$log" ]; then echo "log: $log (analyse with: $build/apps/report/rectify-report $log)"; fi
