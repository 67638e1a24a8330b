#!/usr/bin/env bash
# CI in named stages, each in its own build tree under build-ci/, so that a
# change is proven with only what it needs:
#   library     librectify alone (no control, LCM, apps or simulator) and its tests
#   controller  everything but the simulator: librectify, control, scenario,
#               records, the LCM types, rectify-controller, rectify-report, and
#               every test that needs no simulator
#   lint        scripts/lint.sh (clang-format, clang-tidy) on the controller tree
#   full        ./test.sh: the whole suite (the README's test command)
#
#   scripts/ci.sh [STAGE...]     default: library controller lint full
#
# Each stage prints its name and how long it took; the first that fails ends
# the run with its exit code.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ci="$root/build-ci"
stages=("$@")
((${#stages[@]})) || stages=(library controller lint full)
for s in "${stages[@]}"; do
  case "$s" in
    library|controller|lint|full) ;;
    -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "ci.sh: unknown stage '$s' (library, controller, lint, full)" >&2; exit 2 ;;
  esac
done

"$root/scripts/setup.sh" --no-build
venv="$root/.venv"
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
jobs="$(nproc)"
# The nested meta-tests (sanitizer tree, fuzzers, installs) belong to the full stage.
no_meta=(-DRECTIFY_SANITIZER_TESTS=OFF -DRECTIFY_FUZZ_TESTS=OFF -DRECTIFY_INSTALL_TESTS=OFF)

configure_build_test() {  # tree, ctest args..., --, cmake args...
  local tree="$1"; shift
  local ctest_args=()
  while (($#)) && [ "$1" != "--" ]; do ctest_args+=("$1"); shift; done
  shift
  cmake -S "$root" -B "$tree" -G Ninja -DCMAKE_BUILD_TYPE=Release "${no_meta[@]}" "$@" >"$tree.configure.log" 2>&1 ||
    { cat "$tree.configure.log"; return 1; }
  cmake --build "$tree" -- -j"$jobs" >"$tree.build.log" 2>&1 || { tail -n 60 "$tree.build.log"; return 1; }
  ctest --test-dir "$tree" --output-on-failure -j"$jobs" "${ctest_args[@]}"
}

stage_library() {
  configure_build_test "$ci/library" -- -DRECTIFY_BUILD_CONTROL=OFF -DRECTIFY_BUILD_LCM=OFF -DRECTIFY_BUILD_APPS=OFF
  if grep -q '^Bullet_DIR\|^BULLET_\|^Eigen3_DIR\|^lcm_DIR' "$ci/library/CMakeCache.txt"; then
    echo "FAIL: the library-only configure looked for Bullet, Eigen or LCM"; return 1
  fi
}
stage_controller() {
  # targets_build_without_the_simulator is this stage's own configuration again: left to the full stage.
  configure_build_test "$ci/controller" -E '^targets_build_without_the_simulator$' -- \
    -DRECTIFY_BUILD_SIM=OFF -DCMAKE_PREFIX_PATH="$site" -DRECTIFY_VENV="$venv"
  if grep -q '^Bullet_DIR\|^BULLET_' "$ci/controller/CMakeCache.txt"; then
    echo "FAIL: the configure without the simulator looked for Bullet"; return 1
  fi
}
stage_lint() {
  [ -f "$ci/controller/compile_commands.json" ] || stage_controller
  "$root/scripts/lint.sh" --build-dir "$ci/controller"
}
stage_full() { "$root/test.sh"; }

mkdir -p "$ci"
for s in "${stages[@]}"; do
  printf '\033[1m[ci] stage %s\033[0m\n' "$s"
  t0=$SECONDS
  rc=0
  "stage_$s" || rc=$?
  if ((rc)); then
    printf '\033[1m[ci] stage %s FAILED (exit %d) after %d s\033[0m\n' "$s" "$rc" $((SECONDS - t0))
    exit "$rc"
  fi
  printf '\033[1m[ci] stage %s passed in %d s\033[0m\n' "$s" $((SECONDS - t0))
done
