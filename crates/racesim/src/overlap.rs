//! Exact footprint overlaps (what a car touched): car rectangles against wall segments,
//! obstacles and each other. The `collision="contact"` response to them is
//! [`crate::contact_response`].
//!
//! No time-to-collision guess from the scan: the footprint rectangle itself is
//! tested (separating axes) against every wall segment in the grid cells it
//! overlaps, and against every other body.

use crate::geometry::Obb;
use crate::track::Track;
use parry2d::math::Vector;

/// Whether `body` touches any wall of `track`.
pub fn hits_wall(track: &Track, body: &Obb) -> bool {
    let r = body.bounding_radius();
    let lo = body.center - Vector::splat(r);
    let hi = body.center + Vector::splat(r);
    let segments = track.segments();
    let mut hit = false;
    track.grid().for_each_in_box(lo, hi, |i| {
        if !hit && body.intersects_segment(&segments[i as usize]) {
            hit = true;
        }
    });
    hit
}

/// Whether two bodies overlap (cheap circle rejection, then the exact rectangle test).
pub fn bodies_overlap(a: &Obb, b: &Obb) -> bool {
    let r = a.bounding_radius() + b.bounding_radius();
    if (a.center - b.center).length_squared() > r * r {
        return false;
    }
    a.intersects_obb(b)
}

/// What a body collided with this step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Contact {
    /// Touched a wall.
    pub wall: bool,
    /// Touched another car.
    pub car: bool,
    /// Touched a static obstacle.
    pub obstacle: bool,
}

impl Contact {
    /// Any contact at all.
    pub fn any(&self) -> bool {
        self.wall || self.car || self.obstacle
    }
}

impl std::ops::BitOrAssign for Contact {
    /// Adds `other`'s contacts (what a body touched over several physics steps).
    fn bitor_assign(&mut self, other: Contact) {
        self.wall |= other.wall;
        self.car |= other.car;
        self.obstacle |= other.obstacle;
    }
}

/// Contacts of car `index` among `cars` (all footprints) and `obstacles`.
pub fn car_contacts(track: &Track, cars: &[Obb], index: usize, obstacles: &[Obb]) -> Contact {
    let me = &cars[index];
    Contact {
        wall: hits_wall(track, me),
        car: cars
            .iter()
            .enumerate()
            .any(|(j, o)| j != index && bodies_overlap(me, o)),
        obstacle: obstacles.iter().any(|o| bodies_overlap(me, o)),
    }
}
