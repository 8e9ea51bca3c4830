//! `N` environments stepped together in parallel on a fixed thread pool, with Gymnasium's
//! (`NEXT_STEP`) or stable-baselines3's (same-step) auto-reset. The Python vector env and the
//! SB3 adapter both drive this one batch (the bindings release the GIL while it steps).
use quadgain_control::flight::StepInfo;
use quadgain_control::ControlError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::env::{Env, EnvConfig, ResetOptions, STREAM_RANDOMISATION};
use crate::error::EnvError;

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
pub struct BatchEnv {
    envs: Vec<Env>,
    pool: rayon::ThreadPool,
    next_seeds: Vec<ChaCha8Rng>,
    needs_reset: Vec<bool>,
    terminal: Vec<f32>,
    obs_len: usize,
}

impl BatchEnv {
    /// `num_envs` envs of one configuration; env `i` is first reset with seed `seed + i`.
    ///
    /// # Errors
    /// A bad configuration, `num_envs == 0` or `num_threads == 0`.
    pub fn new(config: &EnvConfig, num_envs: usize, num_threads: usize, seed: u64) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::Control(ControlError::InvalidParameter { name: "num_envs", value: 0.0, reason: "must be at least 1".into() }));
        }
        if num_threads == 0 {
            return Err(EnvError::Control(ControlError::InvalidParameter { name: "num_threads", value: 0.0, reason: "must be at least 1".into() }));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(num_threads)
            .build()?;
        let first = Env::new(config.clone(), seed)?;
        let obs_len = first.observation_len();
        let mut envs = Vec::with_capacity(num_envs);
        envs.push(first);
        for i in 1..num_envs {
            envs.push(Env::new(config.clone(), seed.wrapping_add(i as u64))?);
        }
        let next_seeds = (0..num_envs).map(|i| seed_stream(seed.wrapping_add(i as u64))).collect();
        Ok(Self { envs, pool, next_seeds, needs_reset: vec![false; num_envs], terminal: vec![0.0; num_envs * obs_len], obs_len })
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

    /// Reset every env; env `i` with `seeds[i]`, or (no seeds) with the next seed of its own
    /// stream. Writes the first observations.
    ///
    /// # Errors
    /// Wrong buffer or seed-list lengths, or an env's reset error.
    pub fn reset(&mut self, seeds: Option<&[u64]>, options: &ResetOptions, obs: &mut [f32]) -> Result<(), EnvError> {
        let n = self.envs.len();
        check_len("obs", obs.len(), n * self.obs_len)?;
        if let Some(s) = seeds {
            check_len("seeds", s.len(), n)?;
            for (i, &seed) in s.iter().enumerate() {
                self.next_seeds[i] = seed_stream(seed);
            }
        }
        for i in 0..n {
            let seed = match seeds {
                Some(s) => s[i],
                None => self.next_seeds[i].random(),
            };
            self.envs[i].reset(seed, options)?;
            self.envs[i].write_observation(&mut obs[i * self.obs_len..(i + 1) * self.obs_len])?;
            self.needs_reset[i] = false;
        }
        Ok(())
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
                .zip(self.next_seeds.par_iter_mut())
                .zip(self.needs_reset.par_iter_mut())
                .zip(actions.par_chunks(12))
                .zip(out.obs.par_chunks_mut(ol))
                .zip(out.rewards.par_iter_mut())
                .zip(out.terminated.par_iter_mut())
                .zip(out.truncated.par_iter_mut())
                .zip(out.infos.par_iter_mut())
                .zip(self.terminal.par_chunks_mut(ol))
                .map(|(((((((((env, seeds), needs_reset), action), obs), reward), term), trunc), info), terminal)| {
                    if *needs_reset {
                        env.reset(seeds.random(), &ResetOptions::default())?;
                        *needs_reset = false;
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
                    if tr.terminated || tr.truncated {
                        if same_step {
                            env.write_observation(terminal)?;
                            env.reset(seeds.random(), &ResetOptions::default())?;
                        } else {
                            *needs_reset = true;
                        }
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

fn seed_stream(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_RANDOMISATION + 1);
    rng
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), EnvError> {
    if got == expected {
        Ok(())
    } else {
        Err(EnvError::Control(ControlError::DimensionMismatch { what, expected, got }))
    }
}
