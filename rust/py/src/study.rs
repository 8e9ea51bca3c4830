//! `study_plan`, `fly_study_jobs`, `write_study_report`: the study of `quadgain_env::study`
//! as JSON strings (a job or a row per string), so a driver (the CLI, a Ray cluster) can split
//! the jobs any way and still get identical rows. The GIL is released while jobs fly.
use std::path::PathBuf;

use pyo3::prelude::*;
use quadgain_control::regulators::RegulatorSource;
use quadgain_control::ControllerKind;
use quadgain_env::study::{self, FlightJob, StudyRow, StudySpec};

use quadgain_env::output::OutputFolder;

use crate::errors::{output as output_err, raise, study as study_err, IntoPy};

/// The jobs of a study spec (`spec_json`; `None`: the built-in default, or the quick preset
/// when `quick`), one JSON string per job, in plan order.
#[pyfunction]
#[pyo3(signature = (spec_json=None, quick=false))]
pub fn study_plan(py: Python<'_>, spec_json: Option<&str>, quick: bool) -> PyResult<Vec<String>> {
    let spec = match spec_json {
        Some(text) => StudySpec::from_json_str(text, "spec_json").map_err(|e| study_err(py, &e))?,
        None if quick => StudySpec::quick(),
        None => StudySpec::default(),
    };
    let jobs = py.allow_threads(|| spec.plan()).map_err(|e| study_err(py, &e))?;
    jobs.iter().map(|j| serde_json::to_string(j).map_err(|e| raise(py, "ConfigError", e.to_string()))).collect()
}

/// Jobs flown per thread between two checks for Ctrl-C in [`fly_study_jobs`].
const SIGNAL_CHUNK_PER_THREAD: usize = 2;

/// Fly `jobs` (JSON strings from `study_plan`) on `threads` threads, with the exported
/// `regulator` for the adaptive controllers (`None`: the shipped regulator, as the binary);
/// returns one JSON row per job, in job order, each carrying its `id`. Ctrl-C raises
/// `KeyboardInterrupt` after the flights in progress (a few per thread).
#[pyfunction]
#[pyo3(signature = (jobs, regulator=None, threads=1))]
#[allow(clippy::needless_pass_by_value)] // PyO3 extracts by value
pub fn fly_study_jobs(py: Python<'_>, jobs: Vec<String>, regulator: Option<PathBuf>, threads: usize) -> PyResult<Vec<String>> {
    if threads == 0 || threads > quadgain_env::MAX_NUM_THREADS {
        return Err(raise(py, "ConfigError", format!("threads = {threads}: must be in 1..={}", quadgain_env::MAX_NUM_THREADS)));
    }
    let parsed: Vec<FlightJob> = jobs
        .iter()
        .enumerate()
        .map(|(i, j)| serde_json::from_str(j).map_err(|e| raise(py, "ConfigError", format!("jobs[{i}]: {e}"))))
        .collect::<PyResult<_>>()?;
    let source = py.allow_threads(|| RegulatorSource::load(regulator.as_deref())).py_err(py)?;
    let make = |kind: ControllerKind| source.make(kind);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| raise(py, "ConfigError", e.to_string()))?;
    // The jobs fly in chunks of a few per thread with the GIL released; between chunks the
    // signals are checked, so Ctrl-C stops the call (KeyboardInterrupt) after at most one
    // chunk rather than after every flight. Rows do not depend on the chunking.
    let mut rows = Vec::with_capacity(parsed.len());
    for chunk in parsed.chunks(threads.saturating_mul(SIGNAL_CHUNK_PER_THREAD)) {
        rows.extend(py.allow_threads(|| pool.install(|| study::fly_jobs(chunk, &make, &|| {}))).py_err(py)?.0);
        py.check_signals()?;
    }
    rows.iter().map(|r| serde_json::to_string(r).map_err(|e| raise(py, "ConfigError", e.to_string()))).collect()
}

/// Write the report of `rows` (JSON strings from `fly_study_jobs`, any order of any split)
/// into `out_dir`: `rows.json` and the Markdown tables (no traces: those come from the CLI).
/// The folder is locked while writing (a busy one raises `OutputError`), every file is written
/// atomically and none may replace a file of `inputs` (the spec, scenario files, ...).
#[pyfunction]
#[pyo3(signature = (rows, out_dir, inputs=Vec::new()))]
#[allow(clippy::needless_pass_by_value)] // PyO3 extracts by value
pub fn write_study_report(py: Python<'_>, rows: Vec<String>, out_dir: PathBuf, inputs: Vec<PathBuf>) -> PyResult<()> {
    let parsed: Vec<StudyRow> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| serde_json::from_str(r).map_err(|e| raise(py, "ConfigError", format!("rows[{i}]: {e}"))))
        .collect::<PyResult<_>>()?;
    if parsed.is_empty() {
        return Err(raise(py, "ConfigError", "rows is empty: a study report needs at least one flown row".into()));
    }
    py.allow_threads(|| {
        let out = OutputFolder::lock(&out_dir, &inputs)?;
        study::write_report(&parsed, &[], &out)
    })
    .map_err(|e| output_err(py, &e))?;
    Ok(())
}
