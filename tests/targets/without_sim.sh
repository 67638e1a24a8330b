#!/usr/bin/env bash
# A configure with the simulator off still builds librectify, the controller
# and the report tool: what an integration on a real robot needs.
#   without_sim.sh SOURCE_DIR WORK_DIR [CMAKE_ARGS...]
set -euo pipefail
src="$1" work="$2"; shift 2
rm -rf "$work"
cmake -S "$src" -B "$work" -G Ninja -DCMAKE_BUILD_TYPE=Release -DRECTIFY_BUILD_SIM=OFF -DRECTIFY_BUILD_TESTS=OFF \
  -DRECTIFY_SANITIZER_TESTS=OFF -DRECTIFY_INSTALL_TESTS=OFF -DRECTIFY_FUZZ_TESTS=OFF "$@" > "$work.configure.log" 2>&1 \
  || { cat "$work.configure.log"; exit 1; }
if grep -q '^BULLET_\|^Bullet_DIR' "$work/CMakeCache.txt"; then
  echo "FAIL: the configure without the simulator looked for Bullet:"; grep '^BULLET_\|^Bullet_DIR' "$work/CMakeCache.txt"; exit 1
fi
cmake --build "$work" --target rectify rectify-controller rectify-report -- -j"$(nproc)" > "$work.build.log" 2>&1 \
  || { tail -n 40 "$work.build.log"; exit 1; }
for exe in apps/controller/rectify-controller apps/report/rectify-report; do
  "$work/$exe" --version >/dev/null || { echo "FAIL: $exe --version"; exit 1; }
done
echo "ok: librectify, rectify-controller and rectify-report built with RECTIFY_BUILD_SIM=OFF (no Bullet configured)"
