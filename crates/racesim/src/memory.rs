//! What a batch of environments needs in memory, checked against what the machine has before
//! anything is allocated (a batch too large for the machine is refused, not aborted on).

use crate::env::{CollisionMode, World, STATE_DIM};
use crate::error::SimError;

/// Observation sets held per environment: the binding's observation and final-observation
/// buffers, the fresh arrays a step returns, the caller keeping the previous step's, and the
/// environment's scratch.
pub const OBS_SETS_PER_ENV: u64 = 5;
/// An environment's own state besides observations (cars, trackers, drivers, scratch), bytes.
pub const ENV_STATE_BYTES: u64 = 8 << 10;
/// A contact-mode environment's physics world (rapier2d bodies and colliders), bytes.
pub const CONTACT_WORLD_BYTES: u64 = 64 << 10;
/// Share of the available memory one batch may plan to use.
pub const MAX_MEMORY_FRACTION: f64 = 0.8;
/// What a batch may plan to use where the available memory cannot be read, bytes (1 TiB).
pub const FALLBACK_MEMORY_BYTES: u64 = 1 << 40;

/// Memory available to this process without swapping, bytes (Linux: `MemAvailable` of
/// `/proc/meminfo`); `None` where it cannot be read.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// Whether `bytes` can be allocated now: within [`MAX_MEMORY_FRACTION`] of the available
/// memory, and obtainable (reserved and at once released, so an address-space limit such as
/// `ulimit -v` is seen too, which the available memory does not show). Builds that allocate
/// in many pieces (loading a track, decoding a map image) ask this first with their peak, so
/// they are refused with a message instead of aborting halfway. `Err` says why, in words.
///
/// # Errors
/// A message saying how many bytes are needed and how many are available, or that the
/// allocation failed.
pub fn allocatable(bytes: u64) -> Result<(), String> {
    if let Some(a) = available_bytes() {
        if bytes as f64 > a as f64 * MAX_MEMORY_FRACTION {
            return Err(format!(
                "about {}, more than {:.0}% of the {} of memory available",
                human_bytes(bytes as u128),
                100.0 * MAX_MEMORY_FRACTION,
                human_bytes(a as u128)
            ));
        }
    }
    let mut probe: Vec<u8> = Vec::new();
    probe.try_reserve_exact(bytes as usize).map_err(|_| {
        format!(
            "about {}, which this process cannot allocate (an address-space limit?)",
            human_bytes(bytes as u128)
        )
    })
}

/// Bytes of one environment's observations of `world` (every observed sensor and the state
/// once).
pub fn observation_bytes(world: &World) -> u64 {
    (world.lidar_len() * 4 + world.camera_len() + world.occupancy_len() + STATE_DIM * 4) as u64
}

/// Bytes one environment of `world` needs: its observations ([`OBS_SETS_PER_ENV`] sets), its
/// state, and its physics world in contact mode.
pub fn env_bytes(world: &World) -> u64 {
    let contact = if world.cfg.collision == CollisionMode::Contact {
        CONTACT_WORLD_BYTES
    } else {
        0
    };
    OBS_SETS_PER_ENV * observation_bytes(world) + ENV_STATE_BYTES + contact
}

/// A byte count for people: "26.0 GB".
pub fn human_bytes(b: u128) -> String {
    const UNITS: [&str; 6] = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1000.0 && u < UNITS.len() - 1 {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// Refuses `num_envs` environments of `world` when they need more than
/// [`MAX_MEMORY_FRACTION`] of the available memory, saying how much and why.
///
/// # Errors
/// [`SimError::Config`] saying how much memory the batch needs and how much there is.
pub fn check_batch(world: &World, num_envs: usize) -> Result<(), SimError> {
    let per_env = env_bytes(world) as u128;
    let needed = per_env * num_envs as u128;
    let (limit, what) = match available_bytes() {
        Some(a) => (
            (a as f64 * MAX_MEMORY_FRACTION) as u128,
            format!(
                "{:.0}% of the {} of memory available",
                100.0 * MAX_MEMORY_FRACTION,
                human_bytes(a as u128)
            ),
        ),
        None => (
            FALLBACK_MEMORY_BYTES as u128,
            format!(
                "{} (the available memory cannot be read here)",
                human_bytes(FALLBACK_MEMORY_BYTES as u128)
            ),
        ),
    };
    if needed <= limit {
        return Ok(());
    }
    Err(SimError::Config(format!(
        "num_envs = {num_envs} needs about {} ({num_envs} environments x {}: observations of {} \
         x {OBS_SETS_PER_ENV} copies, plus state{}), more than {what}; use fewer environments \
         or smaller sensors",
        human_bytes(needed),
        human_bytes(per_env),
        human_bytes(observation_bytes(world) as u128),
        if world.cfg.collision == CollisionMode::Contact {
            " and a contact physics world"
        } else {
            ""
        }
    )))
}
