#!/usr/bin/env bash
# The whole project installed as a user installs it, then moved: it must work
# from wherever the tree ends up, with nothing of the build tree, the source
# tree's data or the venv.
#   1. cmake --install BUILD --prefix WORK/staged, then mv to WORK/moved;
#   2. no installed text file names the staging prefix (relocatable .pc and CMake files);
#   3. pkg-config points into the moved prefix and a consumer builds with it;
#      examples/ builds against it with CMake and its integration example
#      runs and converges;
#   4. every installed program answers --help and --version under env -i
#      (no LD_LIBRARY_PATH, no venv on PATH) and resolves all its libraries
#      inside the prefix; the defaults name data files of <prefix>/share/rectify;
#   5. an installed rectify-run tracks a short seam; an installed
#      rectify-experiment --lcm runs installed rectify-controller + rectify-sim
#      in lockstep, inside a private network namespace, and equals its own
#      in-process run;
#   6. rectify-spy starts lcm-spy from the installed jars without the venv
#      (headless here, so it must get as far as Java's HeadlessException).
# Exit 77 (skip) where network namespaces are not permitted.
#   installed_project.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build="$1" src="$2" work="$3"
fail() { echo "FAIL: $*"; exit 1; }

if [ -z "${RECTIFY_IN_NETNS:-}" ]; then
  unshare -n true 2>/dev/null || { echo "SKIP: network namespaces are not permitted here (needs root)"; exit 77; }
  exec env RECTIFY_IN_NETNS=1 unshare -n "$0" "$@"
fi
ip link set lo up
ip route add 224.0.0.0/4 dev lo

rm -rf "$work"; mkdir -p "$work"
staged="$work/staged" prefix="$work/moved"
cmake --install "$build" --prefix "$staged" >"$work/install.log" || { cat "$work/install.log"; fail "cmake --install"; }
mv "$staged" "$prefix"

# 2. relocatable: no installed text file names where it was installed.
if hits="$(grep -rIl -- "$staged" "$prefix")"; then fail "installed files name the install prefix $staged: $hits"; fi

# 3. pkg-config and the examples against the moved prefix.
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig"
pc_prefix="$(readlink -f "$(pkg-config --variable=prefix rectify)")"
[ "$pc_prefix" = "$(readlink -f "$prefix")" ] || fail "pkg-config prefix is $pc_prefix, not $prefix"
inc="$(pkg-config --cflags-only-I rectify | sed 's/^ *-I//; s/ *$//')"
[ "$(readlink -f "$inc")" = "$(readlink -f "$prefix/include")" ] || fail "pkg-config --cflags: -I$inc"
# shellcheck disable=SC2046
cc -std=c99 -Wall -Wextra -pedantic -Werror "$src/tests/install/consumer/consumer.c" -o "$work/pc_consumer" \
  $(pkg-config --cflags --libs rectify) -Wl,-rpath,"$prefix/lib" || fail "pkg-config consumer does not build"
"$work/pc_consumer" >"$work/pc_consumer.log" 2>&1 || { cat "$work/pc_consumer.log"; fail "pkg-config consumer"; }
cmake -S "$src/examples" -B "$work/examples" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_C_FLAGS="-Werror" >"$work/examples.log" 2>&1 || { cat "$work/examples.log"; fail "configure examples"; }
cmake --build "$work/examples" >>"$work/examples.log" 2>&1 || { cat "$work/examples.log"; fail "build examples"; }
readelf -d "$work/examples/01_sensor_thread" | grep -q "librectify.so" || fail "01_sensor_thread does not link librectify.so"
"$work/examples/01_sensor_thread" 1 >"$work/example.log" 2>&1 || { cat "$work/example.log"; fail "01_sensor_thread"; }

# 4. every program, bare environment.
bare=(env -i PATH=/usr/bin:/bin HOME="$work" LANG=C.UTF-8)
version="$(sed -n 's/^project(rectify VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")"
programs=(rectify-sim rectify-controller rectify-run rectify-experiment rectify-report rectify-demo rectify-bench
          rectify-bullet-bench rectify-spy)
for p in "${programs[@]}"; do
  exe="$prefix/bin/$p"
  [ -x "$exe" ] || fail "$p is not installed"
  "${bare[@]}" "$exe" --help >"$work/$p.help" 2>&1 || { cat "$work/$p.help"; fail "$p --help"; }
  got="$("${bare[@]}" "$exe" --version 2>&1)" || fail "$p --version: $got"
  [ "$got" = "$p $version" ] || fail "$p --version printed '$got', want '$p $version'"
  if file -b "$exe" | grep -q ELF; then
    libs="$(ldd "$exe")"
    if grep -q "not found" <<<"$libs"; then fail "$p: $(grep 'not found' <<<"$libs")"; fi
    for lib in liblcm librectify; do
      where="$(awk -v l="$lib" 'index($1, l) == 1 {print $3}' <<<"$libs")"
      [ -z "$where" ] || [ "$(readlink -f "$(dirname "$where")")" = "$(readlink -f "$prefix/lib")" ] ||
        fail "$p loads $lib from $where, not from $prefix/lib"
    done
  fi
done
grep -q -- "$prefix/share/rectify/scenarios/paper.toml" "$work/rectify-run.help" ||
  fail "rectify-run's default scenario is not the installed one: $(grep -m1 scenario "$work/rectify-run.help")"

# 5. the installed programs run.
(cd "$work" && "${bare[@]}" "$prefix/bin/rectify-run" --length-mm 20 --speed-mm-s 20 --summary-json "$work/run.json" \
  >"$work/run.log" 2>&1) || { cat "$work/run.log"; fail "installed rectify-run"; }
grep -q '"rms_true_mm"' "$work/run.json" || fail "rectify-run wrote no summary: $(cat "$work/run.json")"
grid=(--length-mm 20 --speeds 10 --kps 0 --kis 0.1 --repeats 1 --seed 3 -q --no-plots --no-predictive --jobs 1)
(cd "$work" && "${bare[@]}" "$prefix/bin/rectify-experiment" "${grid[@]}" --lcm -o "$work/exp_lcm" \
  >"$work/exp_lcm.log" 2>&1) || { cat "$work/exp_lcm.log"; fail "installed rectify-experiment --lcm"; }
grep -q "over LCM: each run is $prefix/bin/rectify-controller + $prefix/bin/rectify-sim" "$work/exp_lcm.log" ||
  fail "--lcm did not run the installed programs: $(grep 'over LCM' "$work/exp_lcm.log")"
(cd "$work" && "${bare[@]}" "$prefix/bin/rectify-experiment" "${grid[@]}" -o "$work/exp_inproc" \
  >"$work/exp_inproc.log" 2>&1) || { cat "$work/exp_inproc.log"; fail "installed rectify-experiment"; }
cols=$(head -1 "$work/exp_inproc/runs.csv" | tr ',' '\n' | grep -n '^ticks_moving$' | cut -d: -f1)
diff <(cut -d, -f1-"$cols" "$work/exp_lcm/runs.csv") <(cut -d, -f1-"$cols" "$work/exp_inproc/runs.csv") ||
  fail "installed: the run over LCM differs from the in-process run"

# 6. rectify-spy from the install tree (no venv: java + the installed lcm.jar).
spy_log="$work/spy.log"
"${bare[@]}" RECTIFY_VENV="$work/no-venv" timeout 60 "$prefix/bin/rectify-spy" >"$spy_log" 2>&1 || true
grep -q "HeadlessException" "$spy_log" || { cat "$spy_log"; fail "rectify-spy did not reach lcm-spy's window"; }

echo "installed and moved to $prefix: relocatable (.pc, CMake), examples built and converged," \
     "${#programs[@]} programs answer --help/--version with libraries from the prefix, rectify-run tracked," \
     "installed lockstep over LCM == in process, rectify-spy started from the installed jars"
