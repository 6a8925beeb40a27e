#!/usr/bin/env bash
# The Wireshark dissector against the real tshark: a short scenario run writes a capture
# (pcapng and candump), tshark reads it with tools/wireshark/moons_fpu.lua and the decoded
# fields are checked — against an independent decode of the raw payloads here, and for
# the events the scenario must show (a FINISHED_MOTION with a collision, the aborts that
# halt the move, the SYNC-triggered EXECUTE on every bus). tshark must read every file without a warning.
# Every capture is also read in full detail (tshark -V, every packet's tree, and -z expert):
# a Lua error there (the one-line summaries do not show it), a malformed packet or an
# expert error on these well-formed captures fails. Payloads that are too short or too
# long must be marked malformed by the dissector, never raise a Lua error.
#
# Uses the `fps` binary `cargo test --workspace` built (target/debug/fps; FPS=PATH for
# another); needs tshark (and text2pcap, from the same Debian package set).
set -euo pipefail
cd "$(dirname "$0")/.."

fps=${FPS:-target/debug/fps}
lua=tools/wireshark/moons_fpu.lua
[ -x "$fps" ] || { echo "tshark-test: $fps missing (run cargo test --workspace first)"; exit 1; }
command -v tshark >/dev/null || { echo "tshark-test: tshark is not installed"; exit 1; }
command -v text2pcap >/dev/null || { echo "tshark-test: text2pcap is not installed"; exit 1; }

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

# The full detail of a well-formed capture with the dissector: tshark -V (every field of
# every packet: a Lua error shows only here and in the expert info, not in the summary
# lines) and -z expert. No Lua error, nothing malformed, no expert info of severity error.
detail_clean() { # capture label
    ts -r "$1" -X lua_script:$lua -V >"$work/detail.txt"
    if grep -q "Lua Error" "$work/detail.txt"; then
        fail "$2: Lua error in the -V detail ($(grep -c 'Lua Error' "$work/detail.txt") lines): $(grep -m1 'Lua Error' "$work/detail.txt" | sed 's/^ *//')"
    fi
    if grep -q '\[Malformed' "$work/detail.txt"; then
        fail "$2: malformed packet in the -V detail: $(grep -m1 '\[Malformed' "$work/detail.txt" | sed 's/^ *//')"
    fi
    if grep -q 'Expert Info (Error/' "$work/detail.txt"; then
        fail "$2: expert error in the -V detail: $(grep -m1 'Expert Info (Error/' "$work/detail.txt" | sed 's/^ *//')"
    fi
    ts -r "$1" -X lua_script:$lua -q -z expert >"$work/expert.txt"
    if grep -q "Lua Error" "$work/expert.txt"; then
        fail "$2: Lua error in -z expert: $(grep -m1 'Lua Error' "$work/expert.txt" | sed 's/^ *//')"
    fi
    if grep -q '^Errors (' "$work/expert.txt"; then
        sed -n '/^Errors (/,/^$/p' "$work/expert.txt"
        fail "$2: expert errors in -z expert"
    fi
}

# Summary lines read cleanly: none ends with a dangling colon (a request without
# parameters ends with its destination).
summary_clean() { # summary-file label
    if grep -qE ':[[:space:]]*$' "$1"; then
        grep -m3 -E ':[[:space:]]*$' "$1"
        fail "$2: summary lines ending with ':'"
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
summary_clean "$work/summary.txt" "the scenario capture"
grep -qE 'PING_FPU request seq [0-9]+ to FPU 0 \(can id 1\)$' "$work/summary.txt" \
    || fail "no PING_FPU request summary ending with its destination"
detail_clean "$work/run.pcapng" "the scenario capture"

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

# 3b. READ_SERIAL_NUMBER replies (the grid's start reads every FPU's serial): bytes 2..7,
#     six ASCII bytes with no NUL terminator when the serial is six characters long, as
#     the raw bytes say (up to the NUL padding of a shorter one), one per FPU.
ts -r "$work/run.pcapng" -X lua_script:$lua \
    -Y 'moons.name == "READ_SERIAL_NUMBER" && moons.kind == "reply"' \
    -T fields -e frame.number -e moons.fpu -e moons.serial >"$work/serials.txt"
[ "$(wc -l <"$work/serials.txt")" -eq 7 ] || { cat "$work/serials.txt"; fail "not 7 READ_SERIAL_NUMBER replies"; }
while IFS=$'\t' read -r num fpu sn; do
    raw=$(awk -F'\t' -v n="$num" '$1 == n { print $2 }' "$work/raw.txt" | tr -d ':')
    [ ${#raw} -eq 16 ] || fail "packet $num: READ_SERIAL_NUMBER reply $raw is not 8 bytes"
    want=""
    for i in 4 6 8 10 12 14; do
        byte=${raw:i:2}
        [ "$byte" = 00 ] && break
        printf -v c "\\x$byte"
        want+=$c
    done
    [ -n "$sn" ] || fail "packet $num: FPU $fpu's serial not decoded (bytes $raw)"
    [ "$sn" = "$want" ] || fail "packet $num: serial '$sn', bytes say '$want'"
done <"$work/serials.txt"
echo "tshark-test: $(wc -l <"$work/serials.txt") serial numbers decoded as their bytes say ($(cut -f3 "$work/serials.txt" | sort | head -1) ...)"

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
detail_clean "$work/rx.pcapng" "the fps trace capture"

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
detail_clean "$work/loss.pcapng" "the frame-loss capture"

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
summary_clean "$work/tcp-summary.txt" "the TCP streams"
detail_clean "$work/tcp.pcapng" "the TCP streams"

# 9. Payloads of the wrong length (a driver log converted by `fps trace`: TX requests,
#    RX replies and messages): each is read without a Lua error, decoded as far as its
#    bytes go and marked malformed (expert info, and `[bad length: ...]` in the summary);
#    the well-formed ones among them (a 6-character serial with no NUL, a NUL-padded one,
#    one with a non-printable byte, a PING_FPU) are not.
cat >"$work/bad.log" <<'LOG'
1797291979.546000 : TX: encode_and_send(): sending command bytes (len=11)= [ 00 82 01 0c 18 5a 59 58 57 56 55]
1797291979.546100 : TX: encode_and_send(): sending command bytes (len=7)= [ 00 82 01 0d 01 03 10]
RX:  1797291979.546581: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=5, data[8] =  05 17 41 42 31 32 33 34
RX:  1797291979.546681: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=6, data[8] =  06 17 41 42 00 00 00 00
RX:  1797291979.546781: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=7, data[4] =  07 17 41 42
RX:  1797291979.546881: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=8, data[2] =  08 17
RX:  1797291979.546981: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=9, data[5] =  09 19 00 01 10
1797291979.547000 : TX: encode_and_send(): sending command bytes (len=7)= [ 00 82 01 0e 15 01 00]
1797291979.547100 : TX: encode_and_send(): sending command bytes (len=9)= [ 00 82 01 0f 0a 01 00 00 02]
1797291979.547200 : TX: encode_and_send(): sending command bytes (len=6)= [ 00 82 01 10 06 00]
1797291979.547300 : TX: encode_and_send(): sending command bytes (len=8)= [ 00 82 01 11 18 41 42 43]
1797291979.547400 : TX: encode_and_send(): sending command bytes (len=5)= [ 00 82 01 12 07]
1797291979.547500 : TX: encode_and_send(): sending command bytes (len=5)= [ 00 82 01 13 09]
RX:  1797291979.548000: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=10, data[3] =  0a 10 00
RX:  1797291979.548100: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=11, data[6] =  0b 06 00 01 00 10
RX:  1797291979.548200: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=12, data[6] =  0c 11 00 01 78 56
RX:  1797291979.548300: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=13, data[6] =  0d 1a 00 04 05 00
RX:  1797291979.548400: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=14, data[8] =  0e 01 00 05 01 00 00 00
RX:  1797291979.548500: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=15, data[8] =  0f 17 41 01 42 00 00 00
RX:  1797291979.548600: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=16, data[2] =  10 07
RX:  1797291979.548700: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=17, data[3] =  11 1b 00
RX:  1797291979.548800: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=18, data[6] =  12 10 00 02 01 00
RX:  1797291979.548900: dispatching response: gateway_id=0, bus_id=0, can_identifier=258, priority=2, fpu_busid=2, sequence_number=19, data[7] =  13 19 00 04 05 00 06
LOG
"$fps" trace "$work/bad.log" --to-pcapng "$work/bad.pcapng" >/dev/null 2>&1 || fail "fps trace --to-pcapng (bad lengths)"
# Gateway messages too short for their address (link type USER0, as --capture-tcp).
printf '0000 00\n\n0000 00 82\n\n0000 00 82 01\n\n0000 00 82 01 05\n\n0000 06 00 00\n\n0000 07 00 00\n\n0000 09 00 00 00\n\n0000 0b 00 00\n\n0000 00 82 01 05 07\n\n0000 07 00 00 01\n\n' \
    >"$work/gw.txt"
text2pcap -q -l 147 "$work/gw.txt" "$work/gw.pcap" 2>"$work/text2pcap.err" \
    || { cat "$work/text2pcap.err"; fail "text2pcap"; }
for cap in bad.pcapng gw.pcap; do
    ts -r "$work/$cap" -X lua_script:$lua -V >"$work/bad-detail.txt"
    grep -q "Lua Error" "$work/bad-detail.txt" \
        && fail "$cap: Lua error on a bad payload: $(grep -m1 'Lua Error' "$work/bad-detail.txt" | sed 's/^ *//')"
    ts -r "$work/$cap" -X lua_script:$lua -q -z expert >"$work/bad-expert.txt"
    grep -q "Lua Error" "$work/bad-expert.txt" && fail "$cap: Lua error in -z expert"
    ts -r "$work/$cap" -X lua_script:$lua -Y 'moons.expert.length || moons.expert.truncated || moons_gw.expert.length' \
        -T fields -e frame.number >"$work/flagged.txt"
    case $cap in
        bad.pcapng) want="2 5 6 7 8 9 10 11 13 14 15 16 17 18 20 21 22 23 " ;;
        gw.pcap) want="1 2 3 4 5 6 7 8 " ;;
    esac
    [ "$(tr '\n' ' ' <"$work/flagged.txt")" = "$want" ] \
        || fail "$cap: frames $(tr '\n' ' ' <"$work/flagged.txt")marked malformed, not $want"
    ts -r "$work/$cap" -X lua_script:$lua >"$work/bad-summary.txt"
    summary_clean "$work/bad-summary.txt" "$cap"
done
ts -r "$work/bad.pcapng" -X lua_script:$lua >"$work/bad-summary.txt"
ts -r "$work/bad.pcapng" -X lua_script:$lua -Y 'moons.serial' -T fields -e frame.number -e moons.serial \
    >"$work/bad-serials.txt"
printf '1\tZYXWVU\n3\tAB1234\n4\tAB\n5\tAB\n11\tABC\n19\tA\\x01B\n' | diff - "$work/bad-serials.txt" \
    || fail "serial numbers of the bad-length capture decoded wrongly"
grep -qF 'READ_SERIAL_NUMBER reply seq 7 from FPU 1 (can id 2): serial "AB" [bad length: 4 bytes, not 8]' \
    "$work/bad-summary.txt" || { cat "$work/bad-summary.txt"; fail "no summary of the short serial reply"; }
grep -qF 'GET_FIRMWARE_VERSION reply seq 18 from FPU 1 (can id 2): 2.1.0 [bad length: 6 bytes, not 8]' \
    "$work/bad-summary.txt" || { cat "$work/bad-summary.txt"; fail "no summary of the short firmware version reply"; }
echo "tshark-test: payloads of the wrong length marked malformed, no Lua error"

echo "tshark-test: $packets packets read by $(tshark --version 2>/dev/null | head -1 | cut -d" " -f1-3), all decoded, no warnings"
