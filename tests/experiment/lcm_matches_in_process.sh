#!/usr/bin/env bash
# rectify-experiment --lcm (every run as rectify-controller + rectify-sim in
# lockstep over LCM, inside a private network namespace) gives the same
# numbers as the in-process grid for the same seeds: every summary column of
# runs.csv up to ticks_moving is equal as text (17 significant digits). So does
# --lcm --bridge, where every controller runs from a controller configuration
# alone (bridge mode: the sim streams the robot's programmed joints).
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
echo "$(($(wc -l < "$work/inproc/runs.csv") - 1)) runs: over LCM == in process == over LCM in bridge mode, columns 1..$cols"
