//! A batch of independent environments stepped together in parallel (rayon).
//!
//! The static [`World`] (track, sensor structures) is shared; each environment
//! owns its small state and its random stream, seeded from (batch seed, index),
//! so results are bit-identical whatever the number of threads. Outputs go into
//! caller-provided contiguous structure-of-arrays buffers (for example
//! `lidar: [N * num_rays] f32`), which the Python layer hands to numpy as-is.
//!
//! **Threads.** The first thread that steps a batch from outside any rayon pool
//! (in Python, the interpreter's thread) becomes worker 0 of a process-wide pool
//! ([`in_pool`]): it does a share of each step itself instead of handing the whole
//! step to sleeping workers and sleeping until they finish. Between steps the
//! caller runs its own code (a policy, for example) for long enough that rayon's
//! workers fall asleep; a caller that waits on them pays two wake-ups a step, a
//! caller that works only waits if a worker is still busy. Inside a rayon pool of
//! the caller's own (`pool.install(...)`) a batch runs on that pool.

use std::str::FromStr;
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use crate::config::{RenderConfig, DT_S};
use crate::drivers::Driver;
use crate::env::{Env, EnvConfig, EnvInfo, ObsSlot, StepOutcome, World, STATE_DIM};
use crate::error::SimError;
use crate::interrupt;
use crate::memory;
use crate::track::Track;
use crate::vehicle::{CarState, Control};

/// Environments built between two polls for an interrupt in [`Batch::new`].
const ENV_CHUNK: usize = 4096;

/// Runs `op` (which uses rayon's parallel iterators) on the batch thread pool.
///
/// Already on a rayon worker (of the pool below, or a pool the caller installed):
/// runs it right here. Otherwise the first such call builds the pool with the
/// calling thread as worker 0 (`RAYON_NUM_THREADS` threads in all, default one
/// per CPU) and every later call from that thread runs on it directly; calls from
/// other threads are handed to the pool and wait. With a single thread there is
/// no pool (a pool whose only worker is a caller that may be elsewhere could never
/// run another thread's work) and `op` runs on rayon's global pool. Which thread
/// computes an environment never changes its result.
pub fn in_pool<R: Send>(op: impl FnOnce() -> R + Send) -> R {
    static POOL: OnceLock<Option<rayon::ThreadPool>> = OnceLock::new();
    if rayon::current_thread_index().is_some() {
        return op();
    }
    let pool = POOL.get_or_init(|| {
        let threads = std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|&n| n > 0)
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        if threads < 2 {
            return None;
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("racesim-{i}"))
            .use_current_thread()
            .build()
            .ok()
    });
    match pool {
        Some(p) => p.install(op),
        None => op(),
    }
}

/// When finished environments are reset (Gymnasium's autoreset modes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AutoReset {
    /// Never automatically: the caller resets with a mask.
    Disabled,
    /// The step after an episode ends resets that environment instead of stepping it:
    /// the action is ignored, the reset observation is returned with reward 0 and
    /// terminated = truncated = false. The default (Gymnasium's).
    #[default]
    NextStep,
    /// An environment is reset in the same step its episode ends: the final
    /// observation and info go to the `final_*` buffers, the reset ones to the main buffers.
    SameStep,
}

impl AutoReset {
    /// The names [`AutoReset`] parses from (Gymnasium's modes in snake case), in the order of
    /// its variants.
    pub const NAMES: &'static [&'static str] = &["disabled", "next_step", "same_step"];

    /// This mode's name.
    pub fn name(self) -> &'static str {
        match self {
            AutoReset::Disabled => "disabled",
            AutoReset::NextStep => "next_step",
            AutoReset::SameStep => "same_step",
        }
    }
}

impl FromStr for AutoReset {
    type Err = SimError;

    /// `disabled`, `next_step` or `same_step`.
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name {
            "disabled" => Ok(AutoReset::Disabled),
            "next_step" => Ok(AutoReset::NextStep),
            "same_step" => Ok(AutoReset::SameStep),
            _ => Err(SimError::unknown("autoreset mode", name, AutoReset::NAMES)),
        }
    }
}

/// Output buffers for observations of all environments (`None` = not wanted).
/// Each present buffer holds `num_envs` consecutive per-environment blocks.
#[derive(Default)]
pub struct ObsBuffers<'a> {
    /// `[N, num_rays]` ranges, meters.
    pub lidar: Option<&'a mut [f32]>,
    /// `[N, H, W, 3]` RGB bytes.
    pub camera: Option<&'a mut [u8]>,
    /// `[N, cells, cells]` 0/1 bytes.
    pub occupancy: Option<&'a mut [u8]>,
    /// `[N, STATE_DIM]` floats.
    pub state: Option<&'a mut [f32]>,
}

/// Everything a step writes.
pub struct StepBuffers<'a> {
    /// Observations after the step (after the reset, for environments reset this step).
    pub obs: ObsBuffers<'a>,
    /// `[N]` rewards.
    pub reward: &'a mut [f32],
    /// `[N]` terminated flags.
    pub terminated: &'a mut [bool],
    /// `[N]` truncated flags.
    pub truncated: &'a mut [bool],
    /// `[N]` per-environment summaries.
    pub info: &'a mut [EnvInfo],
    /// Final observations of episodes that ended this step (used in [`AutoReset::SameStep`]).
    pub final_obs: ObsBuffers<'a>,
    /// `[N]` final summaries of episodes that ended this step (used in [`AutoReset::SameStep`]).
    pub final_info: Option<&'a mut [EnvInfo]>,
}

/// `num_envs` environments on one shared world.
pub struct Batch {
    world: Arc<World>,
    envs: Vec<Env>,
    needs_reset: Vec<bool>,
    autoreset: AutoReset,
}

/// Splits an optional buffer into `n` blocks of `k` elements (empty blocks if absent).
fn split<T>(buf: Option<&mut [T]>, k: usize, n: usize) -> Vec<&mut [T]> {
    match buf {
        Some(b) if k > 0 => b.chunks_mut(k).collect(),
        _ => (0..n).map(|_| <&mut [T]>::default()).collect(),
    }
}

fn check_len<T>(name: &str, buf: &Option<&mut [T]>, want: usize) -> Result<(), SimError> {
    if let Some(b) = buf {
        if b.len() != want {
            return Err(SimError::Buffer(format!(
                "{name} buffer has {} elements, expected {want}",
                b.len()
            )));
        }
    }
    Ok(())
}

impl Batch {
    /// `num_envs` environments on `track`; environment `i` draws from stream `i` of `seed`.
    ///
    /// # Errors
    /// [`SimError::Config`] when `num_envs` is 0, when `cfg` is invalid ([`World::new`]), when
    /// the batch would not fit in memory ([`crate::memory::check_batch`]) or cannot be
    /// allocated, or when an environment cannot be placed ([`Env::new`]);
    /// [`SimError::Interrupted`] when an interrupt stops the build.
    pub fn new(
        track: Arc<Track>,
        cfg: EnvConfig,
        num_envs: usize,
        seed: u64,
        autoreset: AutoReset,
    ) -> Result<Batch, SimError> {
        if num_envs == 0 {
            return Err(SimError::Config(
                "num_envs must be at least 1, got 0".into(),
            ));
        }
        // Camera lists are built in parallel: on this pool too, not on a second one.
        let world = Arc::new(in_pool(|| World::new(track, cfg))?);
        memory::check_batch(&world, num_envs)?;
        let mut envs = Vec::new();
        envs.try_reserve_exact(num_envs).map_err(|e| {
            SimError::Config(format!("cannot allocate {num_envs} environments: {e}"))
        })?;
        // In chunks, polling for an interrupt between them (a large batch takes seconds).
        for start in (0..num_envs).step_by(ENV_CHUNK) {
            interrupt::poll()?;
            let end = (start + ENV_CHUNK).min(num_envs);
            let chunk = in_pool(|| {
                (start..end)
                    .into_par_iter()
                    .map(|i| Env::new(&world, seed, i as u64))
                    .collect::<Result<Vec<_>, _>>()
            })?;
            envs.extend(chunk);
        }
        Ok(Batch {
            world,
            envs,
            needs_reset: vec![false; num_envs],
            autoreset,
        })
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// The shared world (track, configuration, sensors).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The environments.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// The actions rule-based drivers would take for every ego car now: `drivers[i]` drives
    /// environment `i` (a fresh driver per environment keeps its controller state); writes
    /// `[N * 2]` (motor, steering) in the action box. Follow-the-gap needs a LiDAR in the world.
    ///
    /// # Errors
    /// [`SimError::Buffer`] when `out` does not hold `N * 2` values or `drivers` is not one per
    /// environment; [`SimError::Config`] when a driver needs a LiDAR the world has not built.
    pub fn driver_actions(
        &mut self,
        drivers: &mut [Driver],
        out: &mut [f32],
    ) -> Result<(), SimError> {
        let n = self.num_envs();
        if drivers.len() != n || out.len() != 2 * n {
            return Err(SimError::Buffer(format!(
                "driver_actions needs {n} drivers and {} outputs, got {} and {}",
                2 * n,
                drivers.len(),
                out.len()
            )));
        }
        if self.world.lidar.is_none() && drivers.iter().any(|d| d.kind().needs_scan()) {
            return Err(SimError::Config(
                "follow-the-gap needs a LiDAR: observe \"lidar\" in this batch".into(),
            ));
        }
        let world = &*self.world;
        let period_s = (DT_S * world.cfg.action_repeat as f64) as f32;
        let envs = &mut self.envs;
        in_pool(|| {
            envs.par_iter_mut()
                .zip(drivers.par_iter_mut())
                .zip(out.par_chunks_mut(2))
                .for_each(|((env, d), o)| {
                    if env.info(world).agent_steps == 0 {
                        d.reset();
                    }
                    let c = env.decide(world, 0, d, period_s);
                    o[0] = c.motor;
                    o[1] = c.steer;
                })
        });
        Ok(())
    }

    /// A top-down frame of environment `index` (see [`Env::render_topdown`]).
    pub fn render_topdown(&mut self, index: usize, cfg: &RenderConfig) -> (Vec<u8>, usize, usize) {
        self.envs[index].render_topdown(&self.world, cfg)
    }

    /// The autoreset mode.
    pub fn autoreset(&self) -> AutoReset {
        self.autoreset
    }

    fn check_obs(&self, obs: &ObsBuffers) -> Result<(), SimError> {
        let n = self.num_envs();
        let w = &self.world;
        check_len("lidar", &obs.lidar, n * w.lidar_len())?;
        check_len("camera", &obs.camera, n * w.camera_len())?;
        check_len("occupancy", &obs.occupancy, n * w.occupancy_len())?;
        check_len("state", &obs.state, n * STATE_DIM)?;
        Ok(())
    }

    fn slots<'a>(&self, obs: ObsBuffers<'a>) -> Vec<ObsSlot<'a>> {
        let n = self.num_envs();
        let w = &self.world;
        let lidar = split(obs.lidar, w.lidar_len(), n);
        let camera = split(obs.camera, w.camera_len(), n);
        let occupancy = split(obs.occupancy, w.occupancy_len(), n);
        let state = split(obs.state, STATE_DIM, n);
        lidar
            .into_iter()
            .zip(camera)
            .zip(occupancy)
            .zip(state)
            .map(|(((lidar, camera), occupancy), state)| ObsSlot {
                lidar,
                camera,
                occupancy,
                state,
            })
            .collect()
    }

    /// Resets the environments selected by `mask` (all when `None`), reseeding every
    /// environment's stream from `seed` first when given. `poses` (`[N * num_cars]`,
    /// ego first in each environment) places the cars instead of the scenario's start.
    /// Observations and infos are written for every environment.
    ///
    /// # Errors
    /// [`SimError::Buffer`] when `mask`, `poses` or a buffer has the wrong length; the
    /// placement's errors ([`Env::reset`]).
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        mask: Option<&[bool]>,
        poses: Option<&[CarState]>,
        obs: ObsBuffers,
        info: &mut [EnvInfo],
    ) -> Result<(), SimError> {
        let n = self.num_envs();
        let cars = self.world.num_cars();
        if let Some(m) = mask {
            if m.len() != n {
                return Err(SimError::Buffer(format!(
                    "reset mask has {} entries, expected num_envs = {n}",
                    m.len()
                )));
            }
        }
        if let Some(p) = poses {
            if p.len() != n * cars {
                return Err(SimError::Buffer(format!(
                    "reset poses have {} entries, expected num_envs * num_cars = {n} * {cars}",
                    p.len()
                )));
            }
        }
        if info.len() != n {
            return Err(SimError::Buffer(format!(
                "info buffer has {} entries, expected {n}",
                info.len()
            )));
        }
        self.check_obs(&obs)?;
        let slots = self.slots(obs);
        let world = &*self.world;
        let (envs, needs_reset) = (&mut self.envs, &mut self.needs_reset);
        in_pool(|| {
            envs.par_iter_mut()
                .zip(slots)
                .zip(info.par_iter_mut())
                .zip(needs_reset.par_iter_mut())
                .enumerate()
                .try_for_each(|(i, (((env, slot), info), needs))| {
                    if let Some(s) = seed {
                        env.reseed(s, i as u64);
                    }
                    if mask.is_none_or(|m| m[i]) {
                        env.reset(world, poses.map(|p| &p[i * cars..(i + 1) * cars]))?;
                        *needs = false;
                    }
                    env.observe(world, slot);
                    *info = env.info(world);
                    Ok(())
                })
        })
    }

    /// Steps every environment with `actions` (`[N * 2]`: motor, steering per env).
    ///
    /// Actions must be finite (NaN or infinite values are an error naming the env);
    /// finite out-of-range values are clipped into the action box. A physics step that leaves
    /// a car's state non-finite is [`SimError::NonFinite`] naming the env, the car and its
    /// state; that environment's episode is over (the next step resets it first, returning the
    /// reset observation in [`AutoReset::NextStep`]; with [`AutoReset::Disabled`] the caller
    /// resets it).
    ///
    /// # Errors
    /// [`SimError::Action`] for a non-finite action; [`SimError::Buffer`] for buffers of the
    /// wrong length; [`SimError::ResetNeeded`] when an environment must be reset first
    /// ([`AutoReset::Disabled`]); [`SimError::NonFinite`] as above.
    pub fn step(&mut self, actions: &[f32], bufs: StepBuffers) -> Result<(), SimError> {
        let n = self.num_envs();
        if actions.len() != 2 * n {
            return Err(SimError::Action(format!(
                "expected {} values (num_envs = {n} x (motor, steering)), got {}",
                2 * n,
                actions.len()
            )));
        }
        if let Some(i) = actions.iter().position(|a| !a.is_finite()) {
            return Err(SimError::Action(format!(
                "env {} {} is {} (actions must be finite; finite values are clipped to \
                 motor [{}, 1], steering [-1, 1])",
                i / 2,
                if i % 2 == 0 { "motor" } else { "steering" },
                actions[i],
                self.world.cfg.vehicle.min_motor
            )));
        }
        for (name, len) in [
            ("reward", bufs.reward.len()),
            ("terminated", bufs.terminated.len()),
            ("truncated", bufs.truncated.len()),
            ("info", bufs.info.len()),
        ] {
            if len != n {
                return Err(SimError::Buffer(format!(
                    "{name} buffer has {len} entries, expected {n}"
                )));
            }
        }
        self.check_obs(&bufs.obs)?;
        let same_step = self.autoreset == AutoReset::SameStep;
        if same_step {
            self.check_obs(&bufs.final_obs)?;
            match &bufs.final_info {
                Some(f) if f.len() == n => {}
                _ => {
                    return Err(SimError::Buffer(format!(
                        "SameStep autoreset needs a final_info buffer of {n} entries"
                    )))
                }
            }
        }
        if self.autoreset == AutoReset::Disabled && self.needs_reset.contains(&true) {
            let done: Vec<usize> = (0..n).filter(|&i| self.needs_reset[i]).collect();
            let shown: Vec<String> = done.iter().take(10).map(|i| i.to_string()).collect();
            return Err(SimError::ResetNeeded(format!(
                "{} environment(s) finished their episode ({}{}) and autoreset is disabled: \
                 reset them (all, or those with a mask) before stepping again",
                done.len(),
                shown.join(", "),
                if done.len() > 10 { ", ..." } else { "" }
            )));
        }
        let slots = self.slots(bufs.obs);
        let final_slots = self.slots(bufs.final_obs);
        let final_info_slots: Vec<Option<&mut EnvInfo>> = match bufs.final_info {
            Some(f) => f.iter_mut().map(Some).collect(),
            None => (0..n).map(|_| None).collect(),
        };
        let world = &*self.world;
        let autoreset = self.autoreset;
        let (envs, needs_reset) = (&mut self.envs, &mut self.needs_reset);
        in_pool(|| {
            envs.par_iter_mut()
                .zip(needs_reset.par_iter_mut())
                .zip(actions.par_chunks(2))
                .zip(slots)
                .zip(final_slots)
                .zip(final_info_slots)
                .zip(bufs.reward.par_iter_mut())
                .zip(bufs.terminated.par_iter_mut())
                .zip(bufs.truncated.par_iter_mut())
                .zip(bufs.info.par_iter_mut())
                .enumerate()
                .try_for_each(
                    |(
                        i,
                        (
                            (
                                (
                                    (
                                        (((((env, needs), action), slot), final_slot), final_info),
                                        reward,
                                    ),
                                    terminated,
                                ),
                                truncated,
                            ),
                            info,
                        ),
                    )| {
                        if autoreset == AutoReset::NextStep && *needs {
                            env.reset(world, None)?;
                            *needs = false;
                            env.observe(world, slot);
                            *info = env.info(world);
                            (*reward, *terminated, *truncated) = (0.0, false, false);
                            return Ok(());
                        }
                        if same_step && *needs {
                            // An error ended its episode in an earlier step.
                            env.reset(world, None)?;
                            *needs = false;
                        }
                        let control = Control {
                            motor: action[0],
                            steer: action[1],
                        };
                        let StepOutcome {
                            reward: r,
                            terminated: te,
                            truncated: tr,
                        } = env.step(world, control).map_err(|e| {
                            *needs = true; // its episode is over: a reset comes first
                            e.in_env(i)
                        })?;
                        (*reward, *terminated, *truncated) = (r, te, tr);
                        let done = te || tr;
                        if same_step && done {
                            env.observe(world, final_slot);
                            if let Some(fi) = final_info {
                                *fi = env.info(world);
                            }
                            env.reset(world, None)?;
                        } else if done {
                            // NextStep resets it on the next step; Disabled refuses to step it.
                            *needs = true;
                        }
                        env.observe(world, slot);
                        *info = env.info(world);
                        Ok(())
                    },
                )
        })
    }
}
