//! Exact footprint overlaps (racesim::overlap) against hand-built cases: a car against wall
//! segments, two cars against each other, the ring's walls hit exactly where its geometry says.

mod common;

use racesim::config::VehicleParams;
use racesim::geometry::{Obb, Segment};
use racesim::overlap::{bodies_overlap, hits_wall};
use racesim::Vector;

#[test]
fn footprint_against_segments_hand_built() {
    // A 0.58 x 0.31 car centered at the origin facing +x.
    let car = Obb::new(Vector::ZERO, 0.0, 0.58, 0.31);
    let wall =
        |ax: f32, ay: f32, bx: f32, by: f32| Segment::new(Vector::new(ax, ay), Vector::new(bx, by));
    // Vertical wall just touching / 1 mm past the front bumper.
    assert!(car.intersects_segment(&wall(0.29, -1.0, 0.29, 1.0)));
    assert!(!car.intersects_segment(&wall(0.291, -1.0, 0.291, 1.0)));
    // Diagonal wall near a corner: the corner (0.29, 0.155) lies on x + y = 0.445.
    assert!(car.intersects_segment(&wall(0.0, 0.444, 0.444, 0.0)));
    assert!(!car.intersects_segment(&wall(0.0, 0.446, 0.446, 0.0)));
    // A segment entirely inside the footprint.
    assert!(car.intersects_segment(&wall(-0.1, 0.0, 0.1, 0.0)));
    // Rotated 90 degrees: now 0.155 m half-extent along x.
    let turned = Obb::new(Vector::ZERO, std::f32::consts::FRAC_PI_2, 0.58, 0.31);
    assert!(!turned.intersects_segment(&wall(0.16, -1.0, 0.16, 1.0)));
    assert!(turned.intersects_segment(&wall(0.15, -1.0, 0.15, 1.0)));
}

#[test]
fn footprints_against_each_other_hand_built() {
    let a = Obb::new(Vector::ZERO, 0.0, 0.58, 0.31);
    // Side by side with a 1 cm gap, then touching.
    assert!(!bodies_overlap(
        &a,
        &Obb::new(Vector::new(0.0, 0.32), 0.0, 0.58, 0.31)
    ));
    assert!(bodies_overlap(
        &a,
        &Obb::new(Vector::new(0.0, 0.30), 0.0, 0.58, 0.31)
    ));
    // Rotated 45 degrees near the front-left corner: bounding boxes overlap, rectangles do not.
    let b = Obb::new(
        Vector::new(0.52, 0.38),
        std::f32::consts::FRAC_PI_4,
        0.58,
        0.31,
    );
    let (bmin, _) = b
        .corners()
        .iter()
        .fold((Vector::splat(f32::MAX), 0), |(m, _), c| (m.min(*c), 0));
    assert!(bmin.x < 0.29 && bmin.y < 0.155, "AABBs overlap");
    assert!(!bodies_overlap(&a, &b));
    let b2 = Obb::new(
        Vector::new(0.45, 0.30),
        std::f32::consts::FRAC_PI_4,
        0.58,
        0.31,
    );
    assert!(bodies_overlap(&a, &b2));
}

#[test]
fn walls_are_hit_exactly_on_the_ring() {
    let track = common::ring(10.0, 1.0, 720);
    let p = VehicleParams::default();
    // A car on the centerline, tangent, is clear; pushed outward until its corner reaches r = 11.
    let clear = Obb::new(
        Vector::new(10.0, 0.0),
        std::f32::consts::FRAC_PI_2,
        p.length_m,
        p.width_m,
    );
    assert!(!hits_wall(&track, &clear));
    let near = Obb::new(
        Vector::new(10.8, 0.0),
        std::f32::consts::FRAC_PI_2,
        p.length_m,
        p.width_m,
    );
    assert!(
        !hits_wall(&track, &near),
        "outer edge at 10.955 < 11 - sagitta"
    );
    let touching = Obb::new(
        Vector::new(10.9, 0.0),
        std::f32::consts::FRAC_PI_2,
        p.length_m,
        p.width_m,
    );
    assert!(hits_wall(&track, &touching), "outer edge at 11.055 > 11");
}
