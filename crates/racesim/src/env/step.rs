//! The phases of one physics step of [`Env::step`], in the order it runs them: drivers,
//! integration (and the state check), collisions and contact, progress and race result, the
//! episode's end; then the agent step's reward.

use super::{CollisionMode, Env, RaceResult, World, MAX_CARS, STATE_FIELDS};
use crate::config::DT_S;
use crate::contact_response::tolerant_footprint;
use crate::error::SimError;
use crate::geometry::Obb;
use crate::overlap::car_contacts;
use crate::reward::step_reward;
use crate::vehicle::{CarState, Control};

impl Env {
    /// Drivers: the controls of this physics step, the ego's first (its command `ego` given
    /// now, applied after the actuator delay), then the opponents', whose drivers decide at
    /// their own rate (every `driver_period_steps`, from the episode's decision phase on;
    /// before their first decision they hold the zero command).
    pub(super) fn drive(&mut self, world: &World, ego: Control) -> [Control; MAX_CARS] {
        let cfg = &world.cfg;
        let period = cfg.driver_period_steps;
        if !self.drivers.is_empty() && self.physics_steps % period == self.decision_phase_steps {
            let period_s = (DT_S * cfg.driver_period_steps as f64) as f32;
            let mut drivers = std::mem::take(&mut self.drivers);
            for (k, d) in drivers.iter_mut().enumerate() {
                self.driver_controls[k] = self.decide(world, k + 1, d, period_s);
            }
            self.drivers = drivers;
        }
        let mut controls = [Control::default(); MAX_CARS];
        controls[0] = self.ego_delay.push(ego);
        controls[1..self.cars.len()].copy_from_slice(&self.driver_controls);
        controls
    }

    /// Integration: every car moves one physics step under its control (a car crashed in
    /// terminate mode stays where it is). Returns the cars before the move.
    pub(super) fn integrate(
        &mut self,
        world: &World,
        controls: &[Control],
    ) -> [CarState; MAX_CARS] {
        let cfg = &world.cfg;
        let n = self.cars.len();
        let before = std::array::from_fn(|i| {
            if i < n {
                self.cars[i]
            } else {
                CarState::default()
            }
        });
        for i in 0..n {
            if !(self.crashed[i] && cfg.collision == CollisionMode::Terminate) {
                self.cars[i].advance(&cfg.vehicle_model, controls[i], &cfg.vehicle, DT_S);
            }
        }
        self.physics_steps += 1;
        before
    }

    /// The state check after the cars moved: every car's state (x, y, yaw, speed, steer, yaw
    /// rate, slip) must be finite and inside the bounds of the `state` observation
    /// ([`World::state_bounds`], a rounding's slack allowed), whatever the vehicle model; else
    /// the error names the car, the value and its bounds, and the whole state. Two comparisons
    /// per value (a NaN fails both).
    pub(super) fn check_states(&self, world: &World) -> Result<(), SimError> {
        let bounds = &world.state_bounds;
        for (i, c) in self.cars.iter().enumerate() {
            let values = [c.x, c.y, c.yaw, c.speed, c.steer, c.yaw_rate, c.slip];
            let inside = |k: usize| values[k] >= bounds[k].0 && values[k] <= bounds[k].1;
            if (0..values.len()).all(inside) {
                continue;
            }
            let k = (0..values.len()).find(|&k| !inside(k)).unwrap_or(0);
            let who = if i == 0 {
                "the ego".to_string()
            } else {
                format!("opponent {i}")
            };
            let state: Vec<String> = STATE_FIELDS
                .iter()
                .zip(values)
                .map(|(name, v)| format!("{name} {v:?}"))
                .collect();
            return Err(SimError::NonFinite(format!(
                "car {i} ({who}, {} model) left the simulated range at physics step {} of its \
                 episode: {} {:?} is outside [{}, {}] (state: {}); the episode is over: reset it",
                world.cfg.vehicle_model.name(),
                self.physics_steps,
                STATE_FIELDS[k],
                values[k],
                bounds[k].0,
                bounds[k].1,
                state.join(", ")
            )));
        }
        Ok(())
    }

    /// Collisions and contact: flags every car whose footprint touches a wall, an obstacle
    /// or another car (the ego's touch is this step's collision; in terminate mode the car
    /// is crashed); in contact mode the touching moves from `before` are resolved. Returns
    /// whether contacts moved cars.
    pub(super) fn collide(&mut self, world: &World, before: &[CarState]) -> bool {
        let cfg = &world.cfg;
        let n = self.cars.len();
        let mut footprints = [Obb::new(Default::default(), 0.0, 0.0, 0.0); MAX_CARS];
        for i in 0..n {
            footprints[i] = self.cars[i].footprint(&cfg.vehicle);
        }
        let mut touched = [false; MAX_CARS];
        for i in 0..n {
            let contact = car_contacts(&world.track, &footprints[..n], i, &self.obstacles);
            if contact.any() {
                touched[i] = true;
                if i == 0 {
                    self.ego_contact |= contact;
                }
                if cfg.collision == CollisionMode::Terminate {
                    self.crashed[i] = true;
                }
            }
        }
        let resolve = cfg.collision == CollisionMode::Contact && touched[..n].contains(&true);
        if resolve {
            self.resolve_contacts(world, &before[..n], &touched[..n]);
        }
        resolve
    }

    /// Progress and race result: every car's progress tracker sees its new pose, then the
    /// race is decided once someone finishes (after every car has moved, so a dead heat
    /// is a loss).
    pub(super) fn advance_progress(&mut self, world: &World) {
        let track = &*world.track;
        let time_s = self.physics_steps as f64 * DT_S;
        for (p, car) in self.progress.iter_mut().zip(&self.cars) {
            p.update(track, car.position(), car.heading(), time_s);
        }
        if self.cars.len() > 1 && self.race == RaceResult::Undecided {
            let done = |i: usize| self.progress[i].driven_m() >= self.race_distance_m[i];
            if (1..self.cars.len()).any(done) {
                self.race = RaceResult::Lost;
            } else if done(0) {
                self.race = RaceResult::Won;
            }
        }
    }

    /// Whether the episode ends after this physics step: `(terminated, truncated)`, the
    /// ego's collision in terminate mode first, then the time limit.
    pub(super) fn episode_end(&self, world: &World) -> (bool, bool) {
        let cfg = &world.cfg;
        if self.ego_contact.any() && cfg.collision == CollisionMode::Terminate {
            (true, false)
        } else {
            (false, self.physics_steps >= cfg.max_episode_steps)
        }
    }

    /// Reward: the agent step's score from the ego's progress since `progress_before`
    /// (laps), its collision and its steering change; counts the agent step.
    pub(super) fn reward(&mut self, world: &World, ego: Control, progress_before: f64) -> f32 {
        self.agent_steps += 1;
        let delta = self.progress[0].progress_laps(&world.track) - progress_before;
        let reward = step_reward(
            &world.cfg.reward,
            delta,
            self.ego_contact.any(),
            ego.steer - self.prev_steer,
        );
        self.prev_steer = ego.steer;
        self.episode_return += reward as f64;
        reward
    }

    /// Contact mode: rapier resolves this physics step's moves from `before` (see
    /// [`crate::contact_response`]). A car whose resolved pose still overlaps something it was clear of
    /// before the step falls back to its pose before the step, stopped.
    fn resolve_contacts(&mut self, world: &World, before: &[CarState], touched: &[bool]) {
        let n = self.cars.len();
        let vehicle = &world.cfg.vehicle;
        let track = &*world.track;
        self.contact
            .get(track, vehicle, n, &self.obstacles)
            .resolve(before, &mut self.cars, touched);
        let was: Vec<Obb> = before
            .iter()
            .map(|c| tolerant_footprint(c, vehicle))
            .collect();
        for _ in 0..n {
            let now: Vec<Obb> = self
                .cars
                .iter()
                .map(|c| tolerant_footprint(c, vehicle))
                .collect();
            let mut changed = false;
            for i in 0..n {
                let stopped = CarState {
                    speed: 0.0,
                    yaw_rate: 0.0,
                    slip: 0.0,
                    wheel_speed_front_radps: 0.0,
                    wheel_speed_rear_radps: 0.0,
                    ..before[i]
                };
                if self.cars[i] != stopped
                    && car_contacts(track, &now, i, &self.obstacles).any()
                    && !car_contacts(track, &was, i, &self.obstacles).any()
                {
                    self.cars[i] = stopped;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }
}
