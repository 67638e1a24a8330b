#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian 12 machine (run as root, or with sudo available):
# Debian packages, the project's Python venv (.venv), CMake configure and build.
# A second run only re-checks and lets ninja confirm the build is up to date.
#   scripts/setup.sh [--no-build]   --no-build: packages and venv only (scripts/ci.sh's own trees)
set -euo pipefail
no_build=0
case "${1:-}" in
  --no-build) no_build=1 ;;
  "") ;;
  *) echo "setup.sh: unknown argument '$1' (only --no-build)" >&2; exit 2 ;;
esac
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${RECTIFY_BUILD_DIR:-$root/build}"
venv="$root/.venv"

say() { printf '\033[1m[setup]\033[0m %s\n' "$*"; }

debian_packages=(
  cmake ninja-build g++ pkg-config git
  libeigen3-dev libbullet-dev liburdfdom-dev liburdfdom-tools
  libgtest-dev libgmock-dev libcli11-dev libtomlplusplus-dev libbenchmark-dev
  liborocos-kdl-dev
  openjdk-17-jdk
  python3 python3-venv
  valgrind iproute2 util-linux
  time  # GNU time: the peak RSS of the processes in scripts/bench-multiprocess.sh
  # The fuzzers (tests/fuzz): clang, and the libFuzzer/sanitizer runtimes, which
  # clang-14 only recommends (and recommends are not installed here).
  clang libclang-rt-14-dev
  # scripts/lint.sh
  clang-format clang-tidy
)

missing=()
for p in "${debian_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if ((${#missing[@]})); then
  say "installing Debian packages: ${missing[*]}"
  sudo_cmd=(); [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  # Another apt run (unattended upgrades, a second checkout's set-up) holding
  # apt's locks is waited for, not a failure: install waits by the option,
  # update (whose lists lock the option does not cover) by retrying.
  apt_wait=(-o DPkg::Lock::Timeout=900)
  for ((try = 0; ; try++)); do
    if update_log="$("${sudo_cmd[@]}" apt-get "${apt_wait[@]}" update -qq 2>&1)"; then break; fi
    if ! grep -q 'Could not get lock' <<<"$update_log" || ((try >= 180)); then
      printf '%s\n' "$update_log" >&2
      exit 1
    fi
    ((try > 0)) || say "apt is busy in another process; waiting for its lock"
    sleep 5
  done
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get "${apt_wait[@]}" install -y -qq --no-install-recommends "${missing[@]}"
fi

# Debian's interpreter, not whatever python3 is first on PATH, so the venv is the same everywhere.
python=/usr/bin/python3
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$root/requirements.txt" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  say "creating Python environment $venv (pinned requirements.txt)"
  "$python" -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r "$root/requirements.txt"
  echo "$want" > "$stamp"
fi
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
((no_build)) && exit 0

if [ ! -f "$build/CMakeCache.txt" ]; then
  say "configuring $build"
  cmake -S "$root" -B "$build" -G Ninja \
    -DCMAKE_BUILD_TYPE="${RECTIFY_BUILD_TYPE:-Release}" \
    -DCMAKE_PREFIX_PATH="$site" \
    -DRECTIFY_VENV="$venv" >/dev/null
fi
say "building (ninja; nothing to do if up to date)"
cmake --build "$build" -- -j"$(nproc)"
