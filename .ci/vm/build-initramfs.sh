#!/bin/bash
# build-initramfs.sh KMODDIR OUT.cpio TESTBIN...: busybox, the CAN modules, the test
# binaries, the host's candump (can-utils: the reference for our candump writer), the
# host libraries they link, and our /init.
set -euo pipefail
KMOD=$1; OUT=$2; shift 2
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(mktemp -d); trap 'rm -rf "$ROOT"' EXIT
mkdir -p "$ROOT"/{bin,dev,proc,sys,tmp,tests,lib/modules}
cp /bin/busybox "$ROOT/bin/busybox"
for m in drivers/net/can/dev/can-dev drivers/net/can/vcan net/can/can net/can/can-raw; do
  f="$KMOD/kernel/$m.ko"; [ -f "$f" ] || f=$(ls "$f".* | head -1)
  dst="$ROOT/lib/modules/$(basename "$m").ko"
  case "$f" in *.xz) xz -dc "$f" >"$dst";; *.zst) zstd -dcq "$f" >"$dst";; *) cp "$f" "$dst";; esac
done
libs() {
  for lib in $(ldd "$1" 2>/dev/null | grep -oE '/[^ ]+'); do
    mkdir -p "$ROOT$(dirname "$lib")"; cp -L "$lib" "$ROOT$lib"
  done
}
for b in "$@"; do
  cp "$b" "$ROOT/tests/"
  strip --strip-debug "$ROOT/tests/$(basename "$b")" 2>/dev/null || true
  libs "$b"
done
# candump is dynamically linked (libc only): it goes in with its libraries.
c=$(command -v candump) || { echo "build-initramfs: no candump on the host (apt-get install can-utils)"; exit 1; }
cp "$c" "$ROOT/bin/candump"; libs "$c"
install -m 755 "$HERE/init" "$ROOT/init"
(cd "$ROOT" && find . -print0 | cpio --null -o -H newc --quiet) >"$OUT"
