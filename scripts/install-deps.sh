#!/usr/bin/env bash
# Installs everything pinarray needs on Debian 12 / Raspberry Pi OS bookworm; safe to run again.
# Debian packages for the C/C++/AVR toolchain and a Python venv (.venv) for the Python tools.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

# One package a line: what pinarray uses it for.
PKGS=(
  build-essential cmake ninja-build pkg-config git   # host build
  clang-format                                     # the one .clang-format
  liblcm-dev liblcm-bin libglib2.0-dev             # LCM C/C++ runtime (its .pc needs glib), lcm-gen
  libeigen3-dev libfftw3-dev                       # planners' linear algebra and DCTs
  libopencv-dev                                    # tracker: camera, detection, images
  libgtest-dev libgmock-dev libbenchmark-dev       # tests and benchmarks
  libtomlplusplus-dev nlohmann-json3-dev libcli11-dev  # config, JSON reports, CLI parsing
  libboost-dev                                     # daemon: boost::lockfree SPSC queues (plan worker)
  libsystemd-dev systemd                           # sd_notify, systemd-analyze
  gcc-avr avr-libc binutils-avr avrdude            # Nano firmware
  simavr libsimavr-dev                             # run the real .elf in tests
  can-utils iproute2                               # candump/cansend, ip link for vcan
  nftables                                         # test: datagram loss for streamed plans
  qemu-system-x86 busybox-static cpio kmod         # the vcan test VM (kernel with CONFIG_CAN)
  python3 python3-venv python3-dev                 # Python tools
  rt-tests stress-ng                               # benchmarks: cyclictest reference, CPU load
)
if [ "$(dpkg --print-architecture)" = amd64 ]; then
  PKGS+=(g++-aarch64-linux-gnu)  # test: the planners still compile for the Pi's aarch64
fi

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Python tools: a venv beside the tree, from the pinned requirements.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c 'import sys' 2>/dev/null; then
  /usr/bin/python3 -m venv .venv
fi
if ! cmp -s scripts/requirements.txt .venv/.requirements.installed 2>/dev/null; then
  .venv/bin/pip install -q --disable-pip-version-check -r scripts/requirements.txt
  cp scripts/requirements.txt .venv/.requirements.installed
fi
echo "install-deps: ok"
