//! Exact 2D primitives shared by the tracks, the sensors and the collision checks.
//!
//! Walls are line segments in f32 (parry's [`Vector`](parry2d::math::Vector)). By convention every wall
//! segment `a -> b` has the drivable area on its *left* (counter-clockwise
//! normal `perp(b - a)` points into the track); sensors use this to cull back faces.
//! Geometry that is built once per track and must not round (wall offsets, contours,
//! the sensors' precomputed lists) works on f64 points ([`p64`]).

mod flood_fill;
mod obb;
pub mod p64;
mod segment;
mod segment_grid;

pub use flood_fill::flood_fill;
pub use obb::Obb;
pub use segment::{cross, ray_hit_from_sides, ray_segment, Segment};
pub use segment_grid::SegmentGrid;
