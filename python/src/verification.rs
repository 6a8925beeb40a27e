//! `Verification`: the independent verifier's report (exact contact test, travel limits,
//! motor rules, outcome labels), with FPUs by unit id, and the `PlanRejected` it raises.

use std::sync::Arc;

use planner::check::verify::Report;
use planner::instrument::Instrument;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{PlanRejected, with_attrs};

/// Findings listed in full in an error message; the rest are counted.
const LISTED: usize = 5;

/// What verification found about a move.
#[pyclass(module = "moons_fps", frozen)]
pub struct Verification {
    pub report: Report,
    pub inst: Arc<Instrument>,
    pub segments: usize,
}

impl Verification {
    fn id(&self, i: usize) -> u32 {
        self.inst.layout.units.get(i).map_or(u32::MAX, |u| u.id)
    }

    /// Every finding in words, naming FPUs (unit ids) and segments.
    pub fn findings(&self) -> Vec<String> {
        let r = &self.report;
        let mut out = Vec::new();
        for c in &r.collisions {
            out.push(format!(
                "collision: FPUs {} and {} in segment {} at {:.2}",
                self.id(c.a),
                self.id(c.b),
                c.segment,
                c.at
            ));
        }
        for (i, k) in &r.limits {
            let a = &self.inst.verifier.arms()[*i];
            out.push(format!(
                "limit breach: FPU {} leaves {} (alpha {:.1}..{:.1}°, beta {:.1}..{:.1}°) after segment {k}",
                self.id(*i),
                self.inst.ranges.name(),
                a.alpha_limits.0,
                a.alpha_limits.1,
                a.beta_limits.0,
                a.beta_limits.1
            ));
        }
        for (i, v) in &r.rules {
            out.push(format!(
                "motor rule {:?}: FPU {} segment {} {}",
                v.rule,
                self.id(*i),
                v.segment,
                if v.arm == 0 { "alpha" } else { "beta" }
            ));
        }
        for (i, why) in &r.outcomes {
            out.push(format!("outcome: FPU {} {why}", self.id(*i)));
        }
        if let Some(s) = &r.shape {
            out.push(format!("shape: {s}"));
        }
        out
    }

    /// The summary line of a failed verification: the first findings and a count.
    pub fn message(&self) -> String {
        let f = self.findings();
        let mut m = format!(
            "the move failed independent verification ({} findings): {}",
            f.len(),
            f.iter()
                .take(LISTED)
                .cloned()
                .collect::<Vec<_>>()
                .join("; ")
        );
        if f.len() > LISTED {
            m.push_str(&format!("; and {} more", f.len() - LISTED));
        }
        m
    }

    /// A `PlanRejected` carrying this report as its `verification` attribute.
    pub fn rejected(self, py: Python<'_>) -> PyErr {
        let message = self.message();
        with_attrs::<PlanRejected>(py, message, |e| e.setattr("verification", self))
    }
}

#[pymethods]
impl Verification {
    /// True when the move is free of contact, within limits, obeys both rule sets and
    /// every outcome label is true.
    #[getter]
    fn ok(&self) -> bool {
        self.report.ok()
    }

    fn __bool__(&self) -> bool {
        self.report.ok()
    }

    /// Segments of the move verified.
    #[getter]
    fn segments(&self) -> usize {
        self.segments
    }

    /// Collisions: dicts with fpus (two unit ids), segment and at (0..1 within it).
    #[getter]
    fn collisions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for c in &self.report.collisions {
            let d = PyDict::new(py);
            d.set_item("fpus", (self.id(c.a), self.id(c.b)))?;
            d.set_item("segment", c.segment)?;
            d.set_item("at", c.at)?;
            l.append(d)?;
        }
        Ok(l)
    }

    /// Limit breaches: dicts with fpu (unit id) and segment.
    #[getter]
    fn limit_breaches<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for (i, k) in &self.report.limits {
            let d = PyDict::new(py);
            d.set_item("fpu", self.id(*i))?;
            d.set_item("segment", *k)?;
            l.append(d)?;
        }
        Ok(l)
    }

    /// Motor rule violations: dicts with fpu, segment, arm ("alpha"/"beta") and rule.
    #[getter]
    fn rule_violations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for (i, v) in &self.report.rules {
            let d = PyDict::new(py);
            d.set_item("fpu", self.id(*i))?;
            d.set_item("segment", v.segment)?;
            d.set_item("arm", if v.arm == 0 { "alpha" } else { "beta" })?;
            d.set_item("rule", format!("{:?}", v.rule))?;
            l.append(d)?;
        }
        Ok(l)
    }

    /// Outcome labels the move does not bear out: dicts with fpu and why.
    #[getter]
    fn false_outcomes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for (i, why) in &self.report.outcomes {
            let d = PyDict::new(py);
            d.set_item("fpu", self.id(*i))?;
            d.set_item("why", why)?;
            l.append(d)?;
        }
        Ok(l)
    }

    /// A malformed move (ragged waveforms, too many segments), in words.
    #[getter]
    fn shape(&self) -> Option<String> {
        self.report.shape.clone()
    }

    /// Every finding in words.
    #[getter]
    fn findings_text(&self) -> Vec<String> {
        self.findings()
    }

    /// Raises PlanRejected (naming FPUs and segments) unless the move verified.
    fn raise_for_failure(&self, py: Python<'_>) -> PyResult<()> {
        if self.report.ok() {
            return Ok(());
        }
        Err(Verification {
            report: self.report.clone(),
            inst: self.inst.clone(),
            segments: self.segments,
        }
        .rejected(py))
    }

    fn __repr__(&self) -> String {
        if self.report.ok() {
            format!("Verification(ok, {} segments)", self.segments)
        } else {
            format!("Verification({})", self.message())
        }
    }
}
