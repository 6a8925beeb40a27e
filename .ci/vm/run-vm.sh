#!/bin/bash
# run-vm.sh KERNEL INITRD: boots the test VM under TCG (KVM here is a nested PVM that
# aborts or crawls); passes only on qemu exit 33 and the VMTEST_RC=0 line. The whole
# grid (1062 FPUs, a socket each, 15 vcan buses) runs in it: its test process peaks at
# 30 MB and 512 MiB were enough; 1 GiB leaves room. The VM runs 62-79 s; 300 s is room
# enough (the 32 s move is wall-clock time, the rest slows with the machine's load).
set -uo pipefail
K=$1; I=$2; shift 2
LOG=$(mktemp); trap 'rm -f "$LOG"' EXIT
timeout "${VM_TIMEOUT:-300}" qemu-system-x86_64 -accel "${VM_ACCEL:-tcg}" -smp 1 -m "${VM_MEM:-1G}" \
  -nodefaults -no-user-config -display none -serial stdio -no-reboot \
  -device isa-debug-exit,iobase=0xf4,iosize=0x04 \
  -kernel "$K" -initrd "$I" -append "console=ttyS0 panic=-1 quiet" "$@" \
  </dev/null | tr -d '\r' | tee "$LOG"
q=${PIPESTATUS[0]}
if [ "$q" -eq 33 ] && grep -qx 'VMTEST_RC=0' "$LOG"; then exit 0; fi
case $q in
  35) echo "vm: tests FAILED";;
  124) echo "vm: TIMEOUT";;
  *) echo "vm: qemu exit $q: boot problem, panic or qemu error";;
esac
exit 1
