//! The body of the `driver_logs` fuzz target as property tests: any text is read or
//! refused with a line inside it, never a panic, and the gateways of what reads are
//! decided without a panic too.

use harness::trace::{Filter, driver_log, gateways, timeline};

fn read_resolve(text: &str) {
    match driver_log::read(text) {
        Ok(mut entries) => {
            entries.sort_by_key(|e| e.ns);
            gateways::resolve(&mut entries, 1051);
            let _ = timeline(&entries, &Filter::default());
        }
        Err((line, _)) => assert!(line >= 1 && line <= text.lines().count()),
    }
}

const LINES: [&str; 4] = [
    " 1797291979.529830 : TX: encode_and_send(): sending command bytes (len=5)= [ 00 01 03 01 07]",
    " 1797291979.529825 : TX: encode_and_send(): sending delay message bytes (len=5)= [ 06 77 07 01 00]",
    "RX:  1797291979.546581: dispatching response: gateway_id=2, bus_id=0, can_identifier=257, priority=2, fpu_busid=1, sequence_number=1, data[8] =  01 07 00 01 00 00 00 00",
    " 1797291979.530350 : starting RX loop",
];

proptest::proptest! {
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        read_resolve(&text);
    }

    #[test]
    fn mutated_driver_lines_never_panic(picks in proptest::collection::vec(0usize..4, 1..12), at in 0usize..200, ch in proptest::char::any()) {
        let mut text: String = picks.iter().map(|&k| format!("{}\n", LINES[k])).collect();
        let k = text.char_indices().nth(at % text.chars().count()).map_or(0, |(i, _)| i);
        text.insert(k, ch);
        read_resolve(&text);
    }
}
