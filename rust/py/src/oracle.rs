//! `oracle_episodes`, `default_distribution`, `default_oracle_settings`: the oracle label
//! generator of `quadgain_env::oracle` over episodes of `quadgain_env::distribution`, returning
//! numpy arrays (the GIL is released while it flies).
use std::path::PathBuf;
use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadgain_control::learned::LearnedRegulator;
use quadgain_control::regulator::Regulator;
use quadgain_control::{ControlError, FEATURES_PER_STEP};
use quadgain_env::distribution::{DistributionSpec, Episode, Split};
use quadgain_env::oracle::{run_episodes, Behaviour, OracleSettings};
use quadgain_env::EnvError;
use quadgain_nn::{export_paths, Transformer};

use crate::errors::{raise, IntoPy};

/// The default training distribution spec, as JSON.
#[pyfunction]
pub fn default_distribution(py: Python<'_>) -> PyResult<String> {
    serde_json::to_string(&DistributionSpec::default()).map_err(|e| raise(py, "ConfigError", e.to_string()))
}

/// The default oracle settings, as JSON.
#[pyfunction]
pub fn default_oracle_settings(py: Python<'_>) -> PyResult<String> {
    serde_json::to_string(&OracleSettings::default()).map_err(|e| raise(py, "ConfigError", e.to_string()))
}

fn episodes(spec: &DistributionSpec, split: &str, indices: &[u64]) -> Result<Vec<Episode>, EnvError> {
    if split == "nominal" {
        return indices.iter().map(|&i| spec.nominal_episode(i)).collect();
    }
    if split == "nominal_test" {
        return indices.iter().map(|&i| spec.nominal_test_episode(i)).collect();
    }
    let split = Split::parse(split)?;
    indices.iter().map(|&i| spec.episode(split, i)).collect()
}

/// Fly episodes `indices` of `split` (`train`, `validation`, `test`, `nominal` or
/// `nominal_test`, the test split's `EuRoC` paths flown nominally, for the test report) of the
/// distribution `distribution_json`, flown by `behaviour` (`oracle`, `zero` or `learner` with
/// the export `regulator`), labelled by the oracle `settings_json` when `label`.
#[pyfunction]
#[pyo3(signature = (distribution_json, split, indices, settings_json, num_threads, behaviour="oracle", regulator=None, label=true))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)] // Python keyword arguments; PyO3 extracts by value
pub fn oracle_episodes<'py>(
    py: Python<'py>,
    distribution_json: &str,
    split: &str,
    indices: Vec<u64>,
    settings_json: &str,
    num_threads: usize,
    behaviour: &str,
    regulator: Option<PathBuf>,
    label: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = DistributionSpec::from_json(distribution_json).py_err(py)?;
    let settings = OracleSettings::from_json(settings_json).py_err(py)?;
    let eps = episodes(&spec, split, &indices).py_err(py)?;
    let net = match (behaviour, regulator) {
        ("learner", Some(path)) => {
            let (weights, manifest) = export_paths(&path);
            Some(Arc::new(py.allow_threads(|| Transformer::load(&weights, &manifest)).py_err(py)?))
        }
        ("learner", None) => return Err(raise(py, "ConfigError", "behaviour `learner` needs `regulator`".into())),
        ("oracle" | "zero", None) => None,
        ("oracle" | "zero", Some(_)) => {
            return Err(raise(py, "ConfigError", format!("behaviour `{behaviour}` takes no `regulator`")))
        }
        _ => return Err(raise(py, "ConfigError", format!("unknown behaviour `{behaviour}`: use oracle, zero or learner"))),
    };
    let factory = |net: &Arc<Transformer>| -> Result<Box<dyn Regulator>, ControlError> {
        Ok(Box::new(LearnedRegulator::new(Arc::clone(net))?))
    };
    let learner = net.as_ref().map(|n| move || factory(n));
    let behaviour = match (&learner, behaviour) {
        (Some(f), _) => Behaviour::Learner(f),
        (None, "zero") => Behaviour::Zero,
        (None, _) => Behaviour::Oracle,
    };
    // episodes fly in chunks of a few per thread with the GIL released; Ctrl-C is checked
    // between chunks (KeyboardInterrupt), and results do not depend on the chunking
    let mut results = Vec::with_capacity(eps.len());
    for chunk in eps.chunks(num_threads.clamp(1, quadgain_env::MAX_NUM_THREADS).saturating_mul(2)) {
        results.extend(py.allow_threads(|| run_episodes(chunk, &settings, &behaviour, label, num_threads)).py_err(py)?);
        py.check_signals()?;
    }

    let window = quadgain_control::config_for(settings.controller).window;
    let n: usize = results.iter().map(|r| r.labels.len()).sum();
    let mut windows = Vec::with_capacity(n * window * FEATURES_PER_STEP);
    let (mut alpha_star, mut alpha_prev) = (Vec::with_capacity(n * 12), Vec::with_capacity(n * 12));
    let (mut cost_star, mut cost_zero, mut mse_star, mut mse_zero) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut episode, mut period) = (Vec::new(), Vec::new());
    for (e, r) in results.iter().enumerate() {
        for l in &r.labels {
            windows.extend_from_slice(&l.window);
            alpha_star.extend_from_slice(&l.alpha_star);
            alpha_prev.extend_from_slice(&l.alpha_prev);
            cost_star.push(l.cost_star);
            cost_zero.push(l.cost_zero);
            mse_star.push(l.mse_star);
            mse_zero.push(l.mse_zero);
            episode.push(e as u64);
            period.push(l.period);
        }
    }
    let d = PyDict::new(py);
    d.set_item("windows", PyArray1::from_vec(py, windows).reshape([n, window, FEATURES_PER_STEP])?)?;
    d.set_item("alpha_star", PyArray1::from_vec(py, alpha_star).reshape([n, 12])?)?;
    d.set_item("alpha_prev", PyArray1::from_vec(py, alpha_prev).reshape([n, 12])?)?;
    d.set_item("cost_star", PyArray1::from_vec(py, cost_star))?;
    d.set_item("cost_zero", PyArray1::from_vec(py, cost_zero))?;
    d.set_item("mse_star", PyArray1::from_vec(py, mse_star))?;
    d.set_item("mse_zero", PyArray1::from_vec(py, mse_zero))?;
    d.set_item("episode", PyArray1::from_vec(py, episode))?;
    d.set_item("period", PyArray1::from_vec(py, period))?;
    let perturbation: Vec<Vec<f64>> = eps
        .iter()
        .map(|e| vec![e.perturbation.mass_scale, e.perturbation.inertia_scale, e.perturbation.kf_scale, e.perturbation.km_scale])
        .collect();
    d.set_item("ep_perturbation", PyArray2::from_vec2(py, &perturbation).map_err(|e| raise(py, "ConfigError", e.to_string()))?)?;
    d.set_item("ep_index", PyArray1::from_vec(py, indices.clone()))?;
    d.set_item("ep_seed", PyArray1::from_vec(py, eps.iter().map(|e| e.seed).collect()))?;
    d.set_item("ep_scenario_id", PyArray1::from_vec(py, eps.iter().map(|e| e.scenario_id as u64).collect()))?;
    d.set_item("ep_scenario", eps.iter().map(|e| e.scenario.name.clone()).collect::<Vec<_>>())?;
    let scenario_json: Vec<String> =
        eps.iter().map(|e| e.scenario.to_json_string()).collect::<Result<_, _>>().map_err(|e| raise(py, "ConfigError", e.to_string()))?;
    d.set_item("ep_scenario_json", scenario_json)?;
    d.set_item("ep_wind_scale", PyArray1::from_vec(py, eps.iter().map(|e| e.wind_scale).collect()))?;
    d.set_item("ep_fault_efficiency", PyArray1::from_vec(py, eps.iter().map(|e| e.fault_efficiency).collect()))?;
    d.set_item("ep_rmse_m", PyArray1::from_vec(py, results.iter().map(|r| r.rmse_m).collect()))?;
    d.set_item("ep_crashed", PyArray1::from_vec(py, results.iter().map(|r| r.crashed).collect()))?;
    d.set_item("ep_periods", PyArray1::from_vec(py, results.iter().map(|r| r.periods).collect()))?;
    Ok(d)
}
