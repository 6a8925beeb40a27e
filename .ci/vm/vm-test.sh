#!/bin/bash
# vm-test.sh CRATE_DIR [cargo test args]: builds the crate's test binaries on the host and
# runs them (their ignored tests included) inside a throwaway qemu VM with Linux CAN.
# Needs: qemu-system-x86, busybox-static, cpio, jq (installed by .ci/run) and can-utils
# (its candump goes into the VM; installed here if missing, after .ci/run's apt update).
set -euo pipefail
if ! command -v candump >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends can-utils >/dev/null
fi
HERE=$(cd "$(dirname "$0")" && pwd)
CRATE=$1; shift
W=${VM_WORK:-$HERE/../../target/vmwork}; mkdir -p "$W"
KVER=${KVER:-$(apt-cache depends linux-image-amd64 | sed -n 's/.*Depends: linux-image-\(.*\)$/\1/p' | head -1)}
[ -n "$KVER" ] || { echo "vm-test: cannot resolve the kernel package (apt-get update first)"; exit 1; }
if [ ! -f "$W/vmlinux-$KVER" ]; then
  (
    cd "$W"
    apt-get -o APT::Sandbox::User=root download "linux-image-$KVER"
    mkdir -p "kernel-$KVER"
    dpkg-deb --fsys-tarfile linux-image-"$KVER"_*.deb | tar -x -C "kernel-$KVER" --wildcards \
      './boot/vmlinuz-*' './lib/modules/*/kernel/net/can/*' './lib/modules/*/kernel/drivers/net/can/vcan.ko' \
      './lib/modules/*/kernel/drivers/net/can/dev/*'
    rm -f linux-image-"$KVER"_*.deb
    # bzImage → ELF vmlinux: qemu boots it through PVH, skipping the decompressor.
    python3 - "kernel-$KVER/boot/vmlinuz-$KVER" "vmlinux-$KVER" <<'PY'
import lzma, sys
d = open(sys.argv[1], 'rb').read()
off = d.find(b'\xfd7zXZ\x00')
elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(d[off:])
assert elf[:4] == b'\x7fELF'
open(sys.argv[2], 'wb').write(elf)
PY
  )
fi
(cd "$CRATE" && cargo test --no-run --message-format=json-render-diagnostics "$@") >"$W/artifacts.json"
mapfile -t TESTS < <(jq -r 'select(.reason=="compiler-artifact" and .profile.test and .executable != null) | .executable' "$W/artifacts.json")
[ ${#TESTS[@]} -gt 0 ] || { echo "vm-test: no test binaries built"; exit 1; }
"$HERE/build-initramfs.sh" "$W/kernel-$KVER/lib/modules/$KVER" "$W/initramfs.cpio" "${TESTS[@]}"
start=$(date +%s)
"$HERE/run-vm.sh" "$W/vmlinux-$KVER" "$W/initramfs.cpio"
echo "vm-test: the VM ran $(($(date +%s) - start)) s"
