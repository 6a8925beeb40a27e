//! One module per command of `fps`, each with its clap `Args` and `run(args)`; `fps soak`
//! and `fps campaign` live in [`crate::soak`] and [`crate::campaign::cli`].

pub mod assign; // `fps assign`: a catalogue to a target file, conflict- and path-aware
pub mod calibrate; // `fps calibrate`: every FPU moved by the same angles
pub mod common; // option groups several commands share (field, gateways, external grid)
pub mod conformance; // `fps conformance`: the command × state table of spec §5.2
pub mod fpu; // `fps fpu`: one command to one FPU or bus, replies decoded
pub mod night; // `fps night`: a night of observation blocks on one session
pub mod observe; // `fps observe`: a full observation and its report
pub mod plan; // `fps plan`: a target file to a verified path file
pub mod recover; // `fps recover`: recovery from any state
pub mod replay; // `fps replay`: a recording re-run and compared frame by frame
pub mod scenario; // `fps scenario`: scenario files run and judged
pub mod sim; // `fps sim`: the simulated grid as a real-time server
pub mod status; // `fps status`: what start finds in the database and the firmware
pub mod sync_test; // `fps sync-test`: the spread of SYNC-triggered starts
pub mod trace; // `fps trace`: CAN traces as one decoded timeline
pub mod verify; // `fps verify`: the independent check of a path file
