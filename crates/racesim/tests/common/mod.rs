//! Test tracks built from analytic shapes.
#![allow(dead_code)]

use racesim::track::{Track, Wall};
use racesim::Vector;

/// A circular track: centerline radius `r` m driven counter-clockwise, `half_width` m each side.
pub fn ring(r: f32, half_width: f32, n: usize) -> Track {
    let pts = |rad: f32| -> Vec<Vector> {
        (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                Vector::new(rad * a.cos(), rad * a.sin())
            })
            .collect()
    };
    let center = pts(r);
    let outer = pts(r + half_width); // right of the driving direction, CCW: track on its left
    let mut inner = pts(r - half_width); // left of the driving direction, reversed
    inner.reverse();
    Track::from_parts(
        "ring",
        "test ring",
        center,
        vec![half_width; n],
        vec![half_width; n],
        vec![
            Wall {
                points: outer,
                closed: true,
            },
            Wall {
                points: inner,
                closed: true,
            },
        ],
    )
    .expect("valid ring")
}
