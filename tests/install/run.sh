#!/usr/bin/env bash
# Builds librectify alone, installs it into a scratch prefix, then builds and
# runs consumers against the installed package: CMake (shared, static, C++)
# and pkg-config (shared and static).
set -euo pipefail
src="$1"; work="$2"
rm -rf "$work"; mkdir -p "$work"
cmake -S "$src" -B "$work/lib" -G Ninja -DCMAKE_BUILD_TYPE=Release -DRECTIFY_BUILD_TESTS=OFF \
  -DRECTIFY_BUILD_APPS=OFF -DRECTIFY_BUILD_SIM=OFF -DRECTIFY_BUILD_LCM=OFF \
  -DCMAKE_INSTALL_PREFIX="$work/prefix" >/dev/null
cmake --build "$work/lib" >/dev/null
cmake --install "$work/lib" >/dev/null
test -f "$work/prefix/include/rectify/rectify.h"
test -f "$work/prefix/include/rectify/rectify_export.h"
ls "$work/prefix/lib/librectify.so.0.4" "$work/prefix/lib/librectify.a" >/dev/null

cmake -S "$src/tests/install/consumer" -B "$work/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_C_FLAGS="-Wall -Wextra -pedantic -Werror" -DCMAKE_CXX_FLAGS="-Wall -Wextra -pedantic -Werror" >/dev/null
cmake --build "$work/consumer" >/dev/null
LD_LIBRARY_PATH="$work/prefix/lib" "$work/consumer/consumer_shared"
"$work/consumer/consumer_static"
LD_LIBRARY_PATH="$work/prefix/lib" "$work/consumer/consumer_cxx"
# the shared consumer really links the shared library
readelf -d "$work/consumer/consumer_shared" | grep -q 'librectify.so.0.4\]'

export PKG_CONFIG_PATH="$work/prefix/lib/pkgconfig"
pkg-config --exists 'rectify >= 0.1'
cc -std=c99 -Wall -Wextra -pedantic -Werror "$src/tests/install/consumer/consumer.c" -o "$work/pc_shared" \
  $(pkg-config --cflags --libs rectify)
LD_LIBRARY_PATH="$work/prefix/lib" "$work/pc_shared"
cc -std=c99 -Wall -Wextra -pedantic -Werror -DRECTIFY_STATIC_DEFINE "$src/tests/install/consumer/consumer.c" \
  -o "$work/pc_static" $(pkg-config --cflags rectify) "$work/prefix/lib/librectify.a" $(pkg-config --static --libs-only-l rectify | sed 's/-lrectify//')
"$work/pc_static"
echo "installed package: CMake (shared, static, C++) and pkg-config consumers built and ran"
