//! The per-step reward (the seed paper's terms; see [`RewardConfig`]).

use crate::config::RewardConfig;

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
