/// The 11-bit status word of every reply header (spec §3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct StatusWord(u16);

macro_rules! status_bits {
    ($($(#[$doc:meta])* $get:ident / $set:ident = $bit:expr;)*) => {
        impl StatusWord {
            $(
                $(#[$doc])*
                pub const fn $get(self) -> bool {
                    self.0 & (1 << $bit) != 0
                }
                #[doc = concat!("Sets or clears [`StatusWord::", stringify!($get), "`].")]
                pub fn $set(&mut self, on: bool) {
                    if on {
                        self.0 |= 1 << $bit;
                    } else {
                        self.0 &= !(1 << $bit);
                    }
                }
            )*
        }
    };
}

status_bits! {
    /// Bit 0: the alpha datum / limit switch is active.
    alpha_switch / set_alpha_switch = 0;
    /// Bit 1: the beta datum switch is active.
    beta_switch / set_beta_switch = 1;
    /// Bit 2: a beta collision was detected.
    collision / set_collision = 2;
    /// Bit 3: the alpha arm breached its limit switch.
    alpha_limit / set_alpha_limit = 3;
    /// Bit 4: the FPU is locked.
    locked / set_locked = 4;
    /// Bit 5: the last alpha movement was clockwise.
    alpha_clockwise / set_alpha_clockwise = 5;
    /// Bit 6: the last beta movement was clockwise.
    beta_clockwise / set_beta_clockwise = 6;
    /// Bit 7: both arms datumed since the last reset.
    referenced / set_referenced = 7;
    /// Bit 8: the waveform table holds a valid waveform.
    waveform_valid / set_waveform_valid = 8;
    /// Bit 9: the waveform is ready to execute.
    waveform_ready / set_waveform_ready = 9;
    /// Bit 10: the waveform will run reversed.
    waveform_reversed / set_waveform_reversed = 10;
}

impl StatusWord {
    /// A status word from its raw bits; bits above 10 are dropped.
    pub const fn from_bits(bits: u16) -> StatusWord {
        StatusWord(bits & 0x7FF)
    }

    /// The raw 11 bits.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Splits into the high 3 bits of byte 1 and byte 2.
    pub const fn to_header(self) -> (u8, u8) {
        (((self.0 & 0x7) as u8) << 5, (self.0 >> 3) as u8)
    }

    /// Joins header bytes 1 and 2.
    pub const fn from_header(d1: u8, d2: u8) -> StatusWord {
        StatusWord(((d1 >> 5) as u16) | ((d2 as u16) << 3))
    }
}

macro_rules! nibble_enum {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $var:ident = $val:expr,)* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name {
            $($(#[$vdoc])* $var = $val,)*
        }

        impl $name {
            /// Every value in numeric order.
            pub const ALL: &'static [$name] = &[$($name::$var,)*];

            /// The value for a raw number, `None` if undefined.
            pub fn from_u8(v: u8) -> Option<$name> {
                match v {
                    $($val => Some($name::$var),)*
                    _ => None,
                }
            }

            /// The raw number.
            pub const fn get(self) -> u8 {
                self as u8
            }
        }
    };
}

nibble_enum! {
    /// FPU state, header byte 3 bits 0..3 (spec §4.5).
    FpuState {
        /// Driver-side only: nothing known yet.
        Unknown = 0,
        /// Powered or reset, not datumed on both arms.
        Uninitialized = 1,
        /// Locked by the operator.
        Locked = 2,
        /// Datum search running.
        DatumSearch = 3,
        /// Both arms at datum after a successful search.
        AtDatum = 4,
        /// Receiving waveform segments.
        Loading = 5,
        /// Complete waveform, will run forward.
        ReadyForward = 6,
        /// Complete waveform, will run reversed.
        ReadyReverse = 7,
        /// Executing a waveform.
        Moving = 8,
        /// Finished a movement, idle with known counts.
        Resting = 9,
        /// Movement or datum search aborted.
        Aborted = 10,
        /// Beta collision or alpha limit breach.
        ObstacleError = 11,
    }
}

impl FpuState {
    /// The states an FPU itself can report (all but [`FpuState::Unknown`]).
    pub const REPORTABLE: [FpuState; 11] = [
        FpuState::Uninitialized,
        FpuState::Locked,
        FpuState::DatumSearch,
        FpuState::AtDatum,
        FpuState::Loading,
        FpuState::ReadyForward,
        FpuState::ReadyReverse,
        FpuState::Moving,
        FpuState::Resting,
        FpuState::Aborted,
        FpuState::ObstacleError,
    ];
}

nibble_enum! {
    /// Error code, header byte 3 bits 4..7 (spec §4.4).
    ErrorCode {
        /// No error.
        Ok = 0x0,
        /// Beta collision.
        Collision = 0x1,
        /// Alpha limit switch breach.
        LimitBreach = 0x2,
        /// Command not valid in this state.
        InvalidCommand = 0x3,
        /// Command ignored (locked, or nothing to do).
        Ignored = 0x4,
        /// No ready waveform.
        WaveformNotReady = 0x5,
        /// Waveform segment rejected; detail in the CONFIG_MOTION reply.
        WaveformRejected = 0x6,
        /// Step frequency too high for the microstepping level.
        StepTiming = 0x7,
        /// Parameter out of range.
        InvalidParameter = 0x8,
        /// Datum search exceeded its time or step limit.
        DatumTimeout = 0x9,
        /// Only alpha was datumed.
        DatumAlphaOnly = 0xA,
        /// Only beta was datumed.
        DatumBetaOnly = 0xB,
        /// Automatic datum requested but the FPU is not referenced.
        AutoDatumUninitialized = 0xC,
        /// Datum rejected: alpha arm on its limit switch.
        DatumOnLimitSwitch = 0xD,
        /// CAN hardware buffer overflow.
        CanOverflowHw = 0xE,
        /// Firmware CAN buffer overflow.
        CanOverflowSw = 0xF,
    }
}

nibble_enum! {
    /// Waveform error in byte 5 of the CONFIG_MOTION reply (spec §4.4).
    WaveformError {
        /// Accepted.
        Ok = 0,
        /// More segments than the table holds.
        TooBig = 1,
        /// First/last flags out of order.
        Sequence = 2,
        /// A step count failed the bounds check.
        BadValue = 3,
        /// No valid waveform.
        Undefined = 4,
    }
}
