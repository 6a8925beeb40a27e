//! The session's gearbox calibration tables (seed §5.2): taken from the status database,
//! measured at the start of the session with the camera, or ignored
//! ([`super::Tables`]). Once the controller holds them, every target it plans for is
//! turned into the counts that truly put the fibre there, and the verifier judges
//! "reached" with them.

use std::sync::Arc;

use controller::control::tables::TablePlan;
use serde::Serialize;

use super::session::Session;
use super::{ObserveError, Tables, fail, secs};

/// What the session's tables are.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TablesUsed {
    /// FPUs with a table.
    pub fpus: usize,
    /// Whether they were measured in this session (else: from the database, or none).
    pub measured: bool,
    /// The worst fit residual of the tables measured (deg, alpha and beta).
    pub worst_residual_deg: Option<[f64; 2]>,
    /// Movers left without a table by the measurement.
    pub unmeasured: usize,
    /// Driver-clock time of the measurement (s).
    pub measure_s: f64,
}

impl TablesUsed {
    /// One line for a report: how many FPUs have a table, and where it came from.
    pub fn line(&self) -> String {
        match (self.fpus, self.measured, self.worst_residual_deg) {
            (0, _, _) => "calibration tables: none (targets turned into counts nominally)".into(),
            (n, true, Some([a, b])) => format!(
                "calibration tables: {n} FPUs measured ({} left without), worst fit residual alpha {a:.3}°, beta {b:.3}°, {:.0} s",
                self.unmeasured, self.measure_s
            ),
            (n, _, _) => format!("calibration tables: {n} FPUs, from the status database"),
        }
    }
}

impl Tables {
    /// The words `stored`, `measure` (with the default [`TablePlan`]) and `ignore`.
    pub fn parse(word: &str) -> Result<Tables, String> {
        match word {
            "stored" => Ok(Tables::Stored),
            "measure" => Ok(Tables::Measure(TablePlan::default())),
            "ignore" => Ok(Tables::Ignore),
            other => Err(format!("`{other}` is not stored, measure or ignore")),
        }
    }
}

impl Session {
    /// Applies `tables` to the controller: nothing to do for the database's own, none
    /// kept for [`Tables::Ignore`], measured (the grid initialised first) for
    /// [`Tables::Measure`].
    pub async fn take_tables(&mut self, tables: &Tables) -> Result<TablesUsed, ObserveError> {
        match tables {
            Tables::Stored => Ok(TablesUsed {
                fpus: self.c.use_stored_tables().map_err(fail(
                    "calibration tables",
                    &self.c.instrument.layout.clone(),
                ))?,
                ..TablesUsed::default()
            }),
            Tables::Ignore => {
                let none = self
                    .c
                    .instrument
                    .with_tables(Vec::new())
                    .map_err(ObserveError::new)?;
                self.c.instrument = Arc::new(none);
                Ok(TablesUsed::default())
            }
            Tables::Measure(plan) => self.measure_tables(plan).await,
        }
    }

    async fn measure_tables(&mut self, plan: &TablePlan) -> Result<TablesUsed, ObserveError> {
        let inst = self.c.instrument.clone();
        let Some(eye) = self.eye.as_mut() else {
            return Err(ObserveError::new(
                "calibration tables are measured with the metrology camera: give --metrology HOST:PORT",
            ));
        };
        let t = self.c.driver.now_ms();
        self.c
            .initialise()
            .await
            .map_err(fail("initialise", &inst.layout))?;
        let plan = TablePlan {
            at_s: secs(self.c.driver.now_ms()),
            ..plan.clone()
        };
        let report = self
            .c
            .calibrate_tables(eye, &plan)
            .await
            .map_err(fail("calibration tables", &inst.layout))?;
        let worst = |arm: usize| {
            report
                .tables
                .iter()
                .map(|t| t.residual_rms_deg[arm])
                .fold(0.0, f64::max)
        };
        Ok(TablesUsed {
            fpus: self.c.instrument.calibrated(),
            measured: true,
            worst_residual_deg: (!report.tables.is_empty()).then(|| [worst(0), worst(1)]),
            unmeasured: report.unmeasured.len(),
            measure_s: secs(self.c.driver.now_ms() - t),
        })
    }
}
