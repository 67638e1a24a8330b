#!/usr/bin/env bash
# Test apps/rectify-spy without a display or network: --help, the error when
# the jar is missing, and a launch through the venv's real lcm-spy entry point
# and the wheel's launcher script with a stand-in `java` on PATH that records
# its command line and environment, proving the jar reaches lcm-spy's class
# path and the arguments reach lcm.spy.Spy.
#
#   test_rectify_spy.sh <rectify-spy> <build-dir> <venv>
set -euo pipefail
spy="$1" build="$2" venv="$3"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { printf 'FAIL: %s\n' "$*" >&2; failures=$((failures + 1)); }

# 1. --help
if out="$("$spy" --help 2>&1)"; then
  grep -q '^Usage: rectify-spy' <<<"$out" || fail "--help does not print the usage"
  grep -q -- '--lcm-url' <<<"$out" || fail "--help does not mention --lcm-url"
else
  fail "--help exits with $?"
fi

# 2. missing jar: a clear error, non-zero exit, and java never started
mkdir -p "$tmp/fakebin" "$tmp/empty-build"
cat > "$tmp/fakebin/java" <<'JAVA'
#!/bin/sh
# Stand-in for java: record what lcm-spy's launcher passes, one item a line.
out="${FAKE_JAVA_LOG:?}"
printf '%s\n' "$@" > "$out.args"
printf '%s\n' "${CLASSPATH-}" > "$out.classpath"
exit 0
JAVA
chmod +x "$tmp/fakebin/java"
export FAKE_JAVA_LOG="$tmp/java"
if err="$(env -u RECTIFY_LCMTYPES_JAR PATH="$tmp/fakebin:$PATH" RECTIFY_BUILD_DIR="$tmp/empty-build" \
          RECTIFY_VENV="$venv" "$spy" --lcm-url=memq:// 2>&1)"; then
  fail "missing jar: exit status 0"
else
  grep -q 'run ./test.sh or scripts/setup.sh first' <<<"$err" || fail "missing jar: message was: $err"
  grep -q "$tmp/empty-build/java" <<<"$err" || fail "missing jar: message does not name where it looked: $err"
fi
[ ! -e "$tmp/java.args" ] || fail "missing jar: java was started anyway"

# 3. launch: the real venv lcm-spy entry point and wheel launcher, fake java
jar="$(readlink -f "$build/java/rectify_lcmtypes.jar")"
[ -f "$jar" ] || fail "no jar at $jar"
if ! env -u RECTIFY_LCMTYPES_JAR PATH="$tmp/fakebin:$PATH" RECTIFY_BUILD_DIR="$build" RECTIFY_VENV="$venv" \
       DISPLAY=:0 CLASSPATH=/opt/other/extra.jar \
       "$spy" --lcm-url=memq:// --extra 'two words' >"$tmp/out" 2>&1; then
  fail "launch failed: $(cat "$tmp/out")"
fi
if [ -f "$tmp/java.args" ]; then
  mapfile -t args < "$tmp/java.args"
  cp_value=""
  main_index=-1
  for i in "${!args[@]}"; do
    [ "${args[$i]}" = "-cp" ] && cp_value="${args[$((i + 1))]}"
    [ "${args[$i]}" = "lcm.spy.Spy" ] && main_index=$i
  done
  [ "$main_index" -ge 0 ] || fail "java not started with lcm.spy.Spy: ${args[*]}"
  tr ':' '\n' <<<"$cp_value" | grep -qx "$jar" || fail "rectify jar not on java -cp: $cp_value"
  tr ':' '\n' <<<"$cp_value" | grep -q '/lcm\.jar$' || fail "lcm.jar not on java -cp: $cp_value"
  tr ':' '\n' <<<"$cp_value" | grep -qx '/opt/other/extra.jar' || fail "caller's CLASSPATH dropped: $cp_value"
  rest=("${args[@]:$((main_index + 1))}")
  [ "${#rest[@]}" -eq 3 ] && [ "${rest[0]}" = "--lcm-url=memq://" ] && [ "${rest[1]}" = "--extra" ] \
    && [ "${rest[2]}" = "two words" ] || fail "arguments not passed to lcm.spy.Spy intact: ${rest[*]}"
  classpath_env="$(cat "$tmp/java.classpath")"
  [ "${classpath_env%%:*}" = "$jar" ] || fail "CLASSPATH seen by java does not start with the jar: $classpath_env"
else
  fail "java was never started"
fi

if [ "$failures" -eq 0 ]; then echo "rectify-spy: help, missing-jar error and launch all as expected"; fi
exit $((failures > 0))
