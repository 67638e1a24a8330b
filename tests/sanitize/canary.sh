#!/bin/sh
# canary.sh EXE KIND PATTERN: EXE KIND must fail (non-zero exit, as the
# sanitizer ends it) with PATTERN in its output.
exe="$1" kind="$2" pattern="$3"
out="$("$exe" "$kind" 2>&1)"
rc=$?
printf '%s\n' "$out"
if [ "$rc" -eq 0 ]; then
  echo "FAIL: the $kind canary exited 0: the finding did not end the process"
  exit 1
fi
if ! printf '%s\n' "$out" | grep -q "$pattern"; then
  echo "FAIL: the $kind canary exited $rc without the report ($pattern)"
  exit 1
fi
echo "ok: $kind finding reported and fatal (exit $rc)"
