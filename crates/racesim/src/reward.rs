//! The per-step reward (the seed paper's terms; see [`RewardConfig`]).

use crate::error::SimError;

/// Reward for one agent step: `delta_progress_laps` is the signed change of
/// cumulative progress (laps), `collided` whether the ego car collided during the
/// step, `steer_change` the change of the normalized steering command.
pub fn step_reward(
    cfg: &RewardConfig,
    delta_progress_laps: f64,
    collided: bool,
    steer_change: f32,
) -> f32 {
    let mut r = cfg.progress_scale as f64 * delta_progress_laps;
    if collided {
        r += cfg.collision_penalty as f64;
    }
    r -= cfg.steer_change_penalty as f64 * steer_change.abs() as f64;
    r as f32
}

/// Reward terms (the seed paper's, all configurable).
///
/// `reward = progress_scale * (P_t - P_{t-1}) + collision_penalty * [collided]
///           - steer_change_penalty * |steer_t - steer_{t-1}|`
/// where `P` is the cumulative progress in laps and `steer` the normalized steering command
/// in `[-1, 1]` (after clipping; `steer_{-1} = 0` at an episode's start). The paper writes an
/// absolute value around the progress difference, which would reward driving backwards; we
/// use the signed difference. Each scenario picks [`RewardConfig::single_agent`] or
/// [`RewardConfig::multi_agent`] (see `ScenarioKind::reward`).
#[derive(Clone, Debug, PartialEq)]
pub struct RewardConfig {
    /// Reward per lap of progress (100 * delta progress).
    pub progress_scale: f32,
    /// Added once on the step the ego car collides (negative).
    pub collision_penalty: f32,
    /// Weight of the steering-change penalty (0.1 in the paper's multi-agent setup, 0 alone).
    pub steer_change_penalty: f32,
}

/// An interval of allowed values, `[low, high]`, or `(low, high]` when `low_open`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower end.
    pub low: f64,
    /// Upper end (included).
    pub high: f64,
    /// Whether `low` itself is excluded.
    pub low_open: bool,
}

impl Range {
    /// Whether `x` lies in the interval (NaN never does).
    pub fn contains(&self, x: f64) -> bool {
        (if self.low_open {
            x > self.low
        } else {
            x >= self.low
        }) && x <= self.high
    }

    /// The interval in words: `in (0, 1000000]`.
    pub fn describe(&self) -> String {
        format!(
            "in {}{}, {}]",
            if self.low_open { "(" } else { "[" },
            self.low,
            self.high
        )
    }
}

/// Largest magnitude of a reward term: 10^4 times the paper's progress scale (100). A larger
/// term is a typo, not a reward design, and keeps f32 rewards and f64 returns finite.
pub const MAX_REWARD_TERM: f64 = 1e6;

impl RewardConfig {
    /// The names of the terms, as [`RewardConfig::set`] takes them (the field names).
    pub const TERMS: &'static [&'static str] = &[
        "progress_scale",
        "collision_penalty",
        "steer_change_penalty",
    ];

    /// The allowed values of each term, in the order of [`RewardConfig::TERMS`], defined once
    /// here (the Dreamer command line reads them through `racesim.REWARD_RANGES`): progress
    /// rewarded or not counted (a scale >= 0; a negative one rewards driving backwards), a
    /// collision penalized (<= 0), a steering change penalized (a weight >= 0), each at most
    /// [`MAX_REWARD_TERM`] in magnitude. (A zero term isolates the others.)
    pub const RANGES: [(&'static str, Range); 3] = [
        (
            "progress_scale",
            Range {
                low: 0.0,
                high: MAX_REWARD_TERM,
                low_open: false,
            },
        ),
        (
            "collision_penalty",
            Range {
                low: -MAX_REWARD_TERM,
                high: 0.0,
                low_open: false,
            },
        ),
        (
            "steer_change_penalty",
            Range {
                low: 0.0,
                high: MAX_REWARD_TERM,
                low_open: false,
            },
        ),
    ];

    /// Checks every term lies in its range ([`RewardConfig::RANGES`]).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first term out of its range.
    pub fn validate(&self) -> Result<(), SimError> {
        for ((name, v), (_, range)) in self.terms().into_iter().zip(Self::RANGES) {
            if !range.contains(v as f64) {
                return Err(SimError::Config(format!(
                    "reward {name} must be {}, got {v}",
                    range.describe()
                )));
            }
        }
        Ok(())
    }

    /// The seed paper's single-agent reward: 100 per lap of progress, -1 on a collision.
    pub fn single_agent() -> Self {
        RewardConfig {
            progress_scale: 100.0,
            collision_penalty: -1.0,
            steer_change_penalty: 0.0,
        }
    }

    /// The seed paper's multi-agent reward: the single-agent terms and -0.1 per unit of
    /// change of the normalized steering command.
    pub fn multi_agent() -> Self {
        RewardConfig {
            steer_change_penalty: 0.1,
            ..Self::single_agent()
        }
    }

    /// Every term as (name, value), in the order of [`RewardConfig::TERMS`].
    pub fn terms(&self) -> [(&'static str, f32); 3] {
        [
            ("progress_scale", self.progress_scale),
            ("collision_penalty", self.collision_penalty),
            ("steer_change_penalty", self.steer_change_penalty),
        ]
    }

    /// Sets the term `name` (one of [`RewardConfig::TERMS`]) to `value`, which must lie in
    /// the term's range ([`RewardConfig::RANGES`]).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not a term (the error lists them) or `value` is out
    /// of its range.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        let slot = match name {
            "progress_scale" => &mut self.progress_scale,
            "collision_penalty" => &mut self.collision_penalty,
            "steer_change_penalty" => &mut self.steer_change_penalty,
            _ => return Err(SimError::unknown("reward term", name, Self::TERMS)),
        };
        let range = Self::RANGES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, r)| r)
            .expect("every term has a range");
        if !range.contains(value) {
            return Err(SimError::Config(format!(
                "reward {name} must be {}, got {value}",
                range.describe()
            )));
        }
        *slot = value as f32;
        Ok(())
    }
}

impl Default for RewardConfig {
    /// The single-agent reward.
    fn default() -> Self {
        Self::single_agent()
    }
}
