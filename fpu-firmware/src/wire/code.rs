/// Command codes of protocol v2 (spec §4.1), the 5-bit field of request and reply byte 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
#[allow(missing_docs)]
pub enum Code {
    ConfigMotion = 1,
    ExecuteMotion = 2,
    AbortMotion = 3,
    LockUnit = 4,
    UnlockUnit = 5,
    ReadRegister = 6,
    PingFpu = 7,
    ResetFpu = 8,
    FindDatum = 9,
    ResetStepCounter = 10,
    RepeatMotion = 11,
    ReverseMotion = 12,
    EnableBetaCollisionProtection = 13,
    FreeBetaCollision = 14,
    SetUstepLevel = 15,
    GetFirmwareVersion = 16,
    CheckIntegrity = 17,
    FreeAlphaLimitBreach = 18,
    EnableAlphaLimitProtection = 19,
    SetTicksPerSegment = 20,
    SetStepsPerSegment = 21,
    EnableMove = 22,
    ReadSerialNumber = 23,
    WriteSerialNumber = 24,
}

impl Code {
    /// Every request code in numeric order.
    pub const ALL: [Code; 24] = [
        Code::ConfigMotion,
        Code::ExecuteMotion,
        Code::AbortMotion,
        Code::LockUnit,
        Code::UnlockUnit,
        Code::ReadRegister,
        Code::PingFpu,
        Code::ResetFpu,
        Code::FindDatum,
        Code::ResetStepCounter,
        Code::RepeatMotion,
        Code::ReverseMotion,
        Code::EnableBetaCollisionProtection,
        Code::FreeBetaCollision,
        Code::SetUstepLevel,
        Code::GetFirmwareVersion,
        Code::CheckIntegrity,
        Code::FreeAlphaLimitBreach,
        Code::EnableAlphaLimitProtection,
        Code::SetTicksPerSegment,
        Code::SetStepsPerSegment,
        Code::EnableMove,
        Code::ReadSerialNumber,
        Code::WriteSerialNumber,
    ];

    /// The request code for a raw 5-bit value, `None` for 0 and 25..31.
    pub fn from_u8(code: u8) -> Option<Code> {
        match code {
            1..=24 => Some(Code::ALL[code as usize - 1]),
            _ => None,
        }
    }

    /// The raw value.
    pub const fn get(self) -> u8 {
        self as u8
    }

    /// CAN priority the driver uses for this command (spec §3.1), before it is raised to
    /// the configured minimum.
    pub const fn priority(self) -> u8 {
        use Code::*;
        match self {
            AbortMotion | ExecuteMotion | FindDatum => 3,
            LockUnit | UnlockUnit | FreeBetaCollision | FreeAlphaLimitBreach => 4,
            ResetFpu
            | ResetStepCounter
            | EnableBetaCollisionProtection
            | EnableAlphaLimitProtection
            | CheckIntegrity
            | EnableMove => 5,
            _ => 6,
        }
    }
}

/// Asynchronous messages an FPU sends on its own (spec §4.1, codes 25..30).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
#[allow(missing_docs)]
pub enum MessageCode {
    FinishedMotion = 25,
    FinishedDatum = 26,
    WarnCollisionBeta = 27,
    WarnLimitAlpha = 28,
    WarnTimeoutDatum = 29,
    WarnCanOverflow = 30,
}

impl MessageCode {
    /// The message code for a raw value.
    pub fn from_u8(code: u8) -> Option<MessageCode> {
        use MessageCode::*;
        Some(match code {
            25 => FinishedMotion,
            26 => FinishedDatum,
            27 => WarnCollisionBeta,
            28 => WarnLimitAlpha,
            29 => WarnTimeoutDatum,
            30 => WarnCanOverflow,
            _ => return None,
        })
    }

    /// The raw value.
    pub const fn get(self) -> u8 {
        self as u8
    }

    /// Warnings go out at priority 1, FINISHED messages at 2 (spec §3.1).
    pub const fn priority(self) -> u8 {
        match self {
            MessageCode::FinishedMotion | MessageCode::FinishedDatum => 2,
            _ => 1,
        }
    }
}
