#!/usr/bin/env bash
# The Wireshark dissector against the real tshark: a short scenario run writes a capture
# (pcapng and candump), tshark reads it with tools/wireshark/moons_fpu.lua and the decoded
# fields are checked — against an independent decode of the raw payloads here, and for
# the events the scenario must show (a FINISHED_MOTION with a collision, the aborts that
# halt the move, the SYNC-triggered EXECUTE on every bus). tshark must read every file without a warning.
#
# Uses the `fps` binary `cargo test --workspace` built (target/debug/fps); needs tshark.
set -euo pipefail
cd "$(dirname "$0")/.."

fps=target/debug/fps
lua=tools/wireshark/moons_fpu.lua
[ -x "$fps" ] || { echo "tshark-test: $fps missing (run cargo test --workspace first)"; exit 1; }
command -v tshark >/dev/null || { echo "tshark-test: tshark is not installed"; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "tshark-test: FAIL: $*"; exit 1; }

# tshark -r, refusing any message on standard error (tshark's own notice about running
# as root aside).
ts() {
    local err="$work/stderr"
    tshark "$@" 2>"$err" || { cat "$err"; fail "tshark $* failed"; }
    if grep -v '^Running as user "root"' "$err" | grep -q .; then
        cat "$err"
        fail "tshark printed warnings for: $*"
    fi
}

"$fps" scenario harness/scenarios/collision-mid-move.toml \
    --capture "$work/run.pcapng" --candump "$work/run.log" >"$work/scenario.out" \
    || { cat "$work/scenario.out"; fail "the scenario run failed"; }

# 1. Plain tshark reads the capture: one packet per candump line (no frame was lost in
#    this scenario), SocketCAN on interfaces named gwG-canB.
ts -r "$work/run.pcapng" -T fields -e frame.interface_name -e can.id >"$work/plain.txt"
packets=$(wc -l <"$work/plain.txt")
lines=$(wc -l <"$work/run.log")
# (The datum, upload, motion and recovery of 7 FPUs: the contact halts the move.)
[ "$packets" -gt 400 ] || fail "only $packets packets"
[ "$packets" -eq "$lines" ] || fail "$packets packets but $lines candump lines"
grep -qv '^gw[0-2]-can[0-4]	' "$work/plain.txt" && fail "an interface not named gwG-canB"

# 2. With the dissector: every packet is MOONS, no Lua error, nothing malformed.
ts -r "$work/run.pcapng" -X lua_script:$lua >"$work/summary.txt"
grep -q "Lua Error" "$work/summary.txt" && fail "Lua error: $(grep -m1 'Lua Error' "$work/summary.txt")"
grep -q "Malformed" "$work/summary.txt" && fail "malformed packet"
moons=$(ts -r "$work/run.pcapng" -X lua_script:$lua -Y moons -T fields -e frame.number | wc -l)
[ "$moons" -eq "$packets" ] || fail "$moons of $packets packets decoded as MOONS"

# 3. CONFIG_MOTION segments: the dissector's steps against a decode of the raw bytes of
#    the same packets (read without the dissector: the payload is then plain data).
ts -r "$work/run.pcapng" -X lua_script:$lua \
    -Y 'moons.code == 1 && moons.kind == "request"' \
    -T fields -e frame.number -e moons.seg.alpha.steps -e moons.seg.beta.steps \
    -e moons.seg.first -e moons.seg.last >"$work/segments.txt"
[ "$(wc -l <"$work/segments.txt")" -gt 10 ] || fail "too few CONFIG_MOTION segments"
ts -r "$work/run.pcapng" -T fields -e frame.number -e data.data >"$work/raw.txt"
steps() { # lo hi (hex) -> signed steps of a segment word
    local lo=$((16#$1)) hi=$((16#$2))
    local mag=$((lo + (hi & 0x3F) * 256))
    if ((hi & 0x40)); then echo 0; elif ((hi & 0x80)); then echo $((-mag)); else echo $mag; fi
}
checked=0
nonzero=0
while IFS=$'\t' read -r num alpha beta first last; do
    raw=$(awk -F'\t' -v n="$num" '$1 == n { print $2 }' "$work/raw.txt" | tr -d ':')
    [ ${#raw} -eq 14 ] || fail "packet $num: CONFIG_MOTION payload $raw is not 7 bytes"
    want_a=$(steps "${raw:6:2}" "${raw:8:2}")
    want_b=$(steps "${raw:10:2}" "${raw:12:2}")
    flags=$((16#${raw:4:2}))
    [ "$alpha" = "$want_a" ] || fail "packet $num: alpha $alpha, bytes say $want_a"
    [ "$beta" = "$want_b" ] || fail "packet $num: beta $beta, bytes say $want_b"
    [ "$first" = "$((flags & 1))" ] || fail "packet $num: first $first, flags byte $flags"
    [ "$last" = "$(((flags >> 1) & 1))" ] || fail "packet $num: last $last, flags byte $flags"
    if [ "$alpha" != 0 ] || [ "$beta" != 0 ]; then nonzero=$((nonzero + 1)); fi
    checked=$((checked + 1))
    [ $checked -lt 200 ] || break
done <"$work/segments.txt"
[ $nonzero -gt 0 ] || fail "every checked segment was a pause"
echo "tshark-test: $checked CONFIG_MOTION segments decoded as their bytes say"

# 4. The forced contact: a FINISHED_MOTION with error 1 (collision), state OBSTACLE_ERROR.
ts -r "$work/run.pcapng" -X lua_script:$lua -Y 'moons.name == "FINISHED_MOTION"' \
    -T fields -e moons.fpu -e moons.state -e moons.error -e moons.alpha -e moons.beta \
    >"$work/finished.txt"
grep -qP '^\d+\t11\t0x01\t-?\d+\t-?\d+$' "$work/finished.txt" \
    || { cat "$work/finished.txt"; fail "no FINISHED_MOTION with a collision"; }

# 4b. The halt: the five FPUs still moving at the contact (all but the pair 0 and 1) are
#     sent ABORT_MOTION one by one, and answer ABORTED.
ts -r "$work/run.pcapng" -X lua_script:$lua \
    -Y 'moons.name == "ABORT_MOTION" && moons.broadcast == 0' \
    -T fields -e moons.kind -e moons.fpu -e moons.state >"$work/aborts.txt"
[ "$(awk '$1 == "request" { print $2 }' "$work/aborts.txt" | sort -u | tr '\n' ' ')" = "2 3 4 5 6 " ] \
    || { cat "$work/aborts.txt"; fail "not the five FPUs still moving sent ABORT_MOTION"; }
awk '$1 == "reply" && $3 != 10 { bad = 1 } END { exit bad }' "$work/aborts.txt" \
    || { cat "$work/aborts.txt"; fail "an ABORT_MOTION reply not in state ABORTED (10)"; }

# 5. The SYNC-triggered EXECUTE: a broadcast EXECUTE_MOTION with sequence number 1 on
#    every bus that has FPUs (the scenario's 7 FPUs sit on gateway 0, bus 0).
ts -r "$work/run.pcapng" -X lua_script:$lua -Y 'moons.broadcast && moons.name == "EXECUTE_MOTION"' \
    -T fields -e frame.interface_name -e moons.seq >"$work/execute.txt"
grep -qP '^gw0-can0\t1$' "$work/execute.txt" || { cat "$work/execute.txt"; fail "no SYNC EXECUTE on gw0-can0"; }

# 6. Step counts with the asymmetric alpha encoding, and a driver log converted by
#    `fps trace`: raw alpha 0xFFFF is -1, 0xD8F0 (55536) is -10000, 0xD8EF is 55535.
cat >"$work/rx.log" <<'LOG'
RX:  1797291979.546581: dispatching response: gateway_id=0, bus_id=0, can_identifier=257, priority=2, fpu_busid=1, sequence_number=1, data[8] =  01 07 00 01 FF FF 00 80
RX:  1797291979.546681: dispatching response: gateway_id=0, bus_id=0, can_identifier=257, priority=2, fpu_busid=1, sequence_number=2, data[8] =  02 07 00 01 F0 D8 FF 7F
RX:  1797291979.546781: dispatching response: gateway_id=0, bus_id=0, can_identifier=257, priority=2, fpu_busid=1, sequence_number=3, data[8] =  03 07 00 01 EF D8 00 00
LOG
"$fps" trace "$work/rx.log" --to-pcapng "$work/rx.pcapng" >/dev/null 2>&1 || fail "fps trace --to-pcapng"
ts -r "$work/rx.pcapng" -X lua_script:$lua -T fields -e moons.alpha -e moons.beta >"$work/counts.txt"
printf -- '-1\t-32768\n-10000\t32767\n55535\t0\n' | diff - "$work/counts.txt" \
    || fail "step counts decoded wrongly"

# 7. Frames a fault lost: in the pcapng with the CRC-error flag and a comment, not in the
#    candump log (nobody received them).
"$fps" scenario harness/scenarios/frame-loss.toml \
    --capture "$work/loss.pcapng" --candump "$work/loss.log" >"$work/loss.out" \
    || { cat "$work/loss.out"; fail "the frame-loss scenario failed"; }
ts -r "$work/loss.pcapng" -X lua_script:$lua -Y 'frame.packet_flags_crc_error == 1' \
    -T fields -e frame.comment >"$work/lost.txt"
lost=$(wc -l <"$work/lost.txt")
[ "$lost" -gt 0 ] || fail "no frame marked lost in the frame-loss scenario"
grep -qv "^lost on the bus" "$work/lost.txt" && fail "a lost frame without its comment"
all=$(ts -r "$work/loss.pcapng" -T fields -e frame.number | wc -l)
[ $((all - lost)) -eq "$(wc -l <"$work/loss.log")" ] || fail "$all packets, $lost lost, candump disagrees"

# 8. The gateways' TCP streams (--capture-tcp): the SYNC configuration, the SYNC trigger
#    (slot 1, execute) to gateway 0, and the CAN frames inside the messages decoded.
"$fps" scenario harness/scenarios/collision-mid-move.toml \
    --capture "$work/tcp.pcapng" --capture-tcp >"$work/tcp.out" \
    || { cat "$work/tcp.out"; fail "the --capture-tcp run failed"; }
ts -r "$work/tcp.pcapng" -X lua_script:$lua -Y 'frame.interface_name == "gw0-tcp"' \
    -T fields -e moons_gw.address -e moons_gw.sync_slot -e moons.name >"$work/tcp.txt"
grep -qP '^0x07\t1\t$' "$work/tcp.txt" || fail "no SYNC trigger (slot 1) on gw0-tcp"
grep -qP '^0x09\t\t$' "$work/tcp.txt" || fail "no COB1 SYNC configuration on gw0-tcp"
grep -qP '^0x00\t\tFINISHED_MOTION$' "$work/tcp.txt" || fail "no FINISHED_MOTION inside a gateway message"
ts -r "$work/tcp.pcapng" -X lua_script:$lua >"$work/tcp-summary.txt"
grep -q "Lua Error" "$work/tcp-summary.txt" && fail "Lua error on the TCP streams"

echo "tshark-test: $packets packets read by $(tshark --version 2>/dev/null | head -1 | cut -d" " -f1-3), all decoded, no warnings"
