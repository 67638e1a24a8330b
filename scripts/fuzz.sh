#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz with clang (a build tree of its
# own, everything under ASan + UBSan) and runs them, reporting per target and
# in total the executions and where crash files went. Exit 1 on any finding
# (a crash, a sanitizer report, a timeout, an out-of-memory), 2 on usage.
#
#   scripts/fuzz.sh [--time SECONDS_PER_TARGET | --total SECONDS] [--jobs N]
#                   [--build-dir DIR] [--no-build] [--fresh] [targets...]
#
#   --time S     run each target S seconds (default 60)
#   --total S    share S seconds among the targets instead (what CTest's fuzz_smoke uses)
#   --jobs N     fuzzing processes per target, in parallel, sharing one corpus (default: nproc)
#   --build-dir  the clang build tree (default <repo>/build-fuzz; CTest's fuzz_smoke uses the
#                sanitizer tree <build>/sanitize, which has the fuzzers too); --no-build: it is built already
#   --fresh      start from the seed corpus only (forget what earlier runs found; CTest uses this,
#                so its minute is spent fuzzing, not replaying an ever larger corpus)
#   targets      default: every target in <build-dir>/tests/fuzz/fuzzers.txt
#
# Each target starts from its checked-in seed corpus tests/fuzz/corpus/<name>/
# and keeps what it finds in <build-dir>/fuzz-corpus/<name>/ (the seeds are
# never written). Crash files go to <build-dir>/fuzz-artifacts/<name>/; logs
# to <build-dir>/fuzz-logs/. To keep a crash as a regression input, copy it to
# tests/fuzz/corpus/<name>/regression-<what> and add a unit test.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build-fuzz"
per_target=60 total="" jobs="$(nproc)" do_build=1 fresh=0
targets=()

usage() { awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit "${1:-2}"; }
while (($#)); do
  case "$1" in
    --time) per_target="${2:?}"; shift 2 ;;
    --total) total="${2:?}"; shift 2 ;;
    --jobs) jobs="${2:?}"; shift 2 ;;
    --build-dir) build="${2:?}"; shift 2 ;;
    --no-build) do_build=0; shift ;;
    --fresh) fresh=1; shift ;;
    -h|--help) usage 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; usage 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
for v in "$per_target" "$jobs" ${total:+"$total"}; do
  [[ "$v" =~ ^[0-9]+$ ]] && ((v > 0)) || { echo "fuzz.sh: not a positive integer: $v" >&2; exit 2; }
done
build="$(mkdir -p "$build" && cd "$build" && pwd)"
# Leaks inside uninstrumented third-party code (liblcm and glib under the node
# fuzzers) are suppressed as in the sanitized suite (tests/sanitize/lsan.supp).
export LSAN_OPTIONS="suppressions=$root/tests/sanitize/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"

if ((do_build)); then
  command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (scripts/setup.sh installs clang)" >&2; exit 2; }
  venv="$root/.venv"
  if [ ! -f "$build/CMakeCache.txt" ]; then
    site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
    cmake -S "$root" -B "$build" -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
      -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRECTIFY_BUILD_FUZZERS=ON -DRECTIFY_BUILD_TESTS=OFF \
      -DRECTIFY_SANITIZER_TESTS=OFF -DRECTIFY_INSTALL_TESTS=OFF -DRECTIFY_FUZZ_TESTS=OFF \
      -DCMAKE_PREFIX_PATH="$site" -DRECTIFY_VENV="$venv" >/dev/null
  fi
  cmake --build "$build" --target rectify_fuzzers -- -j"$(nproc)"
fi

manifest="$build/tests/fuzz/fuzzers.txt"
[ -f "$manifest" ] || { echo "fuzz.sh: $manifest missing (configure with -DRECTIFY_BUILD_FUZZERS=ON)" >&2; exit 2; }
declare -A exe corpus options
all=()
while IFS=$'\t' read -r name path seeds opts; do
  [ -n "$name" ] || continue
  all+=("$name"); exe[$name]="$path"; corpus[$name]="$seeds"; options[$name]="$opts"
done <"$manifest"
((${#targets[@]})) || targets=("${all[@]}")
for t in "${targets[@]}"; do
  [ -n "${exe[$t]:-}" ] || { echo "fuzz.sh: no target $t (have: ${all[*]})" >&2; exit 2; }
  [ -x "${exe[$t]}" ] || { echo "fuzz.sh: ${exe[$t]} not built" >&2; exit 2; }
done
if [ -n "$total" ]; then
  per_target=$((total / ${#targets[@]}))
  ((per_target > 0)) || per_target=1
fi

logs="$build/fuzz-logs"
mkdir -p "$logs"
printf 'fuzzing %d target(s), %d s each, %d process(es) per target\n' "${#targets[@]}" "$per_target" "$jobs"
grand=0 failed=0
for t in "${targets[@]}"; do
  work="$build/fuzz-corpus/$t" art="$build/fuzz-artifacts/$t"
  ((fresh)) && rm -rf "$work"
  mkdir -p "$work" "$art"
  seeds=()
  [ -d "${corpus[$t]}" ] && seeds=("${corpus[$t]}")
  stamp="$logs/.$t.start"
  touch "$stamp"
  pids=()
  for ((j = 0; j < jobs; ++j)); do
    # shellcheck disable=SC2086  # options: libFuzzer flags, split on purpose
    "${exe[$t]}" -max_total_time="$per_target" -print_final_stats=1 -rss_limit_mb=512 -malloc_limit_mb=512 \
      -timeout=10 -seed=$((j + 1)) -artifact_prefix="$art/" ${options[$t]} "$work" "${seeds[@]}" \
      >"$logs/$t.$j.log" 2>&1 &
    pids+=($!)
  done
  status=0
  for p in "${pids[@]}"; do wait "$p" || status=1; done
  runs=0
  for ((j = 0; j < jobs; ++j)); do
    n="$(sed -n 's/^stat::number_of_executed_units: *//p' "$logs/$t.$j.log" | tail -1)"
    runs=$((runs + ${n:-0}))
  done
  grand=$((grand + runs))
  if ((status)); then
    failed=1
    printf '%-20s %12d executions  FINDING (logs: %s/%s.*.log)\n' "$t" "$runs" "$logs" "$t"
    grep -h -m3 -E '^==[0-9]+==ERROR|SUMMARY:|^fuzz_[a-z_]+:|deadly signal|out-of-memory|timeout' "$logs/$t".*.log | sed 's/^/    /' || true
    find "$art" -type f -newer "$stamp" | sed 's|^|    crash file: |'
    [ -n "$(find "$art" -type f -newer "$stamp")" ] || echo "    (no crash file: see the logs)"
  else
    printf '%-20s %12d executions  ok (corpus %d inputs; crash files would go to %s/)\n' "$t" "$runs" \
      "$(find "$work" -type f | wc -l)" "$art"
  fi
done
printf '%-20s %12d executions%s\n' "total" "$grand" "$( ((failed)) && echo '  (FINDINGS: see above)')"
exit "$failed"
