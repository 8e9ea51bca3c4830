//! `Env` and `BatchEnv`: thin wrappers over `quadgain_env` (env and batch).
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use quadgain_control::flight::{FlightStatus, StepInfo};
use quadgain_env::{AutoReset, BatchEnv, BatchOutput, Env, EnvConfig, EnvSnapshot, ResetOptions};
use quadgain_control::FEATURES_PER_STEP;

use crate::errors::{raise, IntoPy};

fn options(py: Python<'_>, json: Option<&str>) -> PyResult<ResetOptions> {
    match json {
        None => Ok(ResetOptions::default()),
        Some(text) => ResetOptions::from_json(text).py_err(py),
    }
}

fn crash_reason(info: &StepInfo) -> Option<&'static str> {
    match info.status {
        FlightStatus::Crashed(r) => Some(r.describe()),
        _ => None,
    }
}

fn status_name(info: &StepInfo) -> &'static str {
    match info.mpc_status {
        None => "not_run",
        Some(s) => s.as_str(),
    }
}

fn info_dict<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", info.t)?;
    d.set_item("position", info.p.to_vec())?;
    d.set_item("position_ref", info.p_ref.to_vec())?;
    d.set_item("position_error_m", info.position_error_m)?;
    d.set_item("mpc_status", status_name(info))?;
    d.set_item("mpc_solve_time_us", info.mpc_solve_time_us)?;
    d.set_item("mpc_fallback", info.mpc_fallback)?;
    d.set_item("mpc_fallbacks", info.mpc_fallbacks)?;
    d.set_item("chattering", info.chattering)?;
    d.set_item("control_increment", info.control_increment)?;
    d.set_item("alpha", info.alpha.to_vec())?;
    d.set_item("crash_reason", crash_reason(info))?;
    Ok(d)
}

/// One environment (see `quadgain.QuadgainEnv` for the documented Python face).
#[pyclass(name = "Env", module = "quadgain._core")]
pub struct PyEnv {
    inner: Env,
    obs: Vec<f32>,
}

impl PyEnv {
    fn observation<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.inner.write_observation(&mut self.obs).py_err(py)?;
        PyArray1::from_slice(py, &self.obs).reshape([self.inner.config().window, FEATURES_PER_STEP])
    }
}

// PyO3 extracts arguments by value (readonly array handles, `Vec`s).
#[allow(clippy::needless_pass_by_value)]
#[pymethods]
impl PyEnv {
    /// Build from a JSON `EnvConfig`, seeded `seed` (its first episode already started).
    #[new]
    fn new(py: Python<'_>, config_json: &str, seed: u64) -> PyResult<Self> {
        let config = EnvConfig::from_json(config_json).py_err(py)?;
        let inner = Env::new(config, seed).py_err(py)?;
        let obs = vec![0.0; inner.observation_len()];
        Ok(Self { inner, obs })
    }

    /// Start an episode with the core seed `seed` itself (as the CLI's `--seed`); returns the
    /// first observation `(W, 20)` float32.
    #[pyo3(signature = (seed, options_json=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64, options_json: Option<&str>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let opts = options(py, options_json)?;
        self.inner.reset(seed, &opts).py_err(py)?;
        self.observation(py)
    }

    /// Start an episode under the seeding rule (`seed` restarts the episode stream, `None`
    /// continues it); returns the first observation `(W, 20)` float32.
    #[pyo3(signature = (seed=None, options_json=None))]
    fn reset_seeded<'py>(&mut self, py: Python<'py>, seed: Option<u64>, options_json: Option<&str>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let opts = options(py, options_json)?;
        self.inner.reset_seeded(seed, &opts).py_err(py)?;
        self.observation(py)
    }

    /// One period: `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, f64, bool, bool, Bound<'py, PyDict>)> {
        let a = action.as_slice().map_err(|e| raise(py, "InvalidActionError", format!("action: {e}")))?;
        if a.len() != 12 {
            return Err(raise(py, "InvalidActionError", format!("action has shape ({},), expected (12,)", a.len())));
        }
        let mut arr = [0.0; 12];
        arr.copy_from_slice(a);
        let inner = &mut self.inner;
        let tr = py.allow_threads(|| inner.step(&arr)).py_err(py)?;
        let info = info_dict(py, &tr.info)?;
        Ok((self.observation(py)?, tr.reward, tr.terminated, tr.truncated, info))
    }

    /// The env's state as bytes (JSON); `restore` continues bit-identically.
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = self.inner.snapshot().to_json().py_err(py)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Continue from `snapshot()` bytes of an env of the same configuration.
    fn restore(&mut self, py: Python<'_>, data: &[u8]) -> PyResult<()> {
        let snap = EnvSnapshot::from_json(data).py_err(py)?;
        self.inner.restore(&snap).py_err(py)
    }

    /// True state for rendering: `(position m, euler rad, reference position m, t s)`.
    #[allow(clippy::type_complexity)]
    fn render_state(&self) -> ([f64; 3], [f64; 3], [f64; 3], f64) {
        let f = self.inner.flight();
        let x = f.world().true_state();
        let t = f.time();
        let r = f.path().sample(t);
        (x.p.into(), x.euler.into(), r.p.into(), t)
    }

    /// `n` reference positions evenly spaced in time over the path, `(n, 3)`.
    fn path_points<'py>(&self, py: Python<'py>, n: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.inner.flight();
        let d = f.duration();
        let mut v = Vec::with_capacity(3 * n);
        for i in 0..n {
            let t = if n > 1 { d * i as f64 / (n - 1) as f64 } else { 0.0 };
            let r = f.path().sample(t);
            v.extend_from_slice(&[r.p.x, r.p.y, r.p.z]);
        }
        PyArray1::from_vec(py, v).reshape([n, 3])
    }

    /// Observation window W.
    #[getter]
    fn window(&self) -> usize {
        self.inner.config().window
    }

    /// Seconds per step.
    #[getter]
    fn period_s(&self) -> f64 {
        1.0 / f64::from(self.inner.config().outer_hz)
    }

    /// Name of the current episode's scenario.
    #[getter]
    fn scenario_name(&self) -> String {
        self.inner.scenario().name.clone()
    }

    /// Index in its split of the distribution episode being flown (`None` without a
    /// `distribution`).
    #[getter]
    fn distribution_episode(&self) -> Option<u64> {
        self.inner.distribution_episode()
    }

    /// Steps in a full episode of the current scenario.
    #[getter]
    fn episode_periods(&self) -> u64 {
        self.inner.flight().periods()
    }

    /// The core seed of the current episode.
    #[getter]
    fn episode_seed(&self) -> u64 {
        self.inner.episode_seed()
    }

    /// Steps taken in the current episode.
    #[getter]
    fn elapsed_steps(&self) -> u64 {
        self.inner.steps()
    }

    /// Fingerprint of the env's configuration (stamped on its snapshots).
    #[getter]
    fn config_fingerprint(&self) -> u64 {
        self.inner.config().fingerprint()
    }

    /// The certified gain box every action is projected into, `(lower, upper)`, 12 values
    /// each (docs/CONTROL.md, the gain certificate).
    fn alpha_bounds(&self, py: Python<'_>) -> PyResult<([f64; 12], [f64; 12])> {
        match self.inner.flight().gain_certificate() {
            Ok(Some(c)) => Ok((c.alpha_lo(), c.alpha_hi())),
            Ok(None) => Ok(([-1.0; 12], [1.0; 12])),
            Err(e) => Err(crate::errors::control(py, &e)),
        }
    }
}

/// `N` environments stepped in one call, in parallel, with the GIL released.
#[pyclass(name = "BatchEnv", module = "quadgain._core")]
pub struct PyBatchEnv {
    inner: BatchEnv,
    obs: Vec<f32>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    infos: Vec<Option<StepInfo>>,
    window: usize,
}

impl PyBatchEnv {
    fn obs_array<'py>(&self, py: Python<'py>, data: &[f32]) -> PyResult<Bound<'py, PyArray3<f32>>> {
        PyArray1::from_slice(py, data).reshape([self.inner.len(), self.window, FEATURES_PER_STEP])
    }
}

// PyO3 extracts arguments by value (readonly array handles, `Vec`s).
#[allow(clippy::needless_pass_by_value)]
#[pymethods]
impl PyBatchEnv {
    /// `num_envs` envs of one JSON `EnvConfig`, stepped by `num_threads` threads; env `i` is
    /// first reset with `seed + i`.
    #[new]
    fn new(py: Python<'_>, config_json: &str, num_envs: usize, num_threads: usize, seed: u64) -> PyResult<Self> {
        let config = EnvConfig::from_json(config_json).py_err(py)?;
        let window = config.window;
        let inner = py.allow_threads(|| BatchEnv::new(&config, num_envs, num_threads, seed)).py_err(py)?;
        let n = inner.len();
        Ok(Self {
            obs: vec![0.0; n * inner.observation_len()],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            infos: vec![None; n],
            inner,
            window,
        })
    }

    /// Reset the envs of `mask` (all without one), env `i` reseeded with `seeds[i]` unless it
    /// is `None` (then its episode stream continues). Returns `(obs (N, W, 20), info)` with the
    /// info of the reset envs: `scenario` (list), `seed` (u64 array), both masked by `_scenario`
    /// / `_seed`.
    #[pyo3(signature = (seeds=None, mask=None, options_json=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<Option<u64>>>,
        mask: Option<Vec<bool>>,
        options_json: Option<&str>,
    ) -> PyResult<(Bound<'py, PyArray3<f32>>, Bound<'py, PyDict>)> {
        let opts = options(py, options_json)?;
        let (inner, obs) = (&mut self.inner, &mut self.obs);
        py.allow_threads(|| inner.reset(seeds.as_deref(), mask.as_deref(), &opts, obs)).py_err(py)?;
        let n = self.inner.len();
        let mask = mask.unwrap_or_else(|| vec![true; n]);
        let envs = self.inner.envs();
        let info = PyDict::new(py);
        let names: Vec<Option<String>> =
            envs.iter().zip(&mask).map(|(e, &m)| m.then(|| e.scenario().name.clone())).collect();
        let seeds: Vec<u64> = envs.iter().zip(&mask).map(|(e, &m)| if m { e.episode_seed() } else { 0 }).collect();
        info.set_item("scenario", PyList::new(py, names)?)?;
        info.set_item("_scenario", PyArray1::from_slice(py, &mask))?;
        info.set_item("seed", PyArray1::from_vec(py, seeds))?;
        info.set_item("_seed", PyArray1::from_slice(py, &mask))?;
        Ok((self.obs_array(py, &self.obs)?, info))
    }

    /// Step all envs with `actions` `(N, 12)`; `same_step` selects the SB3 autoreset
    /// convention (else Gymnasium's `NEXT_STEP`). Returns `(obs, rewards, terminated, truncated,
    /// info)` where info holds per-env arrays and `_key` masks (Gymnasium's vector convention).
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, same_step=false))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
        same_step: bool,
    ) -> PyResult<(
        Bound<'py, PyArray3<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let n = self.inner.len();
        let shape = actions.as_array().shape().to_vec();
        if shape != [n, 12] {
            return Err(raise(py, "InvalidActionError", format!("actions have shape {shape:?}, expected ({n}, 12)")));
        }
        let a = actions.as_slice().map_err(|e| raise(py, "InvalidActionError", format!("actions: {e}")))?;
        let mode = if same_step { AutoReset::SameStep } else { AutoReset::NextStep };
        let Self { inner, obs, rewards, terminated, truncated, infos, .. } = self;
        py.allow_threads(|| {
            inner.step(a, mode, BatchOutput { obs, rewards, terminated, truncated, infos })
        })
        .py_err(py)?;
        let info = PyDict::new(py);
        let mask: Vec<bool> = self.infos.iter().map(Option::is_some).collect();
        let col = |f: &dyn Fn(&StepInfo) -> f64| -> Vec<f64> { self.infos.iter().map(|i| i.as_ref().map_or(0.0, f)).collect() };
        for (key, values) in [
            ("t", col(&|i| i.t)),
            ("position_error_m", col(&|i| i.position_error_m)),
            ("mpc_solve_time_us", col(&|i| i.mpc_solve_time_us)),
            ("chattering", col(&|i| i.chattering)),
            ("control_increment", col(&|i| i.control_increment)),
            ("mpc_fallbacks", col(&|i| i.mpc_fallbacks as f64)),
        ] {
            info.set_item(key, PyArray1::from_vec(py, values))?;
            info.set_item(format!("_{key}"), PyArray1::from_slice(py, &mask))?;
        }
        let rows = |f: &dyn Fn(&StepInfo) -> Vec<f64>, width: usize| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let v: Vec<f64> = self.infos.iter().flat_map(|i| i.as_ref().map_or_else(|| vec![0.0; width], f)).collect();
            PyArray1::from_vec(py, v).reshape([n, width])
        };
        info.set_item("position", rows(&|i| i.p.to_vec(), 3)?)?;
        info.set_item("position_ref", rows(&|i| i.p_ref.to_vec(), 3)?)?;
        info.set_item("alpha", rows(&|i| i.alpha.to_vec(), 12)?)?;
        let fallback: Vec<bool> = self.infos.iter().map(|i| i.as_ref().is_some_and(|i| i.mpc_fallback)).collect();
        info.set_item("mpc_fallback", PyArray1::from_vec(py, fallback))?;
        let crashed: Vec<bool> = self.infos.iter().map(|i| i.as_ref().is_some_and(|i| crash_reason(i).is_some())).collect();
        info.set_item("crashed", PyArray1::from_vec(py, crashed))?;
        let status: Vec<Option<&str>> = self.infos.iter().map(|i| i.as_ref().map(status_name)).collect();
        info.set_item("mpc_status", PyList::new(py, status)?)?;
        let reasons: Vec<Option<&str>> = self.infos.iter().map(|i| i.as_ref().and_then(crash_reason)).collect();
        info.set_item("crash_reason", PyList::new(py, reasons)?)?;
        for key in ["position", "position_ref", "alpha", "mpc_fallback", "crashed", "mpc_status", "crash_reason"] {
            info.set_item(format!("_{key}"), PyArray1::from_slice(py, &mask))?;
        }
        Ok((
            self.obs_array(py, &self.obs)?,
            PyArray1::from_slice(py, &self.rewards),
            PyArray1::from_slice(py, &self.terminated),
            PyArray1::from_slice(py, &self.truncated),
            info,
        ))
    }

    /// Final observations `(N, W, 20)` of the episodes that ended in the last `same_step` step.
    fn terminal_observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        self.obs_array(py, self.inner.terminal_observations())
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Threads stepping the batch.
    #[getter]
    fn num_threads(&self) -> usize {
        self.inner.num_threads()
    }

    /// The state of env `index` as bytes (JSON), as `Env.snapshot`.
    fn snapshot<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = self.inner.snapshot(index).and_then(|s| s.to_json()).py_err(py)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Continue env `index` from snapshot bytes of an env of the same configuration (an ended
    /// episode is reset on the env's next step).
    fn restore(&mut self, py: Python<'_>, index: usize, data: &[u8]) -> PyResult<()> {
        let snap = EnvSnapshot::from_json(data).py_err(py)?;
        self.inner.restore(index, &snap).py_err(py)
    }

    /// Per-env state of env `index`: `scenario_name`, `episode_seed`, `elapsed_steps`,
    /// `episode_periods`, `done`.
    fn env_state<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        let e = self.inner.env(index).py_err(py)?;
        let d = PyDict::new(py);
        d.set_item("scenario_name", &e.scenario().name)?;
        d.set_item("episode_seed", e.episode_seed())?;
        d.set_item("elapsed_steps", e.steps())?;
        d.set_item("episode_periods", e.flight().periods())?;
        d.set_item("done", e.is_done())?;
        Ok(d)
    }
}
