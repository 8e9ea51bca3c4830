//! `N` environments stepped together in parallel on a fixed thread pool, with Gymnasium's
//! (`NEXT_STEP`) or stable-baselines3's (same-step) auto-reset. The Python vector env and the
//! SB3 adapter both drive this one batch (the bindings release the GIL while it steps).
//!
//! Seeding follows the env's one rule (see [`crate::env`]): env `i` of a batch seeded `s` is
//! an env seeded `s + i`, and every reset, explicit or automatic, takes the next core seed of
//! that env's own episode stream.
use quadgain_control::features::FEATURES_PER_STEP;
use quadgain_control::flight::StepInfo;
use quadgain_control::ControlError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::env::{Env, EnvConfig, EnvSnapshot, ResetOptions};
use crate::error::EnvError;

/// The most envs one batch holds (each env holds its own flight loop, about 1 MB with the
/// default window; 4096 envs are a few GB and a long build).
pub const MAX_NUM_ENVS: usize = 4096;
/// The most threads one batch's pool runs.
pub const MAX_NUM_THREADS: usize = 256;
/// The most observation floats one batch holds per buffer (`num_envs * window * 20`; 2^26 f32
/// are 256 MiB, and the batch keeps two such buffers plus each env's window).
pub const MAX_BATCH_OBS_FLOATS: usize = 1 << 26;

/// How a batch restarts finished envs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutoReset {
    /// Gymnasium's `NEXT_STEP`: the step after an episode ends resets that env (its action is
    /// ignored; reward 0, not terminated, not truncated) and returns the first observation.
    NextStep,
    /// stable-baselines3's convention: an env whose episode ends in this step is reset in the
    /// same step; the returned observation is the new episode's first, and the final one is
    /// written to the terminal-observation buffer.
    SameStep,
}

/// The outputs of a batch step, in caller-owned buffers (length `N` or `N * W * 20`).
pub struct BatchOutput<'a> {
    /// observations, `N * W * 20`
    pub obs: &'a mut [f32],
    /// rewards, `N`
    pub rewards: &'a mut [f64],
    /// terminated flags, `N`
    pub terminated: &'a mut [bool],
    /// truncated flags, `N`
    pub truncated: &'a mut [bool],
    /// per-env step information, `N` (`None` where the env was reset instead of stepped)
    pub infos: &'a mut [Option<StepInfo>],
}

/// `N` environments stepped together, in parallel on a fixed thread pool.
///
/// An env whose episode has ended ([`Env::is_done`]) is the one to reset on its next step.
pub struct BatchEnv {
    envs: Vec<Env>,
    pool: rayon::ThreadPool,
    terminal: Vec<f32>,
    obs_len: usize,
}

impl BatchEnv {
    /// `num_envs` envs of one configuration; env `i` is seeded `seed + i` (wrapping).
    ///
    /// # Errors
    /// [`EnvError::Limit`] beyond [`MAX_NUM_ENVS`] or [`MAX_NUM_THREADS`] (checked before
    /// anything is built), `num_envs == 0`, `num_threads == 0`, or a bad configuration.
    pub fn new(config: &EnvConfig, num_envs: usize, num_threads: usize, seed: u64) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::Control(ControlError::InvalidParameter { name: "num_envs", value: 0.0, reason: "must be at least 1".into() }));
        }
        if num_envs > MAX_NUM_ENVS {
            return Err(EnvError::Limit { name: "num_envs", value: num_envs, limit: MAX_NUM_ENVS });
        }
        if num_threads == 0 {
            return Err(EnvError::Control(ControlError::InvalidParameter { name: "num_threads", value: 0.0, reason: "must be at least 1".into() }));
        }
        if num_threads > MAX_NUM_THREADS {
            return Err(EnvError::Limit { name: "num_threads", value: num_threads, limit: MAX_NUM_THREADS });
        }
        config.validate()?;
        let floats = num_envs.saturating_mul(config.window).saturating_mul(FEATURES_PER_STEP);
        if floats > MAX_BATCH_OBS_FLOATS {
            return Err(EnvError::Limit { name: "num_envs * window * 20 (observation floats)", value: floats, limit: MAX_BATCH_OBS_FLOATS });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(num_threads)
            .build()?;
        let envs = (0..num_envs)
            .map(|i| Env::new(config.clone(), seed.wrapping_add(i as u64)))
            .collect::<Result<Vec<_>, _>>()?;
        let obs_len = envs[0].observation_len();
        Ok(Self { envs, pool, terminal: vec![0.0; num_envs * obs_len], obs_len })
    }

    /// Number of envs.
    #[must_use]
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always `false` (a batch has at least one env).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Threads stepping the batch.
    #[must_use]
    pub fn num_threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Length of one env's observation.
    #[must_use]
    pub fn observation_len(&self) -> usize {
        self.obs_len
    }

    /// Final observations (`N * W * 20`) of the episodes that ended in the last
    /// [`AutoReset::SameStep`] step; rows of envs that did not end hold stale data.
    #[must_use]
    pub fn terminal_observations(&self) -> &[f32] {
        &self.terminal
    }

    /// The envs (read-only).
    #[must_use]
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// Reset the envs selected by `mask` (all without one): env `i` reseeded with `seeds[i]`
    /// when that is `Some`, else with the next seed of its own episode stream. Writes every
    /// env's current observation (the first of the new episode where it was reset).
    ///
    /// # Errors
    /// Wrong buffer, seed-list or mask lengths (checked before any env is reset), or an env's
    /// reset error.
    pub fn reset(
        &mut self,
        seeds: Option<&[Option<u64>]>,
        mask: Option<&[bool]>,
        options: &ResetOptions,
        obs: &mut [f32],
    ) -> Result<(), EnvError> {
        let n = self.envs.len();
        check_len("obs", obs.len(), n * self.obs_len)?;
        if let Some(s) = seeds {
            check_len("seeds", s.len(), n)?;
        }
        if let Some(m) = mask {
            check_len("reset_mask", m.len(), n)?;
        }
        for (i, (env, o)) in self.envs.iter_mut().zip(obs.chunks_mut(self.obs_len)).enumerate() {
            if mask.map_or(true, |m| m[i]) {
                env.reset_seeded(seeds.and_then(|s| s[i]), options)?;
            }
            env.write_observation(o)?;
        }
        Ok(())
    }

    /// The snapshot of env `index`.
    ///
    /// # Errors
    /// [`EnvError::EnvIndex`].
    pub fn snapshot(&self, index: usize) -> Result<EnvSnapshot, EnvError> {
        Ok(self.env(index)?.snapshot())
    }

    /// Restore env `index` from a snapshot of an env of the same configuration; an ended
    /// episode is reset on the env's next step, as after any episode end.
    ///
    /// # Errors
    /// [`EnvError::EnvIndex`], or [`Env::restore`]'s errors.
    pub fn restore(&mut self, index: usize, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let num_envs = self.envs.len();
        self.envs.get_mut(index).ok_or(EnvError::EnvIndex { index, num_envs })?.restore(snapshot)
    }

    /// Env `index` (read-only).
    ///
    /// # Errors
    /// [`EnvError::EnvIndex`].
    pub fn env(&self, index: usize) -> Result<&Env, EnvError> {
        self.envs.get(index).ok_or(EnvError::EnvIndex { index, num_envs: self.envs.len() })
    }

    /// Step every env with its row of `actions` (`N * 12`), in parallel.
    ///
    /// # Errors
    /// Wrong buffer lengths or a non-finite action (naming env and index); on error no env has
    /// been stepped.
    #[allow(clippy::needless_pass_by_value)] // `out` is a bundle of `&mut` slices, moved in by design
    pub fn step(&mut self, actions: &[f64], mode: AutoReset, out: BatchOutput<'_>) -> Result<(), EnvError> {
        let n = self.envs.len();
        let ol = self.obs_len;
        check_len("actions", actions.len(), n * 12)?;
        check_len("obs", out.obs.len(), n * ol)?;
        check_len("rewards", out.rewards.len(), n)?;
        check_len("terminated", out.terminated.len(), n)?;
        check_len("truncated", out.truncated.len(), n)?;
        check_len("infos", out.infos.len(), n)?;
        for (k, a) in actions.iter().enumerate() {
            if !a.is_finite() {
                return Err(EnvError::Control(ControlError::NonFiniteBatchAction { env: k / 12, index: k % 12, value: *a }));
            }
        }
        let same_step = mode == AutoReset::SameStep;
        let results: Vec<Result<(), EnvError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(actions.par_chunks(12))
                .zip(out.obs.par_chunks_mut(ol))
                .zip(out.rewards.par_iter_mut())
                .zip(out.terminated.par_iter_mut())
                .zip(out.truncated.par_iter_mut())
                .zip(out.infos.par_iter_mut())
                .zip(self.terminal.par_chunks_mut(ol))
                .map(|(((((((env, action), obs), reward), term), trunc), info), terminal)| {
                    if env.is_done() {
                        env.reset_seeded(None, &ResetOptions::default())?;
                        *reward = 0.0;
                        *term = false;
                        *trunc = false;
                        *info = None;
                        return env.write_observation(obs);
                    }
                    let mut a = [0.0; 12];
                    a.copy_from_slice(action);
                    let tr = env.step(&a)?;
                    *reward = tr.reward;
                    *term = tr.terminated;
                    *trunc = tr.truncated;
                    *info = Some(tr.info);
                    if (tr.terminated || tr.truncated) && same_step {
                        env.write_observation(terminal)?;
                        env.reset_seeded(None, &ResetOptions::default())?;
                    }
                    env.write_observation(obs)
                })
                .collect()
        });
        for r in results {
            r?;
        }
        Ok(())
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), EnvError> {
    if got == expected {
        Ok(())
    } else {
        Err(EnvError::Control(ControlError::DimensionMismatch { what, expected, got }))
    }
}
