//! Planner options from Python keyword arguments: every field of `ScroogeOptions` and
//! `DnfOptions` by its Rust name, defaults the crates' own, unknown names refused.

use planner::instrument::Planner;
use planner::model::waveform::MAX_SEGMENTS;
use planner::planners::dnf::DnfOptions;
use planner::planners::scrooge::ScroogeOptions;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One planner's options.
pub enum Options {
    Scrooge(ScroogeOptions),
    Dnf(DnfOptions),
}

const SCROOGE: &[&str] = &[
    "markov",
    "rounds",
    "max_segments",
    "rescue_reserve",
    "evade_after",
    "evade_for",
    "urgency_slack",
];
const DNF: &[&str] = &[
    "lambda_attract",
    "lambda_repel",
    "d_on",
    "d_safe",
    "pincer",
    "tiptoe_segments",
    "tiptoe_rung",
    "max_segments",
    "attraction",
    "evade_after",
    "evade_for",
    "beta_lead",
    "start_slack",
];

/// The option names of a planner.
pub fn names(planner: Planner) -> &'static [&'static str] {
    match planner {
        Planner::Scrooge => SCROOGE,
        Planner::Dnf => DNF,
    }
}

fn get<'py, T: FromPyObjectOwned<'py>>(
    d: &Bound<'py, PyDict>,
    key: &str,
    into: &mut T,
) -> PyResult<()> {
    if let Some(v) = d.get_item(key)? {
        *into = v
            .extract::<T>()
            .map_err(Into::<PyErr>::into)
            .map_err(|e| PyTypeError::new_err(format!("planner option {key}: {e}")))?;
    }
    Ok(())
}

fn max_segments(n: usize) -> PyResult<()> {
    if (1..=MAX_SEGMENTS).contains(&n) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "planner option max_segments {n}: give 1..={MAX_SEGMENTS}"
        )))
    }
}

/// The options of `planner` from `given` (None: the defaults), with `seed`.
pub fn parse(planner: Planner, seed: u64, given: Option<&Bound<'_, PyDict>>) -> PyResult<Options> {
    if let Some(d) = given {
        for k in d.keys() {
            let k: String = k.extract()?;
            if !names(planner).contains(&k.as_str()) {
                return Err(PyTypeError::new_err(format!(
                    "{planner} has no option {k:?}; its options are {}",
                    names(planner).join(", ")
                )));
            }
        }
    }
    let empty = given.is_none();
    match planner {
        Planner::Scrooge => {
            let mut o = ScroogeOptions {
                seed,
                ..ScroogeOptions::default()
            };
            if let (false, Some(d)) = (empty, given) {
                get(d, "markov", &mut o.markov)?;
                get(d, "rounds", &mut o.rounds)?;
                get(d, "max_segments", &mut o.max_segments)?;
                get(d, "rescue_reserve", &mut o.rescue_reserve)?;
                get(d, "evade_after", &mut o.evade_after)?;
                get(d, "evade_for", &mut o.evade_for)?;
                get(d, "urgency_slack", &mut o.urgency_slack)?;
            }
            max_segments(o.max_segments)?;
            if let Some(g) = o.markov.filter(|g| !(0.0..=1.0).contains(g)) {
                return Err(PyValueError::new_err(format!(
                    "planner option markov {g}: a probability, 0..=1 (or None: greedy)"
                )));
            }
            if o.rounds == 0 {
                return Err(PyValueError::new_err("planner option rounds: at least 1"));
            }
            if o.rescue_reserve >= o.max_segments {
                return Err(PyValueError::new_err(format!(
                    "planner option rescue_reserve {}: must be less than max_segments {}",
                    o.rescue_reserve, o.max_segments
                )));
            }
            Ok(Options::Scrooge(o))
        }
        Planner::Dnf => {
            let mut o = DnfOptions::default();
            if let (false, Some(d)) = (empty, given) {
                get(d, "lambda_attract", &mut o.lambda_attract)?;
                get(d, "lambda_repel", &mut o.lambda_repel)?;
                get(d, "d_on", &mut o.d_on)?;
                get(d, "d_safe", &mut o.d_safe)?;
                get(d, "pincer", &mut o.pincer)?;
                get(d, "tiptoe_segments", &mut o.tiptoe_segments)?;
                get(d, "tiptoe_rung", &mut o.tiptoe_rung)?;
                get(d, "max_segments", &mut o.max_segments)?;
                get(d, "attraction", &mut o.attraction)?;
                get(d, "evade_after", &mut o.evade_after)?;
                get(d, "evade_for", &mut o.evade_for)?;
                get(d, "beta_lead", &mut o.beta_lead)?;
                get(d, "start_slack", &mut o.start_slack)?;
            }
            max_segments(o.max_segments)?;
            for (k, v) in [
                ("lambda_attract", o.lambda_attract),
                ("lambda_repel", o.lambda_repel),
                ("d_on", o.d_on),
                ("d_safe", o.d_safe),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(PyValueError::new_err(format!(
                        "planner option {k} {v}: give a finite value ≥ 0"
                    )));
                }
            }
            if o.d_safe >= o.d_on {
                return Err(PyValueError::new_err(format!(
                    "planner option d_safe {} must be less than d_on {}",
                    o.d_safe, o.d_on
                )));
            }
            Ok(Options::Dnf(o))
        }
    }
}
