#!/usr/bin/env sh
# Cross toolchains for the export tests (tests/test_export.py):
# clang, arm-none-eabi-gcc + newlib (Cortex-M7 build), aarch64-linux-gnu-gcc +
# qemu-aarch64 (run the aarch64 build); and Python's C headers. Installed with apt-get on Debian when
# run as root; anywhere else (no apt-get, not root) this prints what is missing
# and exits 0: the tests that need a missing tool skip and say why.
# QUADMPC_REQUIRE_TOOLCHAINS=1 (set by .ci/run) turns a failed install on a
# machine that has apt-get and root into an error.
set -u
PKGS="clang gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user"
TOOLS="clang arm-none-eabi-gcc arm-none-eabi-size aarch64-linux-gnu-gcc qemu-aarch64"

missing=""
for tool in $TOOLS; do
    command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
done
# Python's C headers, for the compiled step entry (quadmpc/engine/pystep.py; tests/test_pystep.py):
# python3-dev when python3 is Debian's.
pyinc=$(python3 -c 'import sysconfig; print(sysconfig.get_paths()["include"])' 2>/dev/null)
if [ ! -f "$pyinc/Python.h" ]; then
    missing="$missing Python.h"
    PKGS="$PKGS python3-dev"
fi
# newlib: the Cortex-M7 link needs its nosys specs.
if command -v arm-none-eabi-gcc >/dev/null 2>&1; then
    specs=$(arm-none-eabi-gcc -print-file-name=nosys.specs 2>/dev/null)
    [ -f "$specs" ] || missing="$missing newlib"
fi
if [ -z "$missing" ]; then
    echo "toolchains: all present ($TOOLS)"
    exit 0
fi
echo "toolchains: missing:$missing"
if ! command -v apt-get >/dev/null 2>&1; then
    echo "toolchains: no apt-get on this machine; install the equivalents of: $PKGS (the export tests that need them skip)"
    exit 0
fi
if [ "$(id -u)" != "0" ]; then
    echo "toolchains: not root; run as root: apt-get install -y $PKGS (the export tests that need them skip)"
    exit 0
fi
echo "toolchains: apt-get install $PKGS"
if DEBIAN_FRONTEND=noninteractive apt-get update -q >/dev/null \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $PKGS >/dev/null; then
    echo "toolchains: installed"
    exit 0
fi
echo "toolchains: apt-get install failed (the export tests that need the missing tools skip)"
if [ "${QUADMPC_REQUIRE_TOOLCHAINS:-0}" = "1" ]; then
    exit 1
fi
exit 0
