#!/usr/bin/env bash
# Builds the whole project with clang under AddressSanitizer + UndefinedBehaviorSanitizer
# (a build tree of its own: librectify, control, sim, apps, every test, and the
# libFuzzer targets, all from the same objects, -fsanitize=fuzzer-no-link) and
# runs its whole CTest suite there with the sanitizers set to stop at the first
# report. Any sanitizer report fails the test it happens in. A test that fails
# runs once more, alone (the wall-clock-paced multi-process tests can miss their
# timing on a loaded machine); one that fails again fails the suite. Exit:
# ctest's (0 all passed, 8 some failed), 1 when the build fails, 2 on usage.
#
#   scripts/sanitize.sh [--build-dir DIR] [--build-only | --no-build] [--venv DIR]
#                       [--jobs N] [ctest arguments...]
#
#   --build-dir   the clang tree (default <repo>/build-sanitize; CTest's sanitize_build uses <build>/sanitize)
#   --build-only  configure and build, run nothing (CTest's sanitize_build)
#   --no-build    run the suite of a tree built already (CTest's sanitize_suite)
#   --venv        the project's Python environment (default <repo>/.venv)
#   --jobs N      tests in parallel (default: nproc)
#   ctest args    passed on, e.g. -R mp_two_hosts, -L unit
#
# The suite is the tree's whole suite except, by name: librectify_no_allocation
# (it interposes malloc itself; ASan owns the allocator) and
# librectify_symbols_libm_only (a sanitized librectify references the ASan
# runtime by design). The tree has no meta-tests (sanitize_*, fuzz_smoke, the
# installed-package test, which builds its own unsanitized librectify with the
# system compiler): it is configured without them.
#
# The sanitizer options (tests/sanitize/options.sh) are exported here, so
# they hold for everything the tests start: the processes of the mp tests,
# lcm-logger, Python and the JVM (neither instrumented, the options are
# inert there). Leaks inside third-party code are suppressed by
# tests/sanitize/lsan.supp, each entry with its reason; project code never.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build-sanitize" venv="$root/.venv" jobs="$(nproc)" do_build=1 do_test=1
cc="${RECTIFY_CLANG:-clang}" cxx="${RECTIFY_CLANGXX:-clang++}"
args=()

usage() { awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit "${1:-2}"; }
while (($#)); do
  case "$1" in
    --build-dir) build="${2:?}"; shift 2 ;;
    --build-only) do_test=0; shift ;;
    --no-build) do_build=0; shift ;;
    --venv) venv="${2:?}"; shift 2 ;;
    --jobs) jobs="${2:?}"; shift 2 ;;
    -h|--help) usage 0 ;;
    *) args+=("$1"); shift ;;
  esac
done
[[ "$jobs" =~ ^[0-9]+$ ]] && ((jobs > 0)) || { echo "sanitize.sh: --jobs: not a positive integer: $jobs" >&2; exit 2; }
build="$(mkdir -p "$build" && cd "$build" && pwd)"
# shellcheck source=../tests/sanitize/options.sh
. "$root/tests/sanitize/options.sh"

if ((do_build)); then
  t0=$SECONDS
  command -v "$cxx" >/dev/null && command -v "$cc" >/dev/null ||
    { echo "sanitize.sh: $cc / $cxx not found (scripts/setup.sh installs clang and libclang-rt-14-dev)" >&2; exit 2; }
  # A tree of this project configured otherwise (another compiler, the old
  # librectify-only sanitizer tree) starts afresh: CMake cannot change compilers.
  cache="$build/CMakeCache.txt"
  if [ -f "$cache" ] && ! grep -qx 'CMAKE_BUILD_TYPE:STRING=Sanitize' "$cache"; then
    grep -qx "CMAKE_HOME_DIRECTORY:INTERNAL=$root" "$cache" ||
      { echo "sanitize.sh: $build holds another project's build tree: not touching it" >&2; exit 2; }
    echo "sanitize.sh: $build was configured otherwise: starting it afresh"
    find "$build" -mindepth 1 -delete
  fi
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  # -O2: the suite (Eigen-heavy simulation, not inlined at -O1) runs ~25 %
  # faster than at -O1 for ~20 % more compile time. Assertions stay on (no
  # NDEBUG): they are checks too. -gline-tables-only: file:line in every
  # stack trace, without the cost of full debug info.
  cmake -S "$root" -B "$build" -G Ninja \
    -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
    -DCMAKE_BUILD_TYPE=Sanitize \
    -DCMAKE_C_FLAGS_SANITIZE="-O2 -gline-tables-only" -DCMAKE_CXX_FLAGS_SANITIZE="-O2 -gline-tables-only" \
    -DRECTIFY_SANITIZE=ON -DRECTIFY_BUILD_FUZZERS=ON \
    -DRECTIFY_SANITIZER_TESTS=OFF -DRECTIFY_FUZZ_TESTS=OFF -DRECTIFY_INSTALL_TESTS=OFF \
    -DCMAKE_PREFIX_PATH="$site" -DRECTIFY_VENV="$venv" >/dev/null
  # The build runs test executables too (gtest_discover_tests lists their tests): sanitized, with the options above.
  cmake --build "$build" -- -j"$(nproc)" || { echo "sanitize.sh: the build failed" >&2; exit 1; }
  printf 'sanitize.sh: built %s in %d s\n' "$build" $((SECONDS - t0))
fi

if ((do_test)); then
  [ -f "$build/CTestTestfile.cmake" ] || { echo "sanitize.sh: $build is not built (run without --no-build)" >&2; exit 2; }
  t0=$SECONDS
  status=0
  ctest --test-dir "$build" -j"$jobs" --output-on-failure --no-tests=error \
    -E '^(librectify_no_allocation|librectify_symbols_libm_only)$' "${args[@]}" || status=$?
  if ((status != 0)); then
    # The multi-process tests are paced by the wall clock, and sanitized programs run 2-3x slower:
    # on a loaded 2-core machine one of them can miss its timing. What failed runs once more, alone;
    # a failure that repeats fails the suite (both outputs are above).
    echo "sanitize.sh: the failed tests once more, one at a time:" >&2
    status=0
    ctest --test-dir "$build" --rerun-failed --output-on-failure -j1 || status=$?
  fi
  printf 'sanitize.sh: suite ran in %d s (exit %d)\n' $((SECONDS - t0)) "$status"
  exit "$status"
fi
