//! One observation of a session, in the phases a night runs apart (seed §4.1, Figure 12):
//! **arrive** (home first if the FPUs are away, initialise, plan the targets or take a
//! path file planned earlier, the verified move), **adjust** (a metrology measurement,
//! then correction rounds towards the targets, which may have drifted since), and **go
//! home** (over every move executed since the FPUs left, verified from where they are).

use controller::metrology::Averaged;
use focal_plane::Point;
use focal_plane::layout::Layout;
use focal_plane::metrology::Sighting;
use focal_plane::targets::TargetSet;
use planner::check::pathfile::PathFile;
use planner::{Plan, Problem};
use serde::Serialize;

use super::accuracy::{Metrology, seen_from, targets_reached, truly_from};
use super::session::{Away, Session};
use super::{ObserveError, ObserveOptions, Phases, fail, secs};

/// Where an observation takes the FPUs.
#[derive(Debug, Clone, Copy)]
pub enum Arrival<'a> {
    /// A target set, planned in the session from where the FPUs are.
    Targets(&'a TargetSet),
    /// A path file planned earlier (`fps plan`, the Python package, a survey): checked
    /// against the grid as the controller finds it and verified again before it runs.
    Planned(&'a PathFile),
}

/// What one observation of a session did.
#[derive(Debug, Clone)]
pub struct Cycle {
    /// Driver-clock time of its phases (`initialise` and `total` are the session's).
    pub phases: Phases,
    /// What the camera saw after the move (with a camera).
    pub metrology: Option<Metrology>,
    /// What it saw after each correction move, in order.
    pub corrected: Vec<Correction>,
    /// FPUs at step counts 0 / 0 after the reverse move.
    pub back_at_datum: usize,
    /// The controller's journal lines since the previous observation (taken out of the
    /// controller, so that a long session does not keep every line of the night).
    pub journal: Vec<String>,
    /// The planning problem.
    pub problem: Problem,
    /// The verified plan.
    pub plan: Plan,
}

/// How the FPUs got to their targets.
#[derive(Debug, Clone)]
pub struct Arrived {
    /// Driver-clock time of the way home before (if they were away), the datum, the
    /// upload and the move (s).
    pub phases: Phases,
    /// The planning problem (for a path file: the one it states).
    pub problem: Problem,
    /// The verified plan.
    pub plan: Plan,
}

/// What the camera saw at the targets, and each correction round after it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Adjusted {
    /// The measurement before any correction (with a camera).
    pub metrology: Option<Metrology>,
    /// Each correction round, in order.
    pub corrected: Vec<Correction>,
}

/// One round of corrections, as it went.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Correction {
    /// FPUs corrected.
    pub corrected: usize,
    /// FPUs whose correction was refused as too large (layout ids, distance in µm).
    pub too_large: Vec<(u32, f64)>,
    /// FPUs that could not be corrected: out of their travel range there, or unseen
    /// (layout ids, measured distance in µm; NaN when unseen).
    pub uncorrectable: Vec<(u32, f64)>,
    /// Driver-clock time of the correction's upload and move (s).
    pub move_s: f64,
    /// What the camera saw after it.
    pub metrology: Metrology,
    /// Wall time of the round (s): computing, verifying, uploading and simulating the
    /// move, and the measurement after it (an upper bound of compute + verify).
    pub wall_s: f64,
}

impl Session {
    /// One observation: arrive, adjust, go home.
    pub async fn observe(
        &mut self,
        to: Arrival<'_>,
        options: &ObserveOptions,
        seed: u64,
    ) -> Result<Cycle, ObserveError> {
        let arrived = self.arrive(to, options, seed).await?;
        let adjusted = self.adjust(options, None).await?;
        let mut phases = arrived.phases;
        phases.reverse += self.go_home().await?;
        let back_at_datum = self.c.positions().iter().filter(|p| **p == [0, 0]).count();
        Ok(Cycle {
            phases,
            metrology: adjusted.metrology,
            corrected: adjusted.corrected,
            back_at_datum,
            journal: std::mem::take(&mut self.c.journal),
            problem: arrived.problem,
            plan: arrived.plan,
        })
    }

    /// Takes the FPUs to `to`: home first if they are away, then initialise (the datum),
    /// plan (planner seed `seed`) within the database's per-FPU limits or check the path
    /// file against the grid, and the verified move.
    pub async fn arrive(
        &mut self,
        to: Arrival<'_>,
        options: &ObserveOptions,
        seed: u64,
    ) -> Result<Arrived, ObserveError> {
        let inst = self.c.instrument.clone();
        let layout = &inst.layout;
        let mut phases = Phases {
            reverse: self.go_home().await?,
            ..Phases::default()
        };
        let t = self.c.driver.now_ms();
        self.c
            .initialise()
            .await
            .map_err(fail("initialise", layout))?;
        phases.datum = secs(self.c.driver.now_ms() - t);
        let (problem, plan) = self.plan_for(to, options, seed)?;
        let moved = self
            .c
            .move_to(&plan.mv, "observation")
            .await
            .map_err(fail("observation move", layout))?;
        phases.upload = secs(moved.upload_ms);
        phases.execute = secs(moved.motion_ms);
        self.check_landed(layout, &problem, &plan)?;
        self.away = Some(Away {
            executed: vec![plan.mv.clone()],
            targets: targets_reached(&problem, &plan),
        });
        Ok(Arrived {
            phases,
            problem,
            plan,
        })
    }

    /// The problem and the verified plan of `to` from where the FPUs are.
    fn plan_for(
        &mut self,
        to: Arrival<'_>,
        options: &ObserveOptions,
        seed: u64,
    ) -> Result<(Problem, Plan), ObserveError> {
        let c = &self.c;
        let (problem, plan) = match to {
            Arrival::Targets(set) => {
                let problem = c.instrument.problem_at(set, &c.positions(), &c.fixed());
                if let Some(w) = &options.web {
                    w.set_goals(&problem.goals);
                }
                let spinner = options.progress.spinner("planning and verification");
                let plan = c
                    .instrument
                    .plan(&problem, options.planner, seed)
                    .map_err(|e| ObserveError::new(format!("planning: {e}")))?;
                spinner.finish();
                (problem, plan)
            }
            Arrival::Planned(file) => {
                let (problem, plan) =
                    super::preplanned::against(file, &c.instrument, &c.positions(), &c.fixed())
                        .map_err(|e| ObserveError::new(format!("path file: {e}")))?;
                if let Some(w) = &options.web {
                    w.set_goals(&problem.goals);
                }
                (problem, plan)
            }
        };
        Ok((problem, plan))
    }

    /// Every FPU's counts are where the plan ends.
    fn check_landed(
        &self,
        layout: &Layout,
        problem: &Problem,
        plan: &Plan,
    ) -> Result<(), ObserveError> {
        let net = plan.mv.net();
        let at = self.c.positions();
        for (f, (s, d)) in problem.start.iter().zip(&net).enumerate() {
            let planned = [s[0] + d[0], s[1] + d[1]];
            if at[f] != planned {
                return Err(ObserveError::new(format!(
                    "FPU {} is at {}; the plan ends at {}",
                    layout.units[f].id,
                    crate::report::words::steps(at[f]),
                    crate::report::words::steps(planned)
                )));
            }
        }
        Ok(())
    }

    /// The targets the FPUs are on (by layout index), when they are away from home.
    pub fn targets(&self) -> Option<&[Option<Point>]> {
        self.away.as_ref().map(|a| a.targets.as_slice())
    }

    /// At the targets: a metrology measurement, then `options.corrections` correction
    /// rounds, each from a fresh measurement, towards `drifted` (by layout index) when
    /// the targets have moved since the arrival (tracking), else the arrival's targets.
    /// Without a camera, or with the FPUs home, nothing is measured.
    pub async fn adjust(
        &mut self,
        options: &ObserveOptions,
        drifted: Option<&[Option<Point>]>,
    ) -> Result<Adjusted, ObserveError> {
        let layout = self.c.instrument.layout.clone();
        let Some(away) = &mut self.away else {
            return Ok(Adjusted::default());
        };
        if let Some(d) = drifted {
            away.targets = d.to_vec();
        }
        let targets = away.targets.clone();
        if self.eye.is_none() {
            return Ok(Adjusted::default());
        }
        let mut seen = self.metrology_check(&layout, options.exposures).await?;
        let mut adjusted = Adjusted {
            metrology: Some(self.judge(&seen, &targets, options.on_target_mm)),
            corrected: Vec::new(),
        };
        for _ in 0..options.corrections {
            let wall = std::time::Instant::now();
            let approach = self.approach();
            let round = self
                .c
                .correct(&targets, &seen, options.correction_limits, &approach)
                .await
                .map_err(fail("correction", &layout))?;
            seen = self.metrology_check(&layout, options.exposures).await?;
            let ids = |v: Vec<(usize, f64)>| -> Vec<(u32, f64)> {
                v.into_iter()
                    .map(|(f, d)| (layout.units[f].id, d * 1000.0))
                    .collect()
            };
            let unfit = round.uncorrectable();
            let mut r = Correction {
                corrected: round.corrected().len(),
                too_large: ids(round.too_large()),
                uncorrectable: ids(round
                    .adjustments
                    .iter()
                    .filter(|(f, _, _)| unfit.contains(f))
                    .map(|&(f, d, _)| (f, d))
                    .collect()),
                move_s: 0.0,
                metrology: self.judge(&seen, &targets, options.on_target_mm),
                wall_s: wall.elapsed().as_secs_f64(),
            };
            if let Some((mv, ran)) = round.motion {
                r.move_s = secs(ran.upload_ms + ran.motion_ms);
                if let Some(away) = &mut self.away {
                    away.executed.push(mv);
                }
            }
            adjusted.corrected.push(r);
        }
        Ok(adjusted)
    }

    /// The direction each arm last turned in, over the moves since the FPUs left home.
    fn approach(&self) -> Vec<[i8; 2]> {
        let mut way = vec![[0i8; 2]; self.c.positions().len()];
        for mv in self.away.iter().flat_map(|a| &a.executed) {
            for (w, d) in way.iter_mut().zip(mv.last_directions()) {
                for arm in 0..2 {
                    if d[arm] != 0 {
                        w[arm] = d[arm];
                    }
                }
            }
        }
        way
    }

    /// The way home over every move executed since the FPUs left it (nothing when they
    /// are home); the driver-clock time it took (s).
    pub async fn go_home(&mut self) -> Result<f64, ObserveError> {
        let Some(away) = self.away.take() else {
            return Ok(0.0);
        };
        let layout = self.c.instrument.layout.clone();
        let t = self.c.driver.now_ms();
        self.c
            .return_over(&away.executed)
            .await
            .map_err(fail("reverse", &layout))?;
        Ok(secs(self.c.driver.now_ms() - t))
    }

    /// A metrology measurement after a move (the mean of `exposures` exposures): lost
    /// steps stop the observation; what the camera saw of every FPU is returned.
    async fn metrology_check(
        &mut self,
        layout: &Layout,
        exposures: usize,
    ) -> Result<Vec<Option<Sighting>>, ObserveError> {
        let Some(eye) = &mut self.eye else {
            return Ok(Vec::new());
        };
        let mut camera = Averaged {
            camera: eye,
            exposures,
        };
        let (check, seen) = self
            .c
            .measure_exposed(&mut camera)
            .await
            .map_err(fail("metrology check", layout))?;
        if let Some(&(f, off)) = check.corrected.first() {
            return Err(ObserveError::new(format!(
                "metrology: {} FPUs are not where their counts say (first FPU {}, off by {} alpha and {} beta steps)",
                check.corrected.len(),
                crate::report::ids::layout_id(layout, f),
                off[0],
                off[1]
            )));
        }
        Ok(seen)
    }

    /// How far the fibres with targets are from them: as the camera saw them, and truly
    /// (the in-process simulator knows).
    fn judge(
        &self,
        seen: &[Option<Sighting>],
        targets: &[Option<Point>],
        on_target_mm: f64,
    ) -> Metrology {
        let mut m = seen_from(seen, targets, on_target_mm);
        if let Some(truth) = self.truth() {
            m.truth = truly_from(&truth, targets);
        }
        m
    }
}
