# Sanitizer run-time options of the sanitized tree (scripts/sanitize.sh sources
# this; so can you, to run one of its binaries by hand:
#   . tests/sanitize/options.sh && build/sanitize/apps/run/rectify-run ...).
# Options already in the environment come after these, so they win.
#
# ASan: stop at the first error with abort() (a signal CTest and the Python
#   harnesses both see as a failure), leaks checked at every exit,
#   initialisation order checked as well. Stack use-after-return is not
#   (ASan's default): it costs the suite ~15 % more time.
# LSan: third-party leaks suppressed by lsan.supp (each entry says why);
#   the list of suppressions used is not printed (tests read stderr).
# UBSan: the tree is built with -fno-sanitize-recover=all, so any finding
#   ends the process; these options add the stack trace and abort().
_rectify_sanitize_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
export ASAN_OPTIONS="abort_on_error=1:halt_on_error=1:detect_leaks=1:check_initialization_order=1:strict_init_order=1:print_summary=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export LSAN_OPTIONS="suppressions=$_rectify_sanitize_dir/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:abort_on_error=1:print_summary=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
unset _rectify_sanitize_dir
