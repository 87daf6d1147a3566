//! The contact response for `collision = contact`: cars bump off walls, obstacles and each other
//! and lose speed instead of passing through (or ending the episode).
//!
//! **Model.** The cars stay kinematic bicycles; rapier2d only resolves the physics steps in
//! which a car's exact move (the bicycle's arc) would overlap something, as found by the exact
//! SAT tests of [`crate::overlap`]. Then every car becomes a rapier dynamic box at its pose
//! before the step, moving with the velocity that would carry it to its desired pose (linear at
//! the footprint's center, angular from the heading change); the walls are fixed polylines and
//! the obstacles fixed boxes. One rapier step later a car that was in contact takes the resolved
//! pose, and its speed becomes its resolved velocity along the new heading (clamped to
//! `[0, desired]`): a head-on hit stops it, a glancing one slows it and turns it along the wall.
//! Its steering angle is kept. Steps without any contact never touch rapier, so the exact arc
//! integration and the speed of the other modes are kept everywhere else.
//!
//! **Guarantee.** rapier sees the contacts ahead of time (a prediction distance larger than a
//! step's motion) and keeps penetrations under 0.1 mm; should a resolved footprint still sink
//! deeper than [`PENETRATION_TOLERANCE_M`] into something (an unsolvable squeeze), that car
//! falls back to its pose before the step with speed 0. So a car never ends a step more than
//! 1 mm inside a wall, an obstacle or another car that it was not already in.

use crate::config::{VehicleParams, DT_S};
use crate::geometry::Obb;
use crate::track::Track;
use crate::vehicle::CarState;
use parry2d::math::Vector;
use rapier2d::math::Pose;
use rapier2d::prelude::{
    ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};

/// Contacts are searched this far ahead of the bodies, meters: more than a car moves in one
/// physics step (5 m/s x 10 ms = 5 cm, plus the swing of a corner while turning).
pub const PREDICTION_M: f32 = 0.1;
/// Penetration rapier may leave (its allowed linear error), meters.
pub const ALLOWED_PENETRATION_M: f32 = 1e-4;
/// A resolved car may sink at most this deep into what it touches, meters; deeper, it falls
/// back to its pose before the step (stopped).
pub const PENETRATION_TOLERANCE_M: f32 = 1e-3;
/// Friction coefficient of car-wall and car-car contacts (low: cars slide along walls).
pub const FRICTION: f32 = 0.1;
/// Restitution of the contacts (0: no bounce).
pub const RESTITUTION: f32 = 0.0;

/// One environment's rapier world: static walls, this episode's obstacles, one body per car.
pub struct ContactWorld {
    world: PhysicsWorld,
    cars: Vec<RigidBodyHandle>,
    obstacle_body: RigidBodyHandle,
    obstacles: Vec<ColliderHandle>,
    center_offset_m: f32,
}

impl std::fmt::Debug for ContactWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactWorld")
            .field("cars", &self.cars.len())
            .field("obstacles", &self.obstacles.len())
            .finish()
    }
}

impl ContactWorld {
    /// A world with the track's walls and `num_cars` car bodies (placed by [`Self::resolve`]).
    pub fn new(track: &Track, vehicle: &VehicleParams, num_cars: usize) -> ContactWorld {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = DT_S as f32;
        world.integration_parameters.length_unit = 1.0;
        world.integration_parameters.normalized_prediction_distance = PREDICTION_M;
        world.integration_parameters.normalized_allowed_linear_error = ALLOWED_PENETRATION_M;
        let walls = world.insert_body(RigidBodyBuilder::fixed());
        for wall in &track.walls {
            // One-sided walls (no ghost normals at the vertices): parry's solid side is the left
            // of each segment, ours the right (the drivable area is on a wall's left), so the
            // vertices go in reverse.
            let points: Vec<Vector> = wall.points.iter().rev().copied().collect();
            let n = points.len() as u32;
            let segments = if wall.closed { n } else { n - 1 };
            let indices: Vec<[u32; 2]> = (0..segments).map(|i| [i, (i + 1) % n]).collect();
            let collider = ColliderBuilder::oriented_polyline(points, Some(indices))
                .friction(FRICTION)
                .restitution(RESTITUTION);
            world.insert_collider(collider, Some(walls));
        }
        let obstacle_body = world.insert_body(RigidBodyBuilder::fixed());
        let cars = (0..num_cars)
            .map(|_| {
                let body = RigidBodyBuilder::dynamic().gravity_scale(0.0);
                let h = world.insert_body(body);
                let collider =
                    ColliderBuilder::cuboid(0.5 * vehicle.length_m, 0.5 * vehicle.width_m)
                        .friction(FRICTION)
                        .restitution(RESTITUTION);
                world.insert_collider(collider, Some(h));
                h
            })
            .collect();
        ContactWorld {
            world,
            cars,
            obstacle_body,
            obstacles: Vec::new(),
            center_offset_m: vehicle.center_offset_m(),
        }
    }

    /// Replaces the obstacles (a new episode's placement).
    pub fn set_obstacles(&mut self, obstacles: &[Obb]) {
        for h in self.obstacles.drain(..) {
            self.world.remove_collider(h);
        }
        for o in obstacles {
            let yaw = o.axis.y.atan2(o.axis.x);
            let collider = ColliderBuilder::cuboid(o.half_length, o.half_width)
                .position(Pose::new(o.center, yaw))
                .friction(FRICTION)
                .restitution(RESTITUTION);
            let h = self
                .world
                .insert_collider(collider, Some(self.obstacle_body));
            self.obstacles.push(h);
        }
    }

    /// Resolves one physics step in which some cars' desired moves collide: every car moves
    /// from `before[i]` towards `desired[i]` under rapier's contact solver, and the cars with
    /// `touched[i]` take the resolved pose and speed in `desired[i]` (the others keep their
    /// exact move).
    pub fn resolve(&mut self, before: &[CarState], desired: &mut [CarState], touched: &[bool]) {
        let dt = DT_S as f32;
        let c = self.center_offset_m;
        for (i, &h) in self.cars.iter().enumerate() {
            let body = &mut self.world.bodies[h];
            let from = before[i].point_ahead(c);
            let to = desired[i].point_ahead(c);
            body.set_position(Pose::new(from, before[i].yaw as f32), true);
            let turn = wrap_angle(desired[i].yaw - before[i].yaw) as f32;
            body.set_linvel((to - from) / dt, true);
            body.set_angvel(turn / dt, true);
        }
        self.world.step();
        for (i, &h) in self.cars.iter().enumerate() {
            if !touched[i] {
                continue;
            }
            let body = &self.world.bodies[h];
            let pose = body.position();
            let yaw = pose.rotation.angle() as f64;
            let heading = Vector::new(yaw.cos() as f32, yaw.sin() as f32);
            let center = pose.translation;
            let speed = (body.linvel().dot(heading) as f64).clamp(0.0, desired[i].speed.max(0.0));
            // The drift model's wheels keep rolling with the car: scaled with its speed.
            let wheel_scale = if desired[i].speed > 0.0 {
                speed / desired[i].speed
            } else {
                0.0
            };
            desired[i] = CarState {
                x: center.x as f64 - c as f64 * yaw.cos(),
                y: center.y as f64 - c as f64 * yaw.sin(),
                yaw,
                speed,
                steer: desired[i].steer,
                wheel_speed_front_radps: desired[i].wheel_speed_front_radps * wheel_scale,
                wheel_speed_rear_radps: desired[i].wheel_speed_rear_radps * wheel_scale,
                // A bump resets the single-track models' yaw rate and slip (0 for the kinematic car).
                ..CarState::default()
            };
        }
    }
}

/// The footprint shrunk by the penetration tolerance on every side (for the overlap checks
/// after a resolved step).
pub fn tolerant_footprint(car: &CarState, vehicle: &VehicleParams) -> Obb {
    let t = 2.0 * PENETRATION_TOLERANCE_M;
    Obb::new(
        car.point_ahead(vehicle.center_offset_m()),
        car.yaw as f32,
        vehicle.length_m - t,
        vehicle.width_m - t,
    )
}

/// `a` wrapped to `(-pi, pi]`.
fn wrap_angle(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

/// An environment's [`ContactWorld`], built at its first contact. Cloning gives an empty slot
/// (rapier worlds are not clonable; the clone builds its own at its next contact).
#[derive(Debug, Default)]
pub struct ContactSlot(Option<Box<ContactWorld>>);

impl Clone for ContactSlot {
    fn clone(&self) -> Self {
        ContactSlot(None)
    }
}

impl ContactSlot {
    /// The world, built on first use with the track's walls and the episode's `obstacles`.
    pub fn get(
        &mut self,
        track: &Track,
        vehicle: &VehicleParams,
        num_cars: usize,
        obstacles: &[Obb],
    ) -> &mut ContactWorld {
        self.0.get_or_insert_with(|| {
            let mut w = ContactWorld::new(track, vehicle, num_cars);
            w.set_obstacles(obstacles);
            Box::new(w)
        })
    }

    /// A new episode: the built world (if any) takes the new obstacles.
    pub fn reset(&mut self, obstacles: &[Obb]) {
        if let Some(w) = self.0.as_mut() {
            w.set_obstacles(obstacles);
        }
    }
}
