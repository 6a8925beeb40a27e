//! The scenario report a person reads (`fps scenario --report DIR`): the outcome as
//! JSON with every FPU by its layout id and, since scenario files name driver ids, the
//! driver id beside it ([`crate::report::ids`]).

use serde_json::{Value, json};

use crate::report::ids::{self, FpuRef};
use crate::scenario::Outcome;
use crate::setup::Instrument;

/// What the numbers mean, written into the report itself.
pub const NUMBERING: &str = "fpu: layout id (as in the layout file and the pictures); driver: driver id (0-based, as scenario files name FPUs)";

/// The report JSON of `o`, run on `inst`.
pub fn json(inst: &Instrument, o: &Outcome) -> Value {
    let l = &inst.layout;
    let refs = |v: &[usize]| -> Value { json!(ids::all(l, v)) };
    let mut v = serde_json::to_value(o).unwrap_or(Value::Null);
    let Value::Object(m) = &mut v else {
        return v;
    };
    m.insert("fpu_numbering".into(), json!(NUMBERING));
    m.insert("named".into(), refs(&o.named));
    m.insert("database_mismatches".into(), refs(&o.database_mismatches));
    m.insert(
        "metrology_corrected".into(),
        json!(
            o.metrology_corrected
                .iter()
                .map(|&f| ids::of(l, f))
                .collect::<Vec<FpuRef>>()
        ),
    );
    m.insert(
        "not_safe".into(),
        json!(
            o.not_safe
                .iter()
                .map(|(f, at)| {
                    let r = ids::of(l, *f);
                    json!({
                        "fpu": r.fpu,
                        "driver": r.driver,
                        "steps": at,
                        "position": crate::report::words::steps(*at),
                    })
                })
                .collect::<Vec<Value>>()
        ),
    );
    if let Some(r) = &o.restart {
        m.insert("restart".into(), json!(ids::StartIds::of(l, r)));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_fpus_carry_both_numbers() {
        let inst = Instrument::load(None).unwrap();
        let o = Outcome {
            named: vec![0, 5],
            not_safe: vec![(5, [10, 2000])],
            ..Outcome::default()
        };
        let v = json(&inst, &o);
        let id5 = inst.layout.units[5].id;
        assert_eq!(v["named"][1]["fpu"], json!(id5));
        assert_eq!(v["named"][1]["driver"], json!(5));
        assert_eq!(v["not_safe"][0]["fpu"], json!(id5));
        assert!(
            v["not_safe"][0]["position"]
                .as_str()
                .unwrap()
                .contains("beta 2000 steps")
        );
        assert!(v["fpu_numbering"].as_str().unwrap().contains("layout id"));
    }
}
