//! Request and reply parsers on arbitrary bytes: no panic, and whatever parses re-emits
//! to the same (canonical) bytes.
#![no_main]

use fpu_firmware::wire::{Reply, RequestFrame};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(frame) = RequestFrame::parse(data) {
        let emitted = frame.emit();
        assert_eq!(&emitted[2..], &data[2..]);
        assert_eq!(emitted[..2], [data[0], data[1] & 0x1F]);
    }
    if let Ok(reply) = Reply::parse(data) {
        assert_eq!(Reply::parse(&reply.emit()), Ok(reply));
    }
});
