//! For every refusal, the command that gets out of it: what a person at the console
//! types next. The controller says what is wrong in its own terms; these hints name the
//! `fps` commands.

use controller::control::ControlError;
use controller::fps::Refusal;

/// How UNKNOWN FPUs become KNOWN again.
pub const MEASURE: &str = "measure them with the metrology camera: `fps recover --gateways … --db … --metrology HOST:PORT` (`fps sim` serves its camera on the port after its gateways', 4703 by default, and prints it); FPUs only new to the database on a grid at its power-on datum may instead be adopted: `fps calibrate … --adopt-counts`";

/// The hint when only some FPUs of a layout of `fpus` answer (`silent` do not): a grid
/// served with fewer FPUs (`fps sim --fpus N`) needs the same `--fpus N` on the command
/// that talks to it. None when every FPU answers, or none does (then the gateways
/// themselves are the question).
pub fn smaller_grid(fpus: usize, silent: usize) -> Option<String> {
    let answering = fpus.checked_sub(silent)?;
    (silent > 0 && answering > 0).then(|| {
        format!(
            "the gateways answer for {answering} of the layout's {fpus} FPUs: if the grid is that small (`fps sim --fpus {answering}`), give `--fpus {answering}`; otherwise the {silent} silent FPUs need their power back"
        )
    })
}

/// The hint for a controller error, if there is one.
pub fn hint(e: &ControlError) -> Option<String> {
    match e {
        ControlError::Refused(r) => Some(for_refusal(r).to_string()),
        ControlError::TooFarForDatum { .. } => {
            Some("`fps recover` moves every FPU near the datum first".into())
        }
        ControlError::DatumBlocked(b) => Some(format!(
            "an FPU locked by mistake goes back into service with `fps fpu --gateways … --fpu {} unlock` (then `fps recover` folds it to SAFE); one that does not answer needs its power back; otherwise `fps recover` moves FPU {} near its datum by a verified path first",
            b.obstacle, b.fpu
        )),
        ControlError::StillColliding(fpu) => Some(format!(
            "this needs an engineer: `fps fpu --gateways … --fpu {fpu} free-beta cw` (or `acw`) one step at a time while watching the FPU, then `fps recover`"
        )),
        ControlError::Camera(_) => Some(
            "check the camera's address (`fps sim` prints `metrology camera listening on …`) and that it serves this grid".into(),
        ),
        _ => None,
    }
}

fn for_refusal(r: &Refusal) -> &'static str {
    match r.needs {
        "KNOWN" => MEASURE,
        "SAFE" => "`fps recover` moves every FPU to SAFE (then finds the datum)",
        "INITIALISED" => "`fps recover` finds the datum of every FPU",
        "CAN CALIBRATE" => "`fps recover` brings every FPU to the datum, all alike",
        "CAN REVERSE" => "there is no executed move to play backwards: run a move first",
        _ => "`fps status` says what each FPU needs",
    }
}

/// `e` with its hint: "…: the system is not KNOWN — measure them …".
pub fn explain(phase: &str, e: &ControlError) -> String {
    match hint(e) {
        Some(h) => format!("{phase}: {e} — {h}"),
        None => format!("{phase}: {e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::fps::Operation;

    #[test]
    fn every_refusal_names_a_command_or_what_is_missing() {
        for needs in ["KNOWN", "SAFE", "INITIALISED", "CAN CALIBRATE"] {
            let e = ControlError::Refused(Refusal {
                operation: Operation::Move,
                needs,
            });
            assert!(
                explain("x", &e).contains("`fps "),
                "{needs}: {}",
                explain("x", &e)
            );
        }
    }
}
