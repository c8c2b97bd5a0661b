#!/usr/bin/env bash
# The two quick-start commands: `./dev.sh run` (main job on the simulated array) and
# `./dev.sh test` (every test). Both install what is missing and build first.
set -euo pipefail
cd "$(dirname "$0")"
BUILD=${PINARRAY_BUILD:-build}

build() {
  bash scripts/install-deps.sh
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$BUILD" -j"$(nproc)"
}

case "${1:-}" in
  run)
    build
    shift
    exec "$BUILD/tools/demo/pinarray-demo" "$@"
    ;;
  test)
    build
    # Host tests (unit, codec, simavr, Python via ctest), then the SocketCAN tests in the vcan VM.
    ctest --test-dir "$BUILD" --output-on-failure -j"$(nproc)"
    if [ -x tests/vcan/run.sh ]; then
      tests/vcan/run.sh "$BUILD"
    fi
    ;;
  *)
    echo "usage: ./dev.sh run | test" >&2
    exit 2
    ;;
esac
