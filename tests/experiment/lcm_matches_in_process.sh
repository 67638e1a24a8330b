#!/usr/bin/env bash
# rectify-experiment --lcm (every run as rectify-controller + rectify-sim in
# lockstep over LCM, inside a private network namespace) gives the same
# numbers as the in-process grid for the same seeds: every summary column of
# runs.csv up to ticks_moving is equal as text (17 significant digits). So does
# --lcm --bridge, where every controller runs from a controller configuration
# alone (bridge mode: the sim streams the robot's programmed joints), and so
# do both with --loop-socket (the servo loop over a Unix socket, the rest on
# LCM), in bridge mode with a work directory too deep for a socket address.
# Exit 77 (skip) where network namespaces are not permitted.
#   lcm_matches_in_process.sh RECTIFY_EXPERIMENT WORKDIR
set -euo pipefail
exe="$1" work="$2"
if [ -z "${RECTIFY_IN_NETNS:-}" ]; then
  unshare -n true 2>/dev/null || { echo "SKIP: network namespaces are not permitted here (needs root)"; exit 77; }
  exec env RECTIFY_IN_NETNS=1 unshare -n "$0" "$@"
fi
ip link set lo up
ip route add 224.0.0.0/4 dev lo
links="$(ip -o link show | awk -F': ' '{print $2}')"
[ "$links" = "lo" ] || { echo "FAIL: unexpected interfaces in the test namespace: $links"; exit 1; }
rm -rf "$work"
grid=(--length-mm 40 --speeds 5,10 --kps 0 --kis 0.1,0.4 --repeats 1 --seed 5 -q --no-plots --jobs 2)
"$exe" "${grid[@]}" --lcm -o "$work/lcm" > "$work.lcm.log" 2>&1 || { cat "$work.lcm.log"; exit 1; }
"$exe" "${grid[@]}" --lcm --bridge -o "$work/bridge" > "$work.bridge.log" 2>&1 || { cat "$work.bridge.log"; exit 1; }
"$exe" "${grid[@]}" -o "$work/inproc" > "$work.inproc.log" 2>&1 || { cat "$work.inproc.log"; exit 1; }
"$exe" "${grid[@]}" --lcm --loop-socket -o "$work/loop" > "$work.loop.log" 2>&1 || { cat "$work.loop.log"; exit 1; }
deep="$work/a-work-directory-deeper-than-a-unix-socket-address-can-name/$(printf 'x%.0s' {1..60})"
"$exe" "${grid[@]}" --lcm --bridge --loop-socket -o "$deep" > "$work.loopbridge.log" 2>&1 ||
  { cat "$work.loopbridge.log"; exit 1; }
grep -q "servo loop over a Unix socket" "$work.loop.log" || { echo "FAIL: --loop-socket was not used"; exit 1; }
for log in "$work"/loop/lcm/run0/sim.log "$deep"/lcm/run0/sim.log; do
  grep -q "loop socket '.*': peer connected" "$log" || { echo "FAIL: no peer on the loop socket ($log)"; cat "$log"; exit 1; }
done
if ls "${TMPDIR:-/tmp}"/rectify-*/loop.sock >/dev/null 2>&1; then
  echo "FAIL: a temporary loop socket directory was left behind"; exit 1
fi
grep -q "over LCM" "$work.lcm.log" || { echo "FAIL: the --lcm run did not go over LCM"; exit 1; }
ls "$work/lcm/lcm/run0/scenario.toml" >/dev/null
cols=$(head -1 "$work/inproc/runs.csv" | tr ',' '\n' | grep -n '^ticks_moving$' | cut -d: -f1)
if ! diff <(cut -d, -f1-"$cols" "$work/lcm/runs.csv") <(cut -d, -f1-"$cols" "$work/inproc/runs.csv"); then
  echo "FAIL: runs over LCM differ from the in-process runs"
  exit 1
fi
ls "$work/bridge/lcm/run0/controller.toml" >/dev/null
if grep -q '^\[seam\]\|^\[program\]' "$work/bridge/lcm/run0/controller.toml"; then
  echo "FAIL: the bridge-mode controller configuration holds the seam or the program"; exit 1
fi
if ! diff <(cut -d, -f1-"$cols" "$work/bridge/runs.csv") <(cut -d, -f1-"$cols" "$work/inproc/runs.csv"); then
  echo "FAIL: runs over LCM in bridge mode differ from the in-process runs"
  exit 1
fi
for variant in "$work/loop" "$deep"; do
  if ! diff <(cut -d, -f1-"$cols" "$variant/runs.csv") <(cut -d, -f1-"$cols" "$work/inproc/runs.csv"); then
    echo "FAIL: runs with --loop-socket ($variant) differ from the in-process runs"
    exit 1
  fi
done
echo "$(($(wc -l < "$work/inproc/runs.csv") - 1)) runs: over LCM == in process == over LCM in bridge mode ==" \
  "with --loop-socket (and in bridge mode), columns 1..$cols"
