#!/usr/bin/env bash
# Installs what Bellows' tests and demo need on a fresh Debian machine:
#  - apt: qemu (the real-SocketCAN VM test), busybox-static and cpio (its initramfs),
#    can-utils (cangen/candump inside the VM), iproute2 (`ip link add ... type vcan`),
#    binutils (strip, for the binary copied into the VM), e2fsprogs (the power-cut
#    test's ext4 disk image), chromium (the report is
#    opened in a real headless browser), libfuse2 (a slow FUSE disk for the throttled
#    writer test);
#  - a Debian kernel package with the CAN modules, unpacked under .cache/vm/;
#  - a Python venv in .venv with the official MCAP reader, python-can, cantools and
#    pyarrow, numpy and scipy (tests/interop/requirements.txt; scipy for bench/), can-j1939, the
#    independent peers the interop tests compare against, asammdf (MDF4), rpc3-file and
#    rpc-reader (RPC III), rainflow, fatpack and FLife (fatigue), sdypy-FRF and
#    sdypy-EMA (frequency response, modes), and fusepy
#    (the slow disk); and for the Python package's tests (python/tests/requirements.txt)
#    pytest, polars, Ray and mypy;
#  - npm packages in tests/interop/js: Foxglove's own MCAP reader and protobuf decoder.
# Safe to re-run: each step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"

need_apt=()
for pair in qemu-system-x86_64:qemu-system-x86 busybox:busybox-static cpio:cpio cangen:can-utils ip:iproute2 strip:binutils mke2fs:e2fsprogs python3:python3 chromium:chromium; do
  command -v "${pair%%:*}" >/dev/null 2>&1 || need_apt+=("${pair#*:}")
done
ldconfig -p | grep -q 'libfuse\.so\.2' || need_apt+=(libfuse2)
python3 -c 'import venv, ensurepip' 2>/dev/null || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: apt-get install ${need_apt[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

# The kernel for the VM test: exactly the package linux-image-amd64 depends on (a
# wildcard would fetch every version).
mkdir -p .cache/vm
if ! ls .cache/vm/kernel/boot/vmlinuz-* >/dev/null 2>&1; then
  [ -n "$(apt-cache depends linux-image-amd64 2>/dev/null)" ] || $SUDO apt-get update -qq
  pkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
  [ -n "$pkg" ] || { echo "setup: cannot find the kernel package linux-image-amd64 depends on" >&2; exit 1; }
  echo "setup: fetching $pkg"
  (cd .cache/vm && rm -f linux-image-*.deb && apt-get download "$pkg" >/dev/null && dpkg -x linux-image-*.deb kernel && rm -f linux-image-*.deb)
fi

if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c 'import mcap, mcap_protobuf, can, cantools, j1939, pyarrow, numpy, scipy, fuse, asammdf, rpc3, rpc_reader, rainflow, fatpack, FLife, pyFRF, sdypy.FRF, sdypy.EMA, pytest, polars, ray, mypy' 2>/dev/null; then
  echo "setup: python venv with mcap, mcap-protobuf-support, python-can, cantools, can-j1939, asammdf, rpc3-file, rpc-reader, rainflow, fatpack, FLife; pytest, polars, ray, mypy"
  python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check -r tests/interop/requirements.txt -r python/tests/requirements.txt
fi
# Foxglove's reader stack for the interop test of tests/foxglove_reader.rs: @mcap/core,
# its wasm zstd and protobufjs; and its live client for tests/live.rs:
# @foxglove/ws-protocol's FoxgloveClient over the ws package. Pinned by
# tests/interop/js/package-lock.json.
if [ ! -d tests/interop/js/node_modules/@mcap/core ] || [ ! -d tests/interop/js/node_modules/@foxglove/ws-protocol ] \
  || [ ! -d tests/interop/js/node_modules/ws ]; then
  command -v npm >/dev/null 2>&1 || { echo "setup: npm is missing (apt-get install nodejs npm)" >&2; exit 1; }
  echo "setup: npm ci in tests/interop/js (@mcap/core, protobufjs, @foxglove/ws-protocol, ws)"
  (cd tests/interop/js && npm ci --no-audit --no-fund --silent)
fi
echo "setup: done"
