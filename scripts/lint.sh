#!/usr/bin/env bash
# Lint: clang-format over every tracked C/C++ file (.clang-format: the C
# library's style under librectify/, examples/ and the librectify tests, the
# C++ style elsewhere), and clang-tidy (.clang-tidy: bug patterns and the
# static analyzer) over the libraries that face a real robot: librectify,
# control, scenario and records. The programs (apps/) and the simulator are
# formatted but not tidied: CLI11's and Bullet's headers make a tidy of them
# take minutes on 2 cores, for findings of style so far.
#
#   scripts/lint.sh [--build-dir DIR] [--format-only | --tidy-only] [--fix]
#
# --build-dir: a configured build tree with compile_commands.json (default
# build/, or $RECTIFY_BUILD_DIR). --fix: rewrite the files (clang-format -i)
# instead of failing. Exit 0 clean, 1 findings, 2 usage.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${RECTIFY_BUILD_DIR:-$root/build}"
do_format=1 do_tidy=1 fix=0
while (($#)); do
  case "$1" in
    --build-dir) build="$2"; shift 2 ;;
    --format-only) do_tidy=0; shift ;;
    --tidy-only) do_format=0; shift ;;
    --fix) fix=1; shift ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "lint.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
cd "$root"
for tool in clang-format clang-tidy; do
  command -v "$tool" >/dev/null || { echo "lint.sh: $tool not found (scripts/setup.sh installs it)" >&2; exit 2; }
done
status=0

if ((do_format)); then
  mapfile -t sources < <(git ls-files '*.c' '*.h' '*.cpp' '*.hpp')
  if ((fix)); then
    clang-format -i "${sources[@]}"
    echo "lint: clang-format applied to ${#sources[@]} files"
  elif clang-format --dry-run --Werror "${sources[@]}" 2>/tmp/rectify-lint-format.$$; then
    echo "lint: clang-format: ${#sources[@]} files formatted"
  else
    grep -E '^[^ ].*: (error|warning):' /tmp/rectify-lint-format.$$ | cut -d: -f1 | sort | uniq -c |
      awk '{print "  " $2 ": " $1 " lines to reformat"}'
    echo "lint: clang-format: files above differ from .clang-format (scripts/lint.sh --format-only --fix)"
    status=1
  fi
  rm -f /tmp/rectify-lint-format.$$
fi

if ((do_tidy)); then
  [ -f "$build/compile_commands.json" ] ||
    { echo "lint.sh: $build/compile_commands.json not found: configure the build first (scripts/setup.sh)" >&2; exit 2; }
  mapfile -t tidy_sources < <(git ls-files 'librectify/src/*.c' 'control/src/*.cpp' 'scenario/src/*.cpp' \
    'records/src/*.cpp')
  log="$(mktemp)"
  if printf '%s\n' "${tidy_sources[@]}" |
      xargs -P "$(nproc)" -n 1 clang-tidy -p "$build" --quiet >"$log" 2>&1; then
    echo "lint: clang-tidy: ${#tidy_sources[@]} files, no finding"
  else
    grep -E ': (error|warning):' "$log" || cat "$log"
    echo "lint: clang-tidy found the above (.clang-tidy)"
    status=1
  fi
  rm -f "$log"
fi
exit "$status"
