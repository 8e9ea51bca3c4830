//! Flying study jobs: one job in, one [`StudyRow`] out (and, for traced jobs, the log).
use quadgain_control::log::FlightLog;
use quadgain_control::regulator::Regulator;
use quadgain_control::{ControlError, ControllerKind};
use quadgain_sim::Perturbation;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{analysis, FlightJob, Part};
use crate::error::EnvError;
use crate::eval::{self, EvalRow};

/// A fresh regulator for one run of a controller (`hybrid` needs a network; the fixed-gain
/// controllers get `alpha = 0`). Called once per flight (and once more for the calm twin).
pub type StudyRegulators<'a> = &'a (dyn Fn(ControllerKind) -> Result<Box<dyn Regulator>, ControlError> + Sync);

/// The logs of the traced jobs, as `(job id, log)` in job order.
pub type Traces = Vec<(String, FlightLog)>;

/// One flown job: the evaluation row plus the job's id, part and coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    /// the job's id
    pub id: String,
    /// the job's part
    pub part: Part,
    /// sweep coordinate: factor on the base scenario's `intensity_scale`
    pub intensity: Option<f64>,
    /// Monte Carlo coordinate: the drawn parameter factors
    pub perturbation: Option<Perturbation>,
    /// Monte Carlo coordinate: the draw's index
    pub draw: Option<u64>,
    /// AQB coordinate: the draw (rotor efficiencies, payload, wind)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aqb: Option<super::AqbDraw>,
    /// Monte Carlo region: torque effectiveness `k_f / J` of the draw (relative to the model's;
    /// [`analysis::torque_effectiveness`])
    #[serde(default)]
    pub torque_effectiveness: Option<f64>,
    /// Monte Carlo region: thrust effectiveness `k_f / m` of the draw
    /// ([`analysis::thrust_effectiveness`])
    #[serde(default)]
    pub thrust_effectiveness: Option<f64>,
    /// the evaluation (fields as `quadgain compare --json`)
    #[serde(flatten)]
    pub eval: EvalRow,
}

/// Fly one job.
///
/// # Errors
/// An unknown controller, a path that cannot be built, a regulator or loop error. A flight
/// that crashes is not an error: its row has `success: false`.
pub fn fly_job(job: &FlightJob, regulators: StudyRegulators<'_>) -> Result<StudyRow, EnvError> {
    fly_job_traced(job, regulators).map(|(row, _)| row)
}

/// Fly one job and return its log too (for the figures' traces).
///
/// # Errors
/// As [`fly_job`].
pub fn fly_job_traced(job: &FlightJob, regulators: StudyRegulators<'_>) -> Result<(StudyRow, FlightLog), EnvError> {
    let kind = ControllerKind::from_name(&job.controller)?;
    let path = crate::cache::path(&job.scenario)?;
    let factory = || regulators(kind);
    let (eval, log) = eval::evaluate_with(&job.scenario, path, kind, job.seed, &factory, job.calm_twin)?;
    let row = StudyRow {
        id: job.id.clone(),
        part: job.part,
        intensity: job.intensity,
        perturbation: job.perturbation,
        draw: job.draw,
        aqb: job.aqb,
        torque_effectiveness: job.perturbation.as_ref().map(analysis::torque_effectiveness),
        thrust_effectiveness: job.perturbation.as_ref().map(analysis::thrust_effectiveness),
        eval,
    };
    Ok((row, log))
}

/// Fly `jobs` in parallel (on the current rayon pool) and return the rows in job order, with
/// the logs of the jobs marked `trace`. `progress` is called once per finished job.
///
/// # Errors
/// The first job's error, in job order.
pub fn fly_jobs(
    jobs: &[FlightJob],
    regulators: StudyRegulators<'_>,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<StudyRow>, Traces), EnvError> {
    let results: Vec<Result<(StudyRow, Option<FlightLog>), EnvError>> = jobs
        .par_iter()
        .map(|job| {
            let r = fly_job_traced(job, regulators).map(|(row, log)| (row, job.trace.then_some(log)));
            progress();
            r
        })
        .collect();
    let mut rows = Vec::with_capacity(jobs.len());
    let mut traces = Vec::new();
    for r in results {
        let (row, log) = r?;
        if let Some(log) = log {
            traces.push((row.id.clone(), log));
        }
        rows.push(row);
    }
    Ok((rows, traces))
}
