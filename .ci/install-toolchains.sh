#!/usr/bin/env sh
# Cross toolchains for the export tests (tests/test_export.py, tests/test_embed.py):
# clang, arm-none-eabi-gcc + newlib (Cortex-M7 build), aarch64-linux-gnu-gcc +
# qemu-aarch64 (run the aarch64 build); and Python's C headers (tests/test_pystep.py).
# Installed with apt-get on Debian/Ubuntu when run as root (apt-get update, then
# the packages in PKGS below).
#
# Without QUADMPC_REQUIRE_TOOLCHAINS=1 (a local `make test`), a machine where they
# cannot be installed (no apt-get, not root, a failed install) gets a message of what
# is missing and exit 0: the tests that need a missing tool skip and say why.
# With QUADMPC_REQUIRE_TOOLCHAINS=1 (exported by .ci/run for its whole run), every
# one of those cases exits 1, and so does a tool still missing after the install:
# a CI run must not pass with the export and cross tests skipped.
set -u
PKGS="clang gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user"
TOOLS="clang arm-none-eabi-gcc arm-none-eabi-size aarch64-linux-gnu-gcc qemu-aarch64"
required="${QUADMPC_REQUIRE_TOOLCHAINS:-0}"

# Sets $missing to what is not installed (empty when everything is); adds python3-dev to PKGS
# when Python's headers are what is missing.
find_missing() {
    missing=""
    for tool in $TOOLS; do
        command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
    done
    # Python's C headers, for the compiled step entry (quadmpc/engine/pystep.py):
    # python3-dev when python3 is Debian's.
    pyinc=$(python3 -c 'import sysconfig; print(sysconfig.get_paths()["include"])' 2>/dev/null)
    if [ ! -f "$pyinc/Python.h" ]; then
        missing="$missing Python.h"
        case " $PKGS " in *" python3-dev "*) ;; *) PKGS="$PKGS python3-dev" ;; esac
    fi
    # newlib: the Cortex-M7 link needs its nosys specs.
    if command -v arm-none-eabi-gcc >/dev/null 2>&1; then
        specs=$(arm-none-eabi-gcc -print-file-name=nosys.specs 2>/dev/null)
        [ -f "$specs" ] || missing="$missing newlib"
    fi
}

# Prints why the toolchains are not there; exits 1 when they are required, else 0.
give_up() {
    if [ "$required" = "1" ]; then
        echo "toolchains: $1; QUADMPC_REQUIRE_TOOLCHAINS=1, so this is an error (missing:$missing)" >&2
        exit 1
    fi
    echo "toolchains: $1 (the export tests that need them skip)"
    exit 0
}

find_missing
if [ -z "$missing" ]; then
    echo "toolchains: all present ($TOOLS)"
    exit 0
fi
echo "toolchains: missing:$missing"
if ! command -v apt-get >/dev/null 2>&1; then
    give_up "no apt-get on this machine; install the equivalents of: $PKGS"
fi
if [ "$(id -u)" != "0" ]; then
    give_up "not root; run as root: apt-get install -y $PKGS"
fi
echo "toolchains: apt-get update; apt-get install $PKGS"
if ! { DEBIAN_FRONTEND=noninteractive apt-get update -q >/dev/null \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $PKGS >/dev/null; }; then
    give_up "apt-get install failed"
fi
# A package can install and still not provide a tool under the name looked for (e.g. a renamed binary).
find_missing
if [ -n "$missing" ]; then
    give_up "installed $PKGS, but still missing:$missing"
fi
echo "toolchains: installed"
exit 0
