#!/usr/bin/env bash
# The programs that face a real robot or its logs do not carry the
# simulator: neither their link line nor their loaded libraries name Bullet.
#   no_bullet.sh BUILD_DIR EXECUTABLE...
set -euo pipefail
build="$1"; shift
status=0
for exe in "$@"; do
  name="$(basename "$exe")"
  [ -x "$exe" ] || { echo "FAIL: $exe is not built"; exit 1; }
  # What the dynamic loader brings in (direct and indirect).
  if ldd "$exe" | grep -i 'bullet\|libBullet\|LinearMath'; then
    echo "FAIL: $name loads Bullet (ldd above)"; status=1
  fi
  # What the link line named, --as-needed or not.
  line="$(ninja -C "$build" -t commands "$name" | tail -n 1)"
  if grep -qi 'bullet\|LinearMath' <<<"$line"; then
    echo "FAIL: $name's link line names Bullet:"; echo "$line" | tr ' ' '\n' | grep -i 'bullet\|LinearMath'; status=1
  fi
  [ "$status" = 0 ] && echo "ok: $name: no Bullet on its link line or among its $(ldd "$exe" | wc -l) loaded libraries"
done
exit "$status"
