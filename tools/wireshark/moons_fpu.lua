-- Wireshark dissector for the MOONS fibre positioner CAN protocol v2 (grid driver
-- v2.2.6), for the SocketCAN captures of `fps ... --capture FILE.pcapng` and `fps trace
-- --to-pcapng`, and any other SocketCAN capture of MOONS buses.
--
--   wireshark -X lua_script:tools/wireshark/moons_fpu.lua FILE.pcapng
--   tshark -r FILE.pcapng -X lua_script:tools/wireshark/moons_fpu.lua -Y moons
--
-- or copy this file into Wireshark's personal Lua plugins folder.
--
-- It decodes the same fields as the Rust `fpu_firmware::wire` module (protocol spec
-- ../shared/docs/moons-protocol.md §3-4): the identifier (priority, FPU CAN id,
-- broadcast), the request header (sequence number, command code) and every command's
-- parameters (CONFIG_MOTION segment words with first/last/confirm flags, pause and
-- direction bits, signed step counts; datum flags; registers; counters; serial
-- numbers), the reply header (11-bit status word, state, error code) and the bodies of
-- every reply and message (step counts with the asymmetric alpha encoding -10000..55535,
-- waveform segment count and error, register values, CRC32, datum deviations, firmware
-- version and date, FINISHED_* and WARN_* messages).
--
-- Requests and replies share identifiers' low bits, so the direction decides how a
-- payload reads: the pcapng packet flags when the capture has them (outbound = from the
-- gateway to the FPUs, inbound = from an FPU), else the CAN priority (replies use 1 and
-- 2, the driver 3..6, broadcasts identifier 0). On captures whose interfaces are named
-- like `gw0-can3`, the driver's FPU id (spec §1) is shown as well.
--
-- Registered as a heuristic sub-dissector of SocketCAN ("can"), and for Decode As on
-- "can.subdissector". A second protocol, "moons_gw", decodes the gateways' TCP streams
-- of `--capture-tcp` (interfaces gwG-tcp, link type USER0: one unstuffed gateway message
-- per packet, spec §2.3-2.4): bus id or pseudo-address (DELY, SYNC trigger, COBn, MSKn,
-- diagnostics), CAN identifier, and the CAN payload decoded as above.
--
-- Every field is read only when its bytes are in the payload: a payload shorter or longer
-- than its command's (spec §3.3, §4.1) is decoded as far as its bytes go and marked
-- malformed (expert info moons.expert.length, `[bad length: ...]` in the Info column),
-- a gateway message too short for its address likewise (moons_gw.expert.length). Serial
-- numbers are the bytes present, not a NUL-terminated string (six characters have none).

local bit = bit32 or bit

local moons = Proto("moons", "MOONS FPU CAN protocol v2")

local CODES = {
    [1] = "CONFIG_MOTION", [2] = "EXECUTE_MOTION", [3] = "ABORT_MOTION",
    [4] = "LOCK_UNIT", [5] = "UNLOCK_UNIT", [6] = "READ_REGISTER", [7] = "PING_FPU",
    [8] = "RESET_FPU", [9] = "FIND_DATUM", [10] = "RESET_STEPCOUNTER",
    [11] = "REPEAT_MOTION", [12] = "REVERSE_MOTION",
    [13] = "ENABLE_BETA_COLLISION_PROTECTION", [14] = "FREE_BETA_COLLISION",
    [15] = "SET_USTEP_LEVEL", [16] = "GET_FIRMWARE_VERSION", [17] = "CHECK_INTEGRITY",
    [18] = "FREE_ALPHA_LIMIT_BREACH", [19] = "ENABLE_ALPHA_LIMIT_PROTECTION",
    [20] = "SET_TICKS_PER_SEGMENT", [21] = "SET_STEPS_PER_SEGMENT", [22] = "ENABLE_MOVE",
    [23] = "READ_SERIAL_NUMBER", [24] = "WRITE_SERIAL_NUMBER",
    [25] = "FINISHED_MOTION", [26] = "FINISHED_DATUM", [27] = "WARN_COLLISION_BETA",
    [28] = "WARN_LIMIT_ALPHA", [29] = "WARN_TIMEOUT_DATUM", [30] = "WARN_CANOVERFLOW",
}

local STATES = {
    [0] = "UNKNOWN", [1] = "UNINITIALIZED", [2] = "LOCKED", [3] = "DATUM_SEARCH",
    [4] = "AT_DATUM", [5] = "LOADING", [6] = "READY_FORWARD", [7] = "READY_REVERSE",
    [8] = "MOVING", [9] = "RESTING", [10] = "ABORTED", [11] = "OBSTACLE_ERROR",
}

local ERRORS = {
    [0] = "OK", [1] = "WARN_COLLISION_DETECTED", [2] = "WARN_LIMIT_SWITCH_BREACH",
    [3] = "ERR_INVALID_COMMAND", [4] = "NOTIFY_COMMAND_IGNORED",
    [5] = "ERR_WAVEFORM_NOT_READY", [6] = "WAVEFORM_REJECTED",
    [7] = "WARN_STEP_TIMING_ERROR", [8] = "ERR_INVALID_PARAMETER",
    [9] = "ERR_DATUM_TIME_OUT", [10] = "NOTIFY_DATUM_ALPHA_ONLY",
    [11] = "NOTIFY_DATUM_BETA_ONLY", [12] = "ERR_AUTO_DATUM_UNINITIALIZED",
    [13] = "ERR_DATUM_ON_LIMIT_SWITCH", [14] = "ERR_CAN_OVERFLOW_HW",
    [15] = "ERR_CAN_OVERFLOW_SW",
}

local WAVEFORM_ERRORS = {
    [0] = "OK", [1] = "TOO_BIG", [2] = "SEQUENCE", [3] = "BADVALUE", [4] = "UNDEFINED",
}

-- Request lengths (spec §4.1); every other command is 2 bytes.
local REQUEST_LEN = {
    [1] = 7, [6] = 4, [9] = 3, [14] = 3, [15] = 3, [18] = 3, [10] = 8, [24] = 8,
    [20] = 5, [21] = 6,
}
local function request_len(code) return REQUEST_LEN[code] or 2 end
local function reply_len(code)
    if code == 1 then return 6 elseif code == 6 then return 7 else return 8 end
end

local STATUS_BITS = {
    { "alpha_datum", "Alpha datum / limit switch active" },
    { "beta_datum", "Beta datum switch active" },
    { "collision", "Beta collision detected" },
    { "alpha_limit", "Alpha at limit (limit-switch breach)" },
    { "locked", "FPU locked" },
    { "alpha_cw", "Last alpha direction clockwise" },
    { "beta_cw", "Last beta direction clockwise" },
    { "referenced", "Referenced (both arms datumed)" },
    { "wf_valid", "Waveform valid" },
    { "wf_ready", "Waveform ready" },
    { "wf_reversed", "Waveform reversed" },
}

local f = moons.fields
f.kind = ProtoField.string("moons.kind", "Kind (request, reply or message)")
f.priority = ProtoField.uint8("moons.priority", "CAN priority")
f.can_id = ProtoField.uint8("moons.can_id", "FPU CAN id (bus id)")
f.broadcast = ProtoField.bool("moons.broadcast", "Broadcast to every FPU of the bus")
f.fpu = ProtoField.uint16("moons.fpu", "Driver FPU id")
f.seq = ProtoField.uint8("moons.seq", "Sequence number")
f.code = ProtoField.uint8("moons.code", "Code", base.DEC, CODES)
f.name = ProtoField.string("moons.name", "Command or message")
-- CONFIG_MOTION
f.seg_first = ProtoField.bool("moons.seg.first", "First segment")
f.seg_last = ProtoField.bool("moons.seg.last", "Last segment")
f.seg_confirm = ProtoField.bool("moons.seg.confirm", "Confirmation requested")
local arm_fields = {}
for _, arm in ipairs({ "alpha", "beta" }) do
    arm_fields[arm] = {
        word = ProtoField.uint16("moons.seg." .. arm .. ".word", arm .. " segment word", base.HEX),
        magnitude = ProtoField.uint16("moons.seg." .. arm .. ".magnitude", arm .. " magnitude field"),
        pause = ProtoField.bool("moons.seg." .. arm .. ".pause", arm .. " pause (no steps)"),
        clockwise = ProtoField.bool("moons.seg." .. arm .. ".clockwise", arm .. " clockwise (negative steps)"),
        steps = ProtoField.int32("moons.seg." .. arm .. ".steps", arm .. " steps in this segment"),
    }
    for k, v in pairs(arm_fields[arm]) do f["seg_" .. arm .. "_" .. k] = v end
end
-- Other request parameters
f.register = ProtoField.uint16("moons.register", "Register address", base.HEX)
f.register_value = ProtoField.uint8("moons.register.value", "Register value", base.HEX)
f.datum_skip_alpha = ProtoField.bool("moons.datum.skip_alpha", "Skip alpha")
f.datum_skip_beta = ProtoField.bool("moons.datum.skip_beta", "Skip beta")
f.datum_auto = ProtoField.bool("moons.datum.auto", "Automatic direction")
f.datum_beta_acw = ProtoField.bool("moons.datum.beta_anticlockwise", "Beta searches anti-clockwise")
f.datum_no_timeout = ProtoField.bool("moons.datum.no_timeout", "Firmware time-out disabled")
f.reset_alpha = ProtoField.int32("moons.reset.alpha", "New alpha count")
f.reset_beta = ProtoField.int32("moons.reset.beta", "New beta count")
f.free_direction = ProtoField.string("moons.free.direction", "Direction")
f.ustep = ProtoField.uint8("moons.ustep", "Microstep level")
f.ticks = ProtoField.uint32("moons.ticks", "Ticks (100 ns) per segment")
f.steps_min = ProtoField.uint16("moons.steps.min", "Minimum steps per segment")
f.steps_max = ProtoField.uint16("moons.steps.max", "Maximum steps per segment")
f.serial = ProtoField.string("moons.serial", "Serial number")
-- Reply header and bodies
f.status = ProtoField.uint16("moons.status", "Status word", base.HEX)
local status_fields = {}
for i, b in ipairs(STATUS_BITS) do
    status_fields[i] = ProtoField.bool("moons.status." .. b[1], b[2])
    f["status_" .. b[1]] = status_fields[i]
end
f.state = ProtoField.uint8("moons.state", "State", base.DEC, STATES)
f.error = ProtoField.uint8("moons.error", "Error code", base.HEX, ERRORS)
f.alpha = ProtoField.int32("moons.alpha", "Alpha step count")
f.beta = ProtoField.int32("moons.beta", "Beta step count")
f.alpha_marker = ProtoField.string("moons.alpha.marker", "Alpha count marker")
f.beta_marker = ProtoField.string("moons.beta.marker", "Beta count marker")
f.segments = ProtoField.uint8("moons.segments", "Segments stored")
f.waveform_error = ProtoField.uint8("moons.waveform_error", "Waveform error", base.DEC, WAVEFORM_ERRORS)
f.crc32 = ProtoField.uint32("moons.crc32", "Firmware CRC32", base.HEX)
f.alpha_deviation = ProtoField.int16("moons.alpha.deviation", "Alpha datum deviation")
f.beta_deviation = ProtoField.int16("moons.beta.deviation", "Beta datum deviation")
f.fw_major = ProtoField.uint8("moons.fw.major", "Firmware major")
f.fw_minor = ProtoField.uint8("moons.fw.minor", "Firmware minor")
f.fw_patch = ProtoField.uint8("moons.fw.patch", "Firmware patch")
f.fw_date = ProtoField.string("moons.fw.date", "Firmware date")

local ex_error = ProtoExpert.new("moons.expert.error", "The FPU reports an error",
    expert.group.RESPONSE_CODE, expert.severity.WARN)
local ex_warning = ProtoExpert.new("moons.expert.warning", "Collision, limit or overflow warning",
    expert.group.SEQUENCE, expert.severity.WARN)
local ex_length = ProtoExpert.new("moons.expert.length", "Unexpected payload length",
    expert.group.MALFORMED, expert.severity.ERROR)
local ex_truncated = ProtoExpert.new("moons.expert.truncated", "Field missing from a short payload",
    expert.group.MALFORMED, expert.severity.ERROR)
moons.experts = { ex_error, ex_warning, ex_length, ex_truncated }

local can_id_field = Field.new("can.id")
local can_xtd_field = Field.new("can.flags.xtd")
local can_rtr_field = Field.new("can.flags.rtr")
local can_err_field = Field.new("can.flags.err")
local direction_field = Field.new("frame.packet_flags_direction")
local interface_field = Field.new("frame.interface_name")

local function flag(v, b) return bit.band(v, bit.lshift(1, b)) ~= 0 end

-- The last value of an extracted field (the innermost, for nested CAN layers).
local function last(field)
    local all = { field() }
    return all[#all]
end

-- Alpha counts: u16, values above 55535 are negative (-10000..-1).
local function alpha_count(raw) if raw > 55535 then return raw - 65536 end return raw end
local function beta_count(raw) if raw >= 32768 then return raw - 65536 end return raw end
local function sign24(v) if v >= 0x800000 then return v - 0x1000000 end return v end

-- The driver FPU id (spec §1) of a CAN id on a capture interface named gwG-canB, or on
-- gateway G's TCP stream (gwG-tcp) with the message's bus.
local function driver_fpu(can_id, tcp_bus)
    local iface = last(interface_field)
    if not iface or can_id == 0 then return nil end
    local name = tostring(iface.value)
    local g, b = string.match(name, "^gw(%d+)%-can(%d+)$")
    if not g and tcp_bus then
        g = string.match(name, "^gw(%d+)%-tcp$")
        b = tcp_bus
    end
    if not g or tonumber(b) > 4 then return nil end
    return (tonumber(g) * 5 + tonumber(b)) * 76 + can_id - 1
end

local function is_reply(id)
    local d = last(direction_field)
    if d and d.value == 1 then return true end
    if d and d.value == 2 then return false end
    if id == 0 then return false end
    local prio = bit.rshift(id, 7)
    return prio == 1 or prio == 2
end

-- Every read of a payload's body goes through one of these: have(k, len, what) is true
-- when bytes k..k+len-1 are in the payload. A field that is not is left out; the payload
-- is then marked malformed (once: the length check has usually done so already).
local function body_reader(tvb, tree, expected, what)
    local n = tvb:len()
    local r = { n = n, flagged = false }
    if n ~= expected then
        tree:add_proto_expert_info(ex_length,
            string.format("%s are %d bytes, this is %d", what, expected, n))
        r.flagged = true
        r.bad = string.format(" [bad length: %d bytes, not %d]", n, expected)
    end
    function r.have(k, len, field)
        if k + len <= n then return true end
        if not r.flagged then
            tree:add_proto_expert_info(ex_truncated,
                string.format("%s (bytes %d..%d) missing: the payload is %d bytes", field, k, k + len - 1, n))
            r.flagged = true
            r.bad = r.bad or string.format(" [truncated: %d bytes]", n)
        end
        return false
    end
    function r.u8(k) return tvb(k, 1):uint() end
    function r.u16le(k) return tvb(k, 2):le_uint() end
    return r
end

-- The serial number in bytes 2..7: exactly the bytes present (none need be a NUL), ASCII,
-- up to the first NUL (the padding of shorter serials); other bytes outside 32..126 as \xNN.
local function serial(tree, tvb, r)
    local m = math.min(r.n, 8) - 2
    r.have(2, 6, "Serial number")
    if m <= 0 then return "(absent)" end
    local chars = {}
    for k = 2, 1 + m do
        local c = r.u8(k)
        if c == 0 then break end
        if c >= 32 and c <= 126 then
            chars[#chars + 1] = string.char(c)
        else
            chars[#chars + 1] = string.format("\\x%02X", c)
        end
    end
    local s = table.concat(chars)
    tree:add(f.serial, tvb(2, m), s)
    if s == "" then return "(empty)" end
    return '"' .. s .. '"'
end

local function segment_word(tree, tvb, k, arm)
    local af = arm_fields[arm]
    local lo, hi = tvb(k, 1):uint(), tvb(k + 1, 1):uint()
    local magnitude = lo + bit.band(hi, 0x3F) * 256
    local pause = flag(hi, 6)
    local cw = flag(hi, 7)
    local steps = 0
    if not pause then steps = cw and -magnitude or magnitude end
    local t = tree:add(af.word, tvb(k, 2), lo + hi * 256)
    t:append_text(string.format(" (%s %d steps%s)", arm, steps, pause and ", pause" or ""))
    t:add(af.magnitude, tvb(k, 2), magnitude)
    t:add(af.pause, tvb(k + 1, 1), pause)
    t:add(af.clockwise, tvb(k + 1, 1), cw)
    t:add(af.steps, tvb(k, 2), steps)
    return steps
end

-- The parameters of a request: the summary text (each part " ...", "" when it has none)
-- and the length note of a malformed payload (nil when there is none).
local function dissect_request(tvb, tree, code)
    local r = body_reader(tvb, tree, request_len(code), (CODES[code] or "?") .. " requests")
    local have = r.have
    local info = ""
    if code == 1 then
        if have(2, 1, "Segment flags") then
            local flags = r.u8(2)
            tree:add(f.seg_first, tvb(2, 1), flag(flags, 0))
            tree:add(f.seg_last, tvb(2, 1), flag(flags, 1))
            tree:add(f.seg_confirm, tvb(2, 1), flag(flags, 2))
            local marks = {}
            if flag(flags, 0) then marks[#marks + 1] = "first" end
            if flag(flags, 1) then marks[#marks + 1] = "last" end
            if flag(flags, 2) then marks[#marks + 1] = "confirm" end
            if have(3, 2, "Alpha segment word") then
                info = info .. string.format(" alpha %d", segment_word(tree, tvb, 3, "alpha"))
            end
            if have(5, 2, "Beta segment word") then
                info = info .. string.format(" beta %d", segment_word(tree, tvb, 5, "beta"))
            end
            if #marks > 0 then info = info .. " [" .. table.concat(marks, ",") .. "]" end
        end
    elseif code == 6 then
        if have(2, 2, "Register address") then
            local addr = r.u8(2) * 256 + r.u8(3)
            tree:add(f.register, tvb(2, 2), addr)
            info = string.format(" 0x%04X", addr)
        end
    elseif code == 9 then
        if have(2, 1, "Datum flags") then
            local flags = r.u8(2)
            tree:add(f.datum_skip_alpha, tvb(2, 1), flag(flags, 0))
            tree:add(f.datum_skip_beta, tvb(2, 1), flag(flags, 1))
            tree:add(f.datum_auto, tvb(2, 1), flag(flags, 2))
            tree:add(f.datum_beta_acw, tvb(2, 1), flag(flags, 3))
            tree:add(f.datum_no_timeout, tvb(2, 1), flag(flags, 4))
            info = string.format(" flags 0x%02X", flags)
        end
    elseif code == 10 then
        if have(2, 3, "New alpha count") then
            local a = sign24(tvb(2, 3):le_uint())
            tree:add(f.reset_alpha, tvb(2, 3), a)
            info = info .. string.format(" alpha %d", a)
        end
        if have(5, 3, "New beta count") then
            local b = sign24(tvb(5, 3):le_uint())
            tree:add(f.reset_beta, tvb(5, 3), b)
            info = info .. string.format(" beta %d", b)
        end
    elseif code == 14 or code == 18 then
        if have(2, 1, "Direction") then
            local d = r.u8(2)
            local name = (d == 1 and "clockwise") or (d == 0 and "anti-clockwise") or string.format("invalid (%d)", d)
            tree:add(f.free_direction, tvb(2, 1), name)
            info = " " .. name
        end
    elseif code == 15 then
        if have(2, 1, "Microstep level") then
            tree:add(f.ustep, tvb(2, 1))
            info = " level " .. r.u8(2)
        end
    elseif code == 20 then
        if have(2, 3, "Ticks per segment") then
            local ticks = tvb(2, 3):le_uint()
            tree:add(f.ticks, tvb(2, 3), ticks)
            info = " " .. ticks .. " ticks"
        end
    elseif code == 21 then
        if have(2, 2, "Minimum steps per segment") then
            tree:add(f.steps_min, tvb(2, 2), r.u16le(2))
            info = " " .. r.u16le(2) .. ".."
            if have(4, 2, "Maximum steps per segment") then
                tree:add(f.steps_max, tvb(4, 2), r.u16le(4))
                info = info .. r.u16le(4)
            else
                info = info .. "?"
            end
        end
    elseif code == 24 then
        info = " serial " .. serial(tree, tvb, r)
    end
    return info, r.bad
end

-- Status word: bits 0..2 in d1 bits 5..7, bits 3..10 in d2 (when the reply has them and
-- the frame is long enough).
local function header(tree, tvb, r, status_width)
    local d1 = r.u8(1)
    local status = bit.rshift(d1, 5)
    if status_width > 3 then
        if r.have(2, 1, "Status word bits 3..10") then
            status = status + r.u8(2) * 8
        else
            status_width = 3
        end
    end
    local st = tree:add(f.status, tvb(1, status_width > 3 and 2 or 1), status)
    local set = {}
    for i, b in ipairs(STATUS_BITS) do
        if i <= status_width then
            local on = flag(status, i - 1)
            st:add(status_fields[i], tvb(i <= 3 and 1 or 2, 1), on)
            if on then set[#set + 1] = b[1] end
        end
    end
    if #set > 0 then st:append_text(" (" .. table.concat(set, ", ") .. ")") end
    return status
end

local function state_error(tree, tvb, r)
    if not r.have(3, 1, "State and error code") then return "" end
    local d3 = r.u8(3)
    local state, err = bit.band(d3, 0xF), bit.rshift(d3, 4)
    tree:add(f.state, tvb(3, 1), state)
    local e = tree:add(f.error, tvb(3, 1), err)
    if err ~= 0 then
        e:add_proto_expert_info(ex_error, "error " .. (ERRORS[err] or "?"))
    end
    return string.format(" %s, %s", STATES[state] or ("state " .. state), ERRORS[err] or "?")
end

local function counts(tree, tvb, r)
    local info = ""
    if r.have(4, 2, "Alpha step count") then
        local a = alpha_count(r.u16le(4))
        tree:add(f.alpha, tvb(4, 2), a)
        if a == -10000 then tree:add(f.alpha_marker, tvb(4, 2), "underflow") end
        if a == 55535 then tree:add(f.alpha_marker, tvb(4, 2), "overflow") end
        info = info .. string.format(", alpha %d", a)
    end
    if r.have(6, 2, "Beta step count") then
        local b = beta_count(r.u16le(6))
        tree:add(f.beta, tvb(6, 2), b)
        if b == -32768 then tree:add(f.beta_marker, tvb(6, 2), "underflow") end
        if b == 32767 then tree:add(f.beta_marker, tvb(6, 2), "overflow") end
        info = info .. string.format(" beta %d", b)
    end
    return info
end

-- The header and body of a reply or message: the summary text (each part " ...") and the
-- length note, as for requests.
local function dissect_reply(tvb, tree, code)
    local r = body_reader(tvb, tree, reply_len(code),
        (CODES[code] or "?") .. (code >= 25 and " messages" or " replies"))
    local have = r.have
    if code == 23 then
        header(tree, tvb, r, 3)
        return " serial " .. serial(tree, tvb, r), r.bad
    end
    header(tree, tvb, r, 11)
    if code == 16 then
        local info = ""
        if have(3, 3, "Firmware version") then
            tree:add(f.fw_major, tvb(3, 1))
            tree:add(f.fw_minor, tvb(4, 1))
            tree:add(f.fw_patch, tvb(5, 1))
            info = string.format(" %d.%d.%d", r.u8(3), r.u8(4), r.u8(5))
            if have(6, 2, "Firmware date") then
                local date = r.u16le(6)
                local text = string.format("%04d-%02d-%02d", 2000 + bit.band(date, 0x7F),
                    bit.band(bit.rshift(date, 7), 0xF), bit.rshift(date, 11))
                tree:add(f.fw_date, tvb(6, 2), text)
                info = info .. " of " .. text
            end
        end
        return info, r.bad
    end
    local info = state_error(tree, tvb, r)
    if code == 1 then
        if have(4, 1, "Segments stored") then
            tree:add(f.segments, tvb(4, 1))
            info = info .. string.format(", %d segments", r.u8(4))
        end
        if have(5, 1, "Waveform error") then
            local w = r.u8(5)
            local item = tree:add(f.waveform_error, tvb(5, 1))
            if w ~= 0 then item:add_proto_expert_info(ex_error, "waveform " .. (WAVEFORM_ERRORS[w] or "?")) end
            info = info .. string.format(", waveform %s", WAVEFORM_ERRORS[w] or w)
        end
    elseif code == 6 then
        if have(4, 2, "Register address") then
            local addr = r.u8(4) * 256 + r.u8(5)
            tree:add(f.register, tvb(4, 2), addr)
            info = info .. string.format(", 0x%04X", addr)
            if have(6, 1, "Register value") then
                tree:add(f.register_value, tvb(6, 1))
                info = info .. string.format(" = 0x%02X", r.u8(6))
            end
        end
    elseif code == 17 then
        if have(4, 4, "Firmware CRC32") then
            tree:add(f.crc32, tvb(4, 4), tvb(4, 4):le_uint())
            info = info .. string.format(", CRC32 0x%08X", tvb(4, 4):le_uint())
        end
    elseif code == 26 then
        local parts = {}
        if have(4, 2, "Alpha datum deviation") then
            local a = beta_count(r.u16le(4))
            tree:add(f.alpha_deviation, tvb(4, 2), a)
            parts[#parts + 1] = "alpha " .. a
        end
        if have(6, 2, "Beta datum deviation") then
            local b = beta_count(r.u16le(6))
            tree:add(f.beta_deviation, tvb(6, 2), b)
            parts[#parts + 1] = "beta " .. b
        end
        if #parts > 0 then info = info .. ", deviations " .. table.concat(parts, " ") end
    else
        info = info .. counts(tree, tvb, r)
    end
    if code == 27 or code == 28 or code == 29 or code == 30 then
        tree:add_proto_expert_info(ex_warning, CODES[code])
    end
    return info, r.bad
end

-- One MOONS payload (at least the 2-byte header: callers check). The Info column reads
-- `NAME KIND seq N to/from WHO`, then `: DETAIL` only when there is some, then a
-- `[bad length: ...]` note on a malformed payload.
local function dissect(tvb, pinfo, tree, id, reply, tcp_bus)
    local node = bit.band(id, 0x7F)
    local prio = bit.rshift(id, 7)
    pinfo.cols.protocol = "MOONS"
    if tvb:len() < 2 then
        local t = tree:add(moons, tvb(), "MOONS (too short)")
        t:add_proto_expert_info(ex_length,
            string.format("a MOONS payload has a 2-byte header, this is %d bytes", tvb:len()))
        pinfo.cols.info = string.format("MOONS payload of %d bytes (malformed)", tvb:len())
        return true
    end
    local code = bit.band(tvb(1, 1):uint(), 0x1F)
    if reply == nil then reply = is_reply(id) end
    local kind = "request"
    if reply then kind = (code >= 25) and "message" or "reply" end
    local name = CODES[code] or string.format("code %d", code)

    local t = tree:add(moons, tvb(), string.format("MOONS %s %s", name, kind))
    t:add(f.kind, tvb(1, 1), kind)
    t:add(f.priority, tvb(0, 0), prio)
    t:add(f.can_id, tvb(0, 0), node)
    t:add(f.broadcast, tvb(0, 0), node == 0)
    local fpu = driver_fpu(node, tcp_bus)
    if fpu then t:add(f.fpu, tvb(0, 0), fpu) end
    t:add(f.seq, tvb(0, 1))
    t:add(f.code, tvb(1, 1), code)
    t:add(f.name, tvb(1, 1), name)

    local detail, bad
    if reply then detail, bad = dissect_reply(tvb, t, code) else detail, bad = dissect_request(tvb, t, code) end
    local who
    if node == 0 then
        who = "all FPUs"
    elseif fpu then
        who = string.format("FPU %d (can id %d)", fpu, node)
    else
        who = "can id " .. node
    end
    local arrow = reply and ("from " .. who) or ("to " .. who)
    local info = string.format("%s %s seq %d %s", name, kind, tvb(0, 1):uint(), arrow)
    if detail ~= "" then info = info .. ":" .. detail end
    pinfo.cols.info = info .. (bad or "")
    return true
end

-- Claims a SocketCAN payload that reads as MOONS: a standard data frame, an FPU id
-- 0..76, a known code (commands 1..24 from the gateway, 1..30 from an FPU).
local function heuristic(tvb, pinfo, tree)
    local n = tvb:len()
    if n < 2 or n > 8 then return false end
    for _, fl in ipairs({ can_xtd_field, can_rtr_field, can_err_field }) do
        local v = last(fl)
        if v and v.value then return false end
    end
    local idf = last(can_id_field)
    if not idf then return false end
    local id = idf.value
    if id > 0x7FF or bit.band(id, 0x7F) > 76 then return false end
    local d1 = tvb(1, 1):uint()
    local code = bit.band(d1, 0x1F)
    if is_reply(id) then
        if code < 1 or code > 30 then return false end
    else
        if code < 1 or code > 24 or bit.band(d1, 0xE0) ~= 0 then return false end
    end
    return dissect(tvb, pinfo, tree, id)
end

function moons.dissector(tvb, pinfo, tree)
    local idf = last(can_id_field)
    if tvb:len() < 2 or not idf then return 0 end
    dissect(tvb, pinfo, tree, idf.value)
    return tvb:len()
end

moons:register_heuristic("can", heuristic)
DissectorTable.get("can.subdissector"):add_for_decode_as(moons)

-- The gateways' TCP streams (spec §2.3-2.4): one unstuffed message per packet, inbound
-- from the client (the driver) to the gateway, outbound back.
local gw = Proto("moons_gw", "MOONS EtherCAN gateway message")
local ADDRESSES = {
    [0] = "CAN bus 0", [1] = "CAN bus 1", [2] = "CAN bus 2", [3] = "CAN bus 3",
    [4] = "CAN bus 4", [5] = "CAN bus 5", [6] = "DELY", [7] = "SYNC trigger",
    [8] = "COB0 (SYNC slot 0 message)", [9] = "COB1 (SYNC slot 1 message)",
    [10] = "MSK0 (SYNC slot 0 bus mask)", [11] = "MSK1 (SYNC slot 1 bus mask)",
    [0xC0] = "FVER", [0xC1] = "MACA", [0xC2] = "EBUF", [0xC3] = "RXTX", [0xC4] = "ETHC",
    [0xC5] = "GRUP", [0xD0] = "CRX0", [0xD1] = "CRX1", [0xD2] = "CRX2", [0xD3] = "CRX3",
    [0xD4] = "CRX4", [0xD5] = "CRX5", [0xE0] = "CTX0", [0xE1] = "CTX1", [0xE2] = "CTX2",
    [0xE3] = "CTX3", [0xE4] = "CTX4", [0xE5] = "CTX5", [0xFF] = "ERRS",
}
local g = gw.fields
g.to_gateway = ProtoField.bool("moons_gw.to_gateway", "From the client to the gateway")
g.address = ProtoField.uint8("moons_gw.address", "Bus id / gateway address", base.HEX, ADDRESSES)
g.can_id = ProtoField.uint16("moons_gw.can_identifier", "CAN identifier", base.HEX)
g.delay = ProtoField.uint8("moons_gw.delay_ms", "Delay (ms)")
g.slot = ProtoField.uint8("moons_gw.sync_slot", "SYNC slot")
g.mask = ProtoField.uint8("moons_gw.bus_mask", "Bus mask", base.HEX)
g.data = ProtoField.bytes("moons_gw.data", "Data")

local ex_gw_length = ProtoExpert.new("moons_gw.expert.length", "Gateway message too short",
    expert.group.MALFORMED, expert.severity.ERROR)
gw.experts = { ex_gw_length }

-- The bytes each kind of message needs: bus id and CAN identifier (3), then a MOONS header
-- (2) for a bus, a delay / slot / mask byte (1), or a stored frame's header (2) for COBn.
local function gw_needs(a)
    if a <= 5 or a == 8 or a == 9 then return 5 elseif a == 6 or a == 7 or a == 10 or a == 11 then return 4 end
    return 3
end

function gw.dissector(tvb, pinfo, tree)
    local n = tvb:len()
    local d = last(direction_field)
    local to_gateway = not (d and d.value == 2)
    local arrow = to_gateway and "to gateway" or "from gateway"
    pinfo.cols.protocol = "MOONS-GW"
    if n < 3 then
        local t = tree:add(gw, tvb(), "MOONS gateway message (too short)")
        t:add_proto_expert_info(ex_gw_length,
            string.format("a gateway message has 3 bytes of bus id and CAN identifier, this is %d", n))
        pinfo.cols.info = string.format("[%s] message of %d bytes (malformed)", arrow, n)
        return n
    end
    local a = tvb(0, 1):uint()
    local id = tvb(1, 2):le_uint()
    local what = ADDRESSES[a] or string.format("address 0x%02X", a)
    local t = tree:add(gw, tvb(), "MOONS gateway message: " .. what)
    t:add(g.to_gateway, tvb(0, 0), to_gateway)
    t:add(g.address, tvb(0, 1))
    t:add(g.can_id, tvb(1, 2), id)
    if n < gw_needs(a) then
        if n > 3 then t:add(g.data, tvb(3)) end
        t:add_proto_expert_info(ex_gw_length,
            string.format("%s messages are at least %d bytes, this is %d", what, gw_needs(a), n))
        pinfo.cols.info = string.format("[%s] %s, %d bytes (malformed)", arrow, what, n)
    elseif a <= 5 then
        dissect(tvb(3):tvb(), pinfo, tree, id, not to_gateway, a)
        pinfo.cols.info = string.format("[%s bus %d] %s", arrow, a, tostring(pinfo.cols.info))
    elseif a == 6 then
        t:add(g.delay, tvb(3, 1))
        pinfo.cols.info = string.format("[%s] DELY %d ms", arrow, tvb(3, 1):uint())
    elseif a == 7 then
        t:add(g.slot, tvb(3, 1))
        local slot = tvb(3, 1):uint()
        pinfo.cols.info = string.format("[%s] SYNC trigger slot %d (%s)", arrow, slot,
            slot == 1 and "execute" or (slot == 0 and "abort" or "?"))
    elseif a == 8 or a == 9 then
        pinfo.cols.info = string.format("[%s] COB%d: store %s for SYNC slot %d", arrow, a - 8,
            CODES[bit.band(tvb(4, 1):uint(), 0x1F)] or "?", a - 8)
        t:add(g.data, tvb(3))
    elseif a == 10 or a == 11 then
        t:add(g.mask, tvb(3, 1))
        pinfo.cols.info = string.format("[%s] MSK%d: bus mask 0x%02X", arrow, a - 10, tvb(3, 1):uint())
    else
        if n > 3 then t:add(g.data, tvb(3)) end
        pinfo.cols.info = string.format("[%s] %s", arrow, what)
    end
    return n
end

DissectorTable.get("wtap_encap"):add(wtap_encaps.USER0, gw)
