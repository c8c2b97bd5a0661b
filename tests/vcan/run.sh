#!/usr/bin/env bash
# Runs a build's AF_CAN tests (<build>/tests/vcan/vcan_tests.txt) on real SocketCAN vcan: in a
# qemu VM booting Debian's kernel (this machine's kernel has no CAN), or natively where vcan exists.
#
# The VM: Debian's linux-image-<abi>-amd64 (fetched with `apt-get download`, cached under
# tests/vcan/cache/, never installed), an initramfs of busybox, the real iproute2 `ip`/`tc`,
# can-utils, the CAN modules, and every listed test binary at its build path with its shared
# libraries; booted under TCG. Details and numbers: tests/vcan/README.md, docs/bench/vcan.md.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: tests/vcan/run.sh [--auto | --vm | --native] [--bench] [--shell] <build-dir>
  --auto    (default) run natively when vcan0 and vcan1 exist here or can be created
            (root, `modprobe vcan`), else in the qemu VM
  --vm      always in the VM          --native  always here (fails without vcan)
  --bench   also run the benchmarks listed in vcan_benches.txt (after the summary line)
  --shell   VM only: a shell on the console after the tests (interactive; no timeout)
environment:
  PINARRAY_VCAN_TIMEOUT       whole VM run, seconds (default 900)
  PINARRAY_VCAN_TEST_TIMEOUT  one test program, seconds (default 300)
  PINARRAY_VCAN_SMP / _MEM    VM cpus (1) and memory in MB (1024)
  PINARRAY_VCAN_KERNEL_PKG    kernel package (default: what linux-image-amd64 depends on)
  PINARRAY_VCAN_MODULES       extra kernel modules to load (e.g. "can-bcm can-gw")
  PINARRAY_VCAN_APPEND        extra kernel command line; PINARRAY_VCAN_QEMU_ARGS extra qemu options
  PINARRAY_VCAN_CACHE         cache directory (default tests/vcan/cache)
  PINARRAY_VCAN_ALLOW_SKIP=1  do not count GoogleTest skips as failures
  PINARRAY_VCAN_STRIP=0       copy test binaries with their debug info
  PINARRAY_VCAN_BZIMAGE=1     boot the compressed bzImage, not the extracted PVH vmlinux
Exit status 0 only if the summary `vcan: N passed, 0 failed` was printed and every listed test ran.
EOF
}

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
CACHE=${PINARRAY_VCAN_CACHE:-$HERE/cache}
VM_TIMEOUT=${PINARRAY_VCAN_TIMEOUT:-900}
TEST_TIMEOUT=${PINARRAY_VCAN_TEST_TIMEOUT:-300}
# One emulated CPU: on this 2-core machine a second vCPU made the run slower (46-49 s vs 38 s
# for the same tests) and cross-thread wake-ups ~100x later (docs/bench/vcan.md).
SMP=${PINARRAY_VCAN_SMP:-1}
MEM=${PINARRAY_VCAN_MEM:-1024}
# can, can-raw, can-dev, vcan for SocketCAN; sch_tbf for tests that shape vcan's transmit queue
# with tc to provoke ENOBUFS (vcan alone never fills one). Tests may ask for more through the
# CMake property PINARRAY_VCAN_MODULES (<build>/tests/vcan/vcan_modules.txt).
MODULES="can can-raw can-dev vcan sch_tbf ${PINARRAY_VCAN_MODULES:-}"
# Host programs copied into the VM as they are: can-utils, and the real version of every busybox
# applet that runs another program by name (Debian's static busybox prefers its own applets, so
# its `timeout 5 ip link …` or `setsid tc …` would run busybox's ip and tc).
HOST_TOOLS="candump cansend cangen canplayer canbusload cansniffer cansequence
  timeout env nice nohup chroot setsid taskset chrt ionice flock xargs find"
# Bump when the layout of the cached kernel or base initramfs changes.
KERNEL_FORMAT=2
BASE_FORMAT=3

mode=auto bench=0 shell_after=0 build=""
while [ $# -gt 0 ]; do
  case "$1" in
    --auto | --vm | --native) mode=${1#--} ;;
    --bench) bench=1 ;;
    --shell) shell_after=1 ;;
    -h | --help) usage; exit 0 ;;
    -*) echo "run.sh: unknown option $1" >&2; usage >&2; exit 2 ;;
    *) [ -z "$build" ] || { usage >&2; exit 2; }; build=$1 ;;
  esac
  shift
done
[ -n "$build" ] || { usage >&2; exit 2; }

die() {
  echo "vcan: error: $*" >&2
  exit 1
}
note() { echo "vcan: $*" >&2; }

BUILD=$(cd "$build" 2>/dev/null && pwd) || die "no build directory $build"
OUT=$BUILD/tests/vcan
LIST=$OUT/vcan_tests.txt
LOG=$OUT/last-run.log
[ -f "$LIST" ] || die "$LIST is missing: configure the build (cmake -S . -B $build); tests/vcan/CMakeLists.txt writes it"

# The declared test programs, each checked now rather than failing obscurely inside the VM.
mapfile -t TESTS < <(grep -v '^[[:space:]]*$' "$LIST" || true)
for t in "${TESTS[@]}"; do
  [ -x "$t" ] || die "$t is listed in $LIST but not built: cmake --build $build"
done
BENCHES=()
if [ "$bench" = 1 ] && [ -f "$OUT/vcan_benches.txt" ]; then
  mapfile -t BENCHES < <(grep -v '^[[:space:]]*$' "$OUT/vcan_benches.txt" || true)
  for b in "${BENCHES[@]}"; do [ -x "$b" ] || die "benchmark $b not built: cmake --build $build"; done
fi
DATA=()
[ -f "$OUT/vcan_data.txt" ] && mapfile -t DATA < <(grep -v '^[[:space:]]*$' "$OUT/vcan_data.txt" || true)
if [ -f "$OUT/vcan_modules.txt" ]; then MODULES="$MODULES $(tr '\n' ' ' <"$OUT/vcan_modules.txt")"; fi
MODULES=$(tr ' ' '\n' <<<"$MODULES" | awk 'NF && !seen[$0]++' | tr '\n' ' ')
DAEMON=$BUILD/daemon/pinarrayd

is_root() { [ "$(id -u)" = 0 ]; }

# The verdict on a run's output: every listed program (and the smoke check) reported, and the
# summary says 0 failed.
verdict() { # <console log>
  local summary ran want=$((${#TESTS[@]} + 1))
  summary=$(grep -E '^vcan: [0-9]+ passed, [0-9]+ failed$' "$1" | tail -n 1 || true)
  [ -n "$summary" ] || die "no summary line; log: $LOG"
  ran=$(grep -cE '^vcan: (PASS|FAIL) ' "$1" || true)
  [ "$ran" -eq "$want" ] || die "$want programs listed (smoke check included), $ran reported; log: $LOG"
  note "results in $LOG"
  grep -E '^vcan: (PASS|FAIL) ' "$1" >&2
  echo "$summary" >&2
  [[ $summary =~ \ 0\ failed$ ]]
}

# ---------------------------------------------------------------------------------------------
# Native: vcan0 and vcan1 here, made if missing (root), removed again if we made them.
CREATED=()
cleanup_native() {
  local i
  for i in "${CREATED[@]}"; do ip link del dev "$i" 2>/dev/null || true; done
}
native_ready() {
  local i
  command -v ip >/dev/null || return 1
  for i in vcan0 vcan1; do
    if ! ip link show dev "$i" >/dev/null 2>&1; then
      is_root || return 1
      modprobe vcan 2>/dev/null || true
      ip link add dev "$i" type vcan 2>/dev/null || return 1
      CREATED+=("$i")
    fi
    if is_root; then ip link set "$i" up || return 1; fi
  done
}

run_native() {
  trap cleanup_native EXIT
  local list=$OUT/native-tests.txt
  { echo "$HERE/smoke.sh"; printf '%s\n' "${TESTS[@]}"; } >"$list"
  note "running ${#TESTS[@]} test program(s) natively on vcan0/vcan1 (+ the smoke check)"
  local t0=$SECONDS
  {
    echo "vcan: native run $(date -u +%FT%TZ), kernel $(uname -r), build $BUILD, host load $(cut -d' ' -f1-3 /proc/loadavg)"
    PINARRAY_VCAN=native PINARRAY_BUILD_DIR=$BUILD PINARRAY_VCAN_IFACES="vcan0 vcan1" \
      GTEST_COLOR=no sh "$HERE/run-tests.sh" "$list" "$TEST_TIMEOUT" "$OUT/logs" || true
    for b in "${BENCHES[@]}"; do
      echo "vcan: BENCH $b"
      timeout -k 5 "$TEST_TIMEOUT" "$b" </dev/null || echo "vcan: BENCH FAILED $b"
    done
    echo "vcan: native run took $((SECONDS - t0)) s"
  } 2>&1 | tee "$LOG"
  verdict "$LOG"
}

# ---------------------------------------------------------------------------------------------
# The kernel: vmlinuz and the CAN modules (with their dependencies) of Debian's current
# linux-image-amd64, extracted once from the package into $CACHE/kernel/<package>/.
kernel_pkg() {
  if [ -n "${PINARRAY_VCAN_KERNEL_PKG:-}" ]; then
    echo "$PINARRAY_VCAN_KERNEL_PKG"
    return
  fi
  apt-cache depends linux-image-amd64 2>/dev/null |
    sed -n 's/^ *Depends: \(linux-image-[0-9][^ ]*\)$/\1/p' | head -n 1 || true
}

apt_download() { # <package> into the current directory
  if is_root; then
    apt-get download -q -o APT::Sandbox::User=root "$1"
  else
    apt-get download -q "$1"
  fi
}

ko_depends() { # the modules a .ko needs, from its .modinfo strings
  tr '\0' '\n' <"$1" | sed -n 's/^depends=//p' | tr ',' ' '
}

# An uncompressed vmlinux with a PVH entry note (Xen's PHYS32_ENTRY, in Debian's kernel) boots
# straight into the kernel: no guest-side decompression of the bzImage, seconds under TCG.
extract_vmlinux() { # <bzImage> <out>
  command -v readelf >/dev/null || return 1
  local spec hex tool pattern off
  for spec in 'fd377a585a00:xz -dc --single-stream' '1f8b08:gzip -dc' '28b52ffd:zstd -qdc'; do
    hex=${spec%%:*}
    tool=${spec#*:}
    pattern=$(sed 's/../\\x&/g' <<<"$hex")
    for off in $(LC_ALL=C grep -obUaP "$pattern" "$1" 2>/dev/null | cut -d: -f1 | head -n 5); do
      # shellcheck disable=SC2086 # $tool is a command with options
      tail -c +$((off + 1)) "$1" | $tool >"$2.tmp" 2>/dev/null || true # trailing data: rc != 0
      if [ "$(head -c 4 "$2.tmp" | od -An -tx1 | tr -d ' \n')" = 7f454c46 ] &&
        readelf -n "$2.tmp" 2>/dev/null | grep -qE 'Xen.*(0x00000012|PHYS32_ENTRY)'; then
        mv "$2.tmp" "$2"
        return 0
      fi
    done
  done
  rm -f "$2.tmp"
  return 1
}

fetch_deb() { # <package>: its .deb in $CACHE/deb (downloaded once)
  local pkg=$1 deb
  mkdir -p "$CACHE/deb"
  deb=$(ls "$CACHE/deb/${pkg}"_*.deb 2>/dev/null | tail -n 1 || true)
  if [ -z "$deb" ]; then
    command -v apt-get >/dev/null || die "no apt-get to fetch $pkg; put its .deb in $CACHE/deb/"
    note "fetching $pkg with apt-get download (once; cached in $CACHE/deb)"
    if ! (cd "$CACHE/deb" && apt_download "$pkg") >"$CACHE/deb/apt.log" 2>&1; then
      if is_root && apt-get update -q >>"$CACHE/deb/apt.log" 2>&1 &&
        (cd "$CACHE/deb" && apt_download "$pkg") >>"$CACHE/deb/apt.log" 2>&1; then
        :
      else
        cat "$CACHE/deb/apt.log" >&2
        die "apt-get download $pkg failed (log above)"
      fi
    fi
    deb=$(ls "$CACHE/deb/${pkg}"_*.deb 2>/dev/null | tail -n 1 || true)
    [ -n "$deb" ] || die "apt-get download $pkg left no .deb in $CACHE/deb"
    # Keep one kernel package: an older ABI's .deb is no longer needed.
    find "$CACHE/deb" -name 'linux-image-*.deb' ! -name "${pkg}_*" -delete
  fi
  echo "$deb"
}

# $KDIR (one folder per kernel package) only grows: vmlinuz, vmlinux, the package's file list
# and each module once extracted, so runs that load different modules share it.
ensure_kernel() {
  local pkg
  pkg=$(kernel_pkg)
  if [ -z "$pkg" ]; then
    if [ -f "$CACHE/kernel/current/vmlinuz" ]; then
      pkg=$(basename "$(readlink -f "$CACHE/kernel/current")")
      note "apt cannot resolve linux-image-amd64 (no package lists); using the cached $pkg"
    else
      command -v apt-get >/dev/null || die "no apt-get: set PINARRAY_VCAN_KERNEL_PKG and put its .deb in $CACHE/deb/"
      is_root || die "apt has no package lists and only root can run apt-get update; run it, or use --native"
      note "apt-get update (the package lists are empty)"
      apt-get update -q >/dev/null || die "apt-get update failed"
      pkg=$(kernel_pkg)
      [ -n "$pkg" ] || die "apt-cache depends linux-image-amd64 names no kernel package"
    fi
  fi
  KDIR=$CACHE/kernel/$pkg
  DEB=""
  if [ "$(cat "$KDIR/format" 2>/dev/null)" != "$KERNEL_FORMAT" ]; then
    DEB=$(fetch_deb "$pkg") || exit 1
    note "extracting the kernel from $(basename "$DEB")"
    local tmp=$CACHE/kernel/.extract.$$ vmlinuz
    rm -rf "$tmp" "$KDIR"
    mkdir -p "$tmp/x" "$tmp/modules"
    dpkg-deb -c "$DEB" | awk '{print $NF}' >"$tmp/contents"
    vmlinuz=$(grep -m1 '^\./boot/vmlinuz-' "$tmp/contents") || die "$DEB has no /boot/vmlinuz-*"
    echo "${vmlinuz#./boot/vmlinuz-}" >"$tmp/kver"
    # The wanted modules come out in the same pass (each pass decompresses the whole package).
    local -a paths=()
    local n path
    for n in $MODULES; do
      path=$(ko_path "$n" "$tmp/contents") && paths+=("$path")
    done
    dpkg-deb --fsys-tarfile "$DEB" | tar -x -C "$tmp/x" "$vmlinuz" "${paths[@]}" ||
      die "extracting $vmlinuz ${paths[*]}"
    mv "$tmp/x/$vmlinuz" "$tmp/vmlinuz"
    for path in "${paths[@]}"; do install_ko "$tmp/x/$path" "$tmp/modules"; done
    rm -rf "$tmp/x"
    extract_vmlinux "$tmp/vmlinuz" "$tmp/vmlinux" || note "no PVH vmlinux in $vmlinuz; booting the bzImage"
    echo "$KERNEL_FORMAT" >"$tmp/format"
    mv "$tmp" "$KDIR"
  fi
  ln -sfn "$pkg" "$CACHE/kernel/current"
  fetch_modules
  # The insmod order: dependencies first (depth first over .modinfo's depends=).
  declare -A seen=()
  MODULE_ORDER=()
  local m
  for m in $MODULES; do order_module "$m"; done
}

ko_path() { # <module name> <package file list>: the module's path in the package
  local alt
  alt=$(tr '_-' '-_' <<<"$1")
  grep -m1 -E "/kernel/.*/($1|$alt)\.ko(\.xz|\.zst|\.gz)?$" "$2"
}

install_ko() { # <extracted .ko[.xz|.zst|.gz]> <modules folder>: uncompressed, under its name
  local f
  f=$(basename "$1")
  f=$2/${f%.ko*}.ko
  case "$1" in
    *.xz) xz -dc "$1" >"$f.tmp" ;;
    *.zst) zstd -qdc "$1" >"$f.tmp" ;;
    *.gz) gzip -dc "$1" >"$f.tmp" ;;
    *) cp "$1" "$f.tmp" ;;
  esac
  mv "$f.tmp" "$f"
}

cached_ko() { # <module name>: its cached file (can-raw and can_raw name the same module)
  local d
  for d in "$1" "$(tr '_-' '-_' <<<"$1")"; do
    [ -f "$KDIR/modules/$d.ko" ] && echo "$KDIR/modules/$d.ko" && return 0
  done
  return 1
}

# Every module of the closure of $MODULES into $KDIR/modules: one more pass over the package per
# dependency level with something missing (none usually: the first extraction took $MODULES,
# and their dependencies are among them).
fetch_modules() {
  local -a level=($MODULES) next paths
  local -A visited=()
  local n f path tmp
  while [ ${#level[@]} -gt 0 ]; do
    paths=()
    for n in "${level[@]}"; do
      cached_ko "$n" >/dev/null && continue
      path=$(ko_path "$n" "$KDIR/contents") || die "module $n is not in the kernel package $(basename "$KDIR")"
      paths+=("$path")
    done
    if [ ${#paths[@]} -gt 0 ]; then
      [ -n "$DEB" ] || DEB=$(fetch_deb "$(basename "$KDIR")") || exit 1
      tmp=$KDIR/.extract.$$
      mkdir -p "$tmp"
      dpkg-deb --fsys-tarfile "$DEB" | tar -x -C "$tmp" "${paths[@]}" || die "extracting ${paths[*]}"
      for path in "${paths[@]}"; do install_ko "$tmp/$path" "$KDIR/modules"; done
      rm -rf "$tmp"
    fi
    next=()
    for n in "${level[@]}"; do
      [ -z "${visited[$n]:-}" ] || continue
      visited[$n]=1
      f=$(cached_ko "$n") || die "module $n missing after extraction"
      next+=($(ko_depends "$f"))
    done
    level=("${next[@]}")
  done
}

order_module() { # <name>: dependencies first; uses ensure_kernel's seen and MODULE_ORDER
  local name=$1 alt file d
  alt=$(tr '_-' '-_' <<<"$name")
  [ -n "${seen[$name]:-}" ] || [ -n "${seen[$alt]:-}" ] && return
  seen[$name]=1
  file=$(cached_ko "$name") || die "module $name is not cached"
  for d in $(ko_depends "$file"); do order_module "$d"; done
  MODULE_ORDER+=("$(basename "$file")")
}

# ---------------------------------------------------------------------------------------------
# The initramfs: a cached base (busybox, iproute2, can-utils, libraries, modules) and a piece
# rebuilt every run (init, scripts, test binaries). The kernel unpacks concatenated archives in
# order, so the second simply adds to the first.

# Merged /usr as on Debian 12: ldd's /lib/... and /usr/lib/... paths land in the same place.
make_root() { # <dir>
  mkdir -p "$1"/usr/bin "$1"/usr/sbin "$1"/usr/lib "$1"/usr/lib64
  ln -sfn usr/bin "$1/bin"
  ln -sfn usr/sbin "$1/sbin"
  ln -sfn usr/lib "$1/lib"
  ln -sfn usr/lib64 "$1/lib64"
}

# Copy a file to the same absolute path under <root>, through the root's symlinks.
put() { # <root> <source> [<dest-path>]
  local dest=$1${3:-$2}
  mkdir -p "$(dirname "$dest")"
  cp -L "$2" "$dest"
}

libs_of() { # shared libraries and loader of an ELF program (none for a static one)
  local out
  out=$(LC_ALL=C ldd "$1" 2>&1) || {
    case "$out" in *"not a dynamic executable"* | *"statically linked"*) return 0 ;; esac
    die "ldd $1: $out"
  }
  if grep -q 'not found' <<<"$out"; then die "ldd $1: $(grep 'not found' <<<"$out")"; fi
  sed -n -e 's/^.*=> \(\/[^ ]*\) (0x.*$/\1/p' -e 's/^[[:space:]]*\(\/[^ ]*\) (0x.*$/\1/p' <<<"$out"
}

archive() { # <root> <out.cpio.gz>: newc, owned by root, parents before children
  (cd "$1" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc -R 0:0 --quiet) |
    gzip -1 >"$2.tmp"
  mv "$2.tmp" "$2"
}

need_tool() { # <name> <package>
  command -v "$1" >/dev/null || die "$1 not found: apt-get install $2"
}

ensure_base() {
  need_tool busybox busybox-static
  need_tool candump can-utils
  need_tool cansend can-utils
  need_tool cangen can-utils
  need_tool cpio cpio
  need_tool dash dash
  local ip tc busybox dash
  dash=$(readlink -f "$(command -v dash)")
  busybox=$(readlink -f "$(command -v busybox)")
  ip=$(readlink -f "$(PATH=/usr/sbin:/sbin:/usr/bin:/bin command -v ip)") ||
    die "ip not found: apt-get install iproute2"
  "$ip" -V 2>&1 | grep -q iproute2 || die "$ip is not iproute2's ip (busybox ip cannot add a vcan link)"
  tc=$(readlink -f "$(PATH=/usr/sbin:/sbin:/usr/bin:/bin command -v tc 2>/dev/null)" 2>/dev/null || true)
  local -a tools=("$busybox" "$dash" "$ip")
  [ -n "$tc" ] && tools+=("$tc")
  local t
  for t in $HOST_TOOLS; do
    command -v "$t" >/dev/null && tools+=("$(readlink -f "$(command -v "$t")")")
  done
  local -a libs=()
  local found
  for t in "${tools[@]}"; do
    found=$(libs_of "$t") || exit 1
    libs+=($found)
  done
  mapfile -t libs < <(printf '%s\n' "${libs[@]}" | sort -u)

  local key
  key=$( {
    echo "format $BASE_FORMAT $(cat "$KDIR/kver")"
    (cd "$KDIR/modules" && md5sum "${MODULE_ORDER[@]}")
    for t in "${tools[@]}" "${libs[@]}"; do stat -L -c '%n %s %Y' "$t"; done
  } | sha256sum | cut -c1-16)
  BASE=$CACHE/initramfs/base-$key.cpio.gz
  BASE_FILES=$CACHE/initramfs/base-$key.files
  [ -f "$BASE" ] && [ -f "$BASE_FILES" ] && return

  note "building the base initramfs (busybox, iproute2, can-utils, modules; cached)"
  mkdir -p "$CACHE/initramfs"
  local root=$CACHE/initramfs/.root.$$
  rm -rf "$root"
  make_root "$root"
  mkdir -p "$root"/{dev,proc,sys,tmp,run,root,etc,vcan,usr/lib/modules/vcan}
  put "$root" "$busybox" /usr/bin/busybox
  # /bin/sh is dash, as on Debian: Debian's static busybox sh runs its own applets before PATH,
  # so a test's `system("ip link set vcan0 down")` would get busybox ip, not iproute2's.
  put "$root" "$dash" /usr/bin/dash
  ln -s dash "$root/usr/bin/sh"
  put "$root" "$ip" /usr/sbin/ip
  [ -n "$tc" ] && put "$root" "$tc" /usr/sbin/tc
  for t in $HOST_TOOLS; do
    command -v "$t" >/dev/null && put "$root" "$(command -v "$t")"
  done
  # busybox applets where no real tool sits (never over ip, tc or the tools above).
  local a
  for a in $("$busybox" --list-full); do
    case "$a" in */*) a=/usr/${a#usr/} ;; *) continue ;; esac # not linuxrc
    [ -e "$root$a" ] || [ -L "$root$a" ] || ln -s /usr/bin/busybox "$root$a"
  done
  for t in "${libs[@]}"; do put "$root" "$t"; done
  local m
  : >"$root/vcan/modules"
  for m in "${MODULE_ORDER[@]}"; do
    cp "$KDIR/modules/$m" "$root/usr/lib/modules/vcan/$m"
    echo "/usr/lib/modules/vcan/$m" >>"$root/vcan/modules"
  done
  printf 'root:x:0:0:root:/root:/bin/sh\nnobody:x:65534:65534:nobody:/nonexistent:/bin/false\n' >"$root/etc/passwd"
  printf 'root:x:0:\nnogroup:x:65534:\n' >"$root/etc/group"
  printf '127.0.0.1 localhost vcan-vm\n::1 localhost\n' >"$root/etc/hosts"
  printf 'passwd: files\ngroup: files\nhosts: files\n' >"$root/etc/nsswitch.conf"
  archive "$root" "$BASE"
  printf '%s\n' "${libs[@]}" >"$BASE_FILES"
  rm -rf "$root"
  find "$CACHE/initramfs" -maxdepth 1 -name 'base-*' ! -name "base-$key.*" -delete
}

strip_copy() { # <root> <program>: the program at its own path, without debug info
  local dest=$1$2
  mkdir -p "$(dirname "$dest")"
  if [ "${PINARRAY_VCAN_STRIP:-1}" = 1 ] && objcopy --strip-debug "$2" "$dest" 2>/dev/null; then
    chmod --reference="$2" "$dest"
  else
    cp -L "$2" "$dest"
  fi
}

build_initramfs() {
  local root=$OUT/vm-root
  rm -rf "$root"
  make_root "$root"
  mkdir -p "$root/vcan"
  cp "$HERE/init.sh" "$root/init"
  cp "$HERE/run-tests.sh" "$HERE/smoke.sh" "$root/vcan/"
  chmod 755 "$root/init" "$root/vcan/run-tests.sh" "$root/vcan/smoke.sh"
  { echo /vcan/smoke.sh; printf '%s\n' "${TESTS[@]}"; } >"$root/vcan/tests.txt"
  printf '%s\n' "${BENCHES[@]}" >"$root/vcan/benches.txt"
  cat >"$root/vcan/config" <<EOF
BUILD_DIR='$BUILD'
TEST_TIMEOUT='$TEST_TIMEOUT'
BENCH='$bench'
SHELL_AFTER='$shell_after'
EOF
  local -a progs=("${TESTS[@]}" "${BENCHES[@]}")
  [ -x "$DAEMON" ] && progs+=("$DAEMON")
  declare -A have=()
  local f
  while read -r f; do have[$f]=1; done <"$BASE_FILES"
  for f in "${progs[@]}"; do
    strip_copy "$root" "$f"
    local lib found
    found=$(libs_of "$f") || exit 1
    for lib in $found; do
      [ -z "${have[$lib]:-}" ] || continue
      have[$lib]=1
      put "$root" "$lib"
    done
  done
  for f in "${DATA[@]}"; do
    [ -e "$f" ] || die "$f (listed in vcan_data.txt) does not exist"
    mkdir -p "$root$(dirname "$f")"
    cp -a "$f" "$root$f"
  done
  archive "$root" "$OUT/tests.cpio.gz"
  cat "$BASE" "$OUT/tests.cpio.gz" >"$OUT/initramfs.cpio.gz"
  rm -rf "$root"
}

run_vm() {
  need_tool qemu-system-x86_64 qemu-system-x86
  need_tool dpkg-deb dpkg
  local t_prep=$SECONDS
  # Other developers run this at the same time: one run per build folder, and the shared cache
  # is filled under a lock (everything in it is written to a temporary name, then renamed).
  mkdir -p "$CACHE"
  exec 9>"$CACHE/.lock"
  flock -n 9 || { note "another run is preparing $CACHE; waiting"; flock 9; }
  ensure_kernel
  ensure_base
  build_initramfs
  flock -u 9
  local size
  size=$(du -m "$OUT/initramfs.cpio.gz" | cut -f1)
  note "VM: kernel $(cat "$KDIR/kver"), initramfs ${size} MB, ${#TESTS[@]} test program(s) + smoke check, prepared in $((SECONDS - t_prep)) s"

  # TCG: /dev/kvm exists on the CI machine but a KVM boot hung there. No NIC: loopback only.
  # cryptomgr.notests, initcall_blacklist=crypto_kdf108_init: the crypto self-tests are the
  # slowest part of an emulated boot (~2 s) and nothing here uses kernel crypto.
  local kernel=$KDIR/vmlinux
  [ -f "$kernel" ] && [ "${PINARRAY_VCAN_BZIMAGE:-0}" != 1 ] || kernel=$KDIR/vmlinuz
  local -a qemu=(qemu-system-x86_64 -accel tcg -m "$MEM" -smp "$SMP" -nographic -no-reboot
    -nic none -kernel "$kernel" -initrd "$OUT/initramfs.cpio.gz"
    -append "console=ttyS0 panic=-1 quiet loglevel=3 cryptomgr.notests initcall_blacklist=crypto_kdf108_init ${PINARRAY_VCAN_APPEND:-}")
  # shellcheck disable=SC2206 # extra qemu options, split on spaces on purpose
  qemu+=(${PINARRAY_VCAN_QEMU_ARGS:-})
  if [ "$shell_after" = 1 ]; then
    exec "${qemu[@]}"
  fi

  local console=$OUT/console.log fifo=$OUT/console.fifo t0 line rc=0
  : >"$console"
  rm -f "$fifo"
  mkfifo "$fifo"
  t0=$(date +%s%N)
  local load0
  load0=$(cut -d' ' -f1-3 /proc/loadavg) # other jobs on the machine slow the emulated guest
  # --foreground: qemu stays in our process group, so stopping this script's group stops it; the
  # trap covers a kill of this script alone.
  timeout --foreground -k 10 "$VM_TIMEOUT" "${qemu[@]}" </dev/null >"$fifo" 2>"$OUT/qemu.stderr" &
  VM_PID=$!
  trap 'kill "$VM_PID" 2>/dev/null || true; rm -f "$OUT/console.fifo"' EXIT
  trap 'exit 130' INT TERM
  while IFS= read -r line; do
    line=${line%$'\r'}
    printf '%s\n' "$line"
    printf '%s\n' "$line" >>"$console"
    if [[ $line =~ vcan:\ init\ at ]]; then # after the BIOS's escape codes, on the same line
      echo "vcan: host: init started $((($(date +%s%N) - t0) / 1000000)) ms after qemu" >>"$console"
    elif [[ $line =~ ^vcan:\ [0-9]+\ passed,\ [0-9]+\ failed$ ]]; then
      echo "vcan: boot-to-summary $((($(date +%s%N) - t0) / 1000000)) ms (host wall clock)" >>"$console"
    fi
  done <"$fifo"
  wait "$VM_PID" || rc=$?
  rm -f "$fifo"
  local wall_ms=$((($(date +%s%N) - t0) / 1000000))

  {
    echo "vcan: VM run $(date -u +%FT%TZ), kernel $(cat "$KDIR/kver") under qemu TCG -smp $SMP -m $MEM, build $BUILD"
    echo "vcan: host load at start $load0, at end $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) cpus)"
    cat "$console"
    echo "vcan: qemu exited with $rc after $wall_ms ms"
  } >"$LOG"

  grep -E '^vcan: (host: init|boot-to-summary)' "$console" >&2 || true
  if [ "$rc" = 124 ] || [ "$rc" = 137 ]; then # timeout's own statuses
    [ -s "$OUT/qemu.stderr" ] && cat "$OUT/qemu.stderr" >&2
    die "the VM timed out after ${VM_TIMEOUT} s (PINARRAY_VCAN_TIMEOUT) $(grep '^vcan: RUN ' "$console" | tail -n 1 | sed 's/^vcan: RUN /while running /'); log: $LOG"
  fi
  if ! grep -qE '^vcan: [0-9]+ passed, [0-9]+ failed$' "$console"; then
    [ -s "$OUT/qemu.stderr" ] && cat "$OUT/qemu.stderr" >&2
    die "no summary line from the VM (qemu exit $rc): init or the kernel failed; log: $LOG"
  fi
  verdict "$console"
}

exec 8>"$OUT/.run.lock"
flock -n 8 || { note "another run uses $OUT; waiting for it"; flock 8; }
case "$mode" in
  native)
    native_ready || { cleanup_native; die "no vcan here (need vcan0/vcan1, or root and the vcan module); use --vm"; }
    run_native
    ;;
  auto)
    if native_ready; then run_native; else cleanup_native; CREATED=(); run_vm; fi
    ;;
  vm) run_vm ;;
esac
