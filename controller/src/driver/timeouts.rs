//! Reply time-outs per command (spec §4.1).

use fpu_firmware::wire::{Code, Request};

/// How long the driver waits for a command's reply (ms). EXECUTE_MOTION and FIND_DATUM
/// cover the whole motion: they stay pending until FINISHED arrives.
pub fn timeout_ms(code: Code, sync: bool) -> u64 {
    use Code::*;
    match code {
        ConfigMotion => 10_000,
        ExecuteMotion => 60_000,
        AbortMotion if sync => 5_000,
        AbortMotion => 10_000,
        LockUnit | UnlockUnit | PingFpu | ResetStepCounter | RepeatMotion | ReverseMotion => 1_000,
        GetFirmwareVersion
        | EnableAlphaLimitProtection
        | SetTicksPerSegment
        | SetStepsPerSegment => 1_000,
        ReadSerialNumber => 1_000,
        ReadRegister => 20_500,
        ResetFpu
        | EnableBetaCollisionProtection
        | FreeBetaCollision
        | FreeAlphaLimitBreach
        | EnableMove => 5_000,
        FindDatum => 60_000,
        SetUstepLevel => 10_000,
        CheckIntegrity => 30_000,
        WriteSerialNumber => 15_000,
    }
}

/// A datum search without the firmware's step limit may cross the whole alpha travel
/// (about 40 000 steps) at the search speed of 250 steps/s: 160 s, and some margin.
pub const UNLIMITED_DATUM_MS: u64 = 200_000;

/// How long the driver waits for the reply to `request` (ms): [`timeout_ms`], except for
/// a datum search the firmware does not limit.
pub fn request_timeout_ms(request: &Request) -> u64 {
    match request {
        Request::FindDatum(flags) if flags.no_timeout => UNLIMITED_DATUM_MS,
        r => timeout_ms(r.code(), false),
    }
}
