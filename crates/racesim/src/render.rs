//! Top-down debug rendering of a whole track: floor, walls, cars with heading
//! marks, the ego's LiDAR rays and a few lines of text (tiny embedded 3x5 font;
//! [`Overlay`] writes an environment's status as those lines).
//! Also [`write_png`], for saving any RGB image.

use crate::geometry::{flood_fill, Obb};
use crate::track::Track;
use parry2d::math::Vector;
use std::io::BufWriter;
use std::path::Path;

/// A car (or obstacle) to draw: its footprint and its color.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarView {
    /// Footprint; `axis` is the heading.
    pub footprint: Obb,
    /// Fill color, RGB.
    pub color: [u8; 3],
}

/// A LiDAR scan to draw as rays from its origin.
#[derive(Clone, Copy, Debug)]
pub struct LidarView<'a> {
    /// Sensor position, meters.
    pub origin: Vector,
    /// Sensor heading, radians.
    pub yaw: f32,
    /// Measured ranges, meters (one per ray).
    pub ranges: &'a [f32],
    /// Ray angles relative to `yaw`, radians (same length as `ranges`).
    pub angles: &'a [f32],
}

/// The status drawn at the top left of an environment's top-down frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlay<'a> {
    /// The track's name.
    pub track_name: &'a str,
    /// Simulated time since the episode's start, seconds.
    pub time_s: f64,
    /// Completed laps.
    pub laps: u32,
    /// Cumulative progress, laps (shown in percent).
    pub progress_laps: f64,
    /// Last completed lap's time, seconds (NaN before the first, shown as `-`).
    pub last_lap_time_s: f64,
    /// Best lap time, seconds (NaN before the first, shown as `-`).
    pub best_lap_time_s: f64,
    /// A head-to-head race's result: `Some(true)` won, `Some(false)` lost, `None` undecided.
    pub race_won: Option<bool>,
}

impl Overlay<'_> {
    /// The text lines, top first (the `text` of [`render_topdown`]).
    pub fn lines(&self) -> Vec<String> {
        let fmt_lap = |t: f64| {
            if t.is_nan() {
                "-".to_string()
            } else {
                format!("{t:.2}")
            }
        };
        let mut text = vec![
            format!(
                "{} t {:.2} s lap {} progress {:.1}%",
                self.track_name,
                self.time_s,
                self.laps,
                100.0 * self.progress_laps
            ),
            format!(
                "last {} best {}",
                fmt_lap(self.last_lap_time_s),
                fmt_lap(self.best_lap_time_s)
            ),
        ];
        match self.race_won {
            Some(true) => text.push("race won".into()),
            Some(false) => text.push("race lost".into()),
            None => {}
        }
        text
    }
}

/// An RGB image buffer with its size, for drawing.
struct Canvas<'a> {
    w: usize,
    h: usize,
    px: &'a mut [u8],
}

impl Canvas<'_> {
    #[inline]
    fn put(&mut self, x: i64, y: i64, rgb: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let o = (y as usize * self.w + x as usize) * 3;
            self.px[o..o + 3].copy_from_slice(&rgb);
        }
    }

    fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let o = (y * self.w + x) * 3;
        [self.px[o], self.px[o + 1], self.px[o + 2]]
    }

    /// Line from `a` to `b` (pixel coordinates), `thick` pixels wide (square brush).
    fn line(&mut self, a: (f32, f32), b: (f32, f32), thick: usize, rgb: [u8; 3]) {
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
        let lo = -((thick as i64 - 1) / 2);
        let hi = thick as i64 / 2;
        for k in 0..=n {
            let t = k as f32 / n as f32;
            let x = (a.0 + (b.0 - a.0) * t).round() as i64;
            let y = (a.1 + (b.1 - a.1) * t).round() as i64;
            for dy in lo..=hi {
                for dx in lo..=hi {
                    self.put(x + dx, y + dy, rgb);
                }
            }
        }
    }
}

/// World-to-pixel mapping: x right, y up in the world; row 0 at the top of the image.
#[derive(Clone, Copy)]
struct View {
    lo: Vector,
    px_per_m: f32,
    h: usize,
}

impl View {
    fn px(&self, p: Vector) -> (f32, f32) {
        (
            (p.x - self.lo.x) * self.px_per_m,
            self.h as f32 - (p.y - self.lo.y) * self.px_per_m,
        )
    }

    fn world(&self, x: f32, y: f32) -> Vector {
        Vector::new(
            self.lo.x + x / self.px_per_m,
            self.lo.y + (self.h as f32 - y) / self.px_per_m,
        )
    }
}

/// Renders `track` from above into `out` (RGB, row-major, row 0 = top; resized as needed)
/// and returns `(width, height)` in pixels. The longer side is `cfg.long_side_px`, the
/// whole track in view; `cars` are drawn in order (later on top), `text` lines at the top left.
pub fn render_topdown(
    track: &Track,
    cars: &[CarView],
    lidar: Option<LidarView>,
    text: &[String],
    cfg: &RenderConfig,
    out: &mut Vec<u8>,
) -> (usize, usize) {
    let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
    for s in track.segments() {
        lo = lo.min(s.a).min(s.b);
        hi = hi.max(s.a).max(s.b);
    }
    lo -= Vector::splat(cfg.margin_m);
    hi += Vector::splat(cfg.margin_m);
    let span = (hi - lo).max(Vector::splat(1e-3));
    let long = cfg.long_side_px.max(16) as f32;
    let px_per_m = long / span.x.max(span.y);
    let w = ((span.x * px_per_m).round() as usize).max(1);
    let h = ((span.y * px_per_m).round() as usize).max(1);
    let view = View { lo, px_per_m, h };
    out.clear();
    out.resize(w * h * 3, 0);
    let mut cv = Canvas { w, h, px: out };

    // Floor: flood fill from the centerline over a mask of the walls.
    let mut mask = vec![0u8; w * h]; // 0 free, 1 wall, 2 floor
    let mut wall_canvas = Canvas {
        w,
        h,
        px: &mut vec![0u8; w * h * 3],
    };
    for s in track.segments() {
        wall_canvas.line(view.px(s.a), view.px(s.b), cfg.wall_px.max(1), [255; 3]);
    }
    for y in 0..h {
        for x in 0..w {
            if wall_canvas.get(x, y)[0] == 255 {
                mask[y * w + x] = 1;
            }
        }
    }
    let seeds = track.centerline.iter().filter_map(|&p| {
        let (x, y) = view.px(p);
        let (x, y) = (x.floor() as i64, y.floor() as i64);
        (x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h)
            .then(|| y as usize * w + x as usize)
    });
    flood_fill(w, h, seeds, |c| {
        let enter = mask[c] == 0;
        if enter {
            mask[c] = 2;
        }
        enter
    });
    for (c, m) in mask.iter().enumerate() {
        let rgb = match m {
            1 => cfg.wall_rgb,
            2 => cfg.floor_rgb,
            _ => cfg.background_rgb,
        };
        cv.px[c * 3..c * 3 + 3].copy_from_slice(&rgb);
    }

    if let Some(l) = lidar {
        for (&r, &a) in l.ranges.iter().zip(l.angles) {
            if !r.is_finite() {
                continue;
            }
            let th = l.yaw + a;
            let end = l.origin + Vector::new(th.cos(), th.sin()) * r;
            cv.line(view.px(l.origin), view.px(end), 1, cfg.lidar_rgb);
        }
        for (&r, &a) in l.ranges.iter().zip(l.angles) {
            if !r.is_finite() {
                continue;
            }
            let th = l.yaw + a;
            let (x, y) = view.px(l.origin + Vector::new(th.cos(), th.sin()) * r);
            cv.line((x, y), (x, y), 2, cfg.lidar_hit_rgb);
        }
    }

    for car in cars {
        fill_obb(&mut cv, &view, &car.footprint, car.color);
        let f = &car.footprint;
        let nose = f.center + f.axis * f.half_length;
        cv.line(view.px(f.center), view.px(nose), 2, cfg.heading_rgb);
    }

    let scale = cfg.text_scale.max(1);
    for (i, line) in text.iter().enumerate() {
        let y0 = 4 + i * (GLYPH_H + 2) * scale;
        draw_text(&mut cv, 4, y0, line, scale, cfg.text_rgb);
    }
    (w, h)
}

/// Fills the pixels whose centers lie inside `obb`.
fn fill_obb(cv: &mut Canvas, view: &View, obb: &Obb, rgb: [u8; 3]) {
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for c in obb.corners() {
        let (x, y) = view.px(c);
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    }
    let n = obb.normal();
    // At least one pixel, so a tiny car stays visible.
    let (xa, xb) = (x0.floor().max(0.0) as i64, x1.ceil() as i64);
    let (ya, yb) = (y0.floor().max(0.0) as i64, y1.ceil() as i64);
    let mut any = false;
    for y in ya..=yb.min(cv.h as i64 - 1) {
        for x in xa..=xb.min(cv.w as i64 - 1) {
            let d = view.world(x as f32 + 0.5, y as f32 + 0.5) - obb.center;
            if d.dot(obb.axis).abs() <= obb.half_length && d.dot(n).abs() <= obb.half_width {
                cv.put(x, y, rgb);
                any = true;
            }
        }
    }
    if !any {
        let (x, y) = view.px(obb.center);
        cv.put(x as i64, y as i64, rgb);
    }
}

/// Glyph height of the embedded font, dots.
const GLYPH_H: usize = 5;
/// Glyph width of the embedded font, dots.
const GLYPH_W: usize = 3;

/// 3x5 bitmap of `ch` (row-major from the top, bit 2 = left column); `None` if not in the font.
fn glyph(ch: char) -> Option<[u8; 5]> {
    Some(match ch.to_ascii_uppercase() {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        ':' => [0, 2, 0, 2, 0],
        '.' => [0, 0, 0, 0, 2],
        ',' => [0, 0, 0, 2, 4],
        '%' => [5, 1, 2, 4, 5],
        '/' => [1, 1, 2, 4, 4],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '=' => [0, 7, 0, 7, 0],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        '#' => [5, 7, 5, 7, 5],
        ' ' => [0, 0, 0, 0, 0],
        _ => return None,
    })
}

/// Draws `text` with its top-left corner at pixel `(x0, y0)`; unknown characters draw as a box.
fn draw_text(cv: &mut Canvas, x0: usize, y0: usize, text: &str, scale: usize, rgb: [u8; 3]) {
    let mut x = x0;
    for ch in text.chars() {
        let g = glyph(ch).unwrap_or([7, 5, 5, 5, 7]);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits >> (GLYPH_W - 1 - col) & 1 == 1 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            cv.put(
                                (x + col * scale + dx) as i64,
                                (y0 + row * scale + dy) as i64,
                                rgb,
                            );
                        }
                    }
                }
            }
        }
        x += (GLYPH_W + 1) * scale;
    }
}

/// Writes an 8-bit RGB image (`w * h * 3` bytes, row-major, row 0 = top) as a PNG file.
///
/// # Errors
/// An I/O error when `rgb` does not hold `w * h * 3` bytes or the file cannot be written.
pub fn write_png(path: impl AsRef<Path>, rgb: &[u8], w: usize, h: usize) -> std::io::Result<()> {
    if rgb.len() != w * h * 3 {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "image of {w} x {h} pixels needs {} RGB bytes, got {}",
                w * h * 3,
                rgb.len()
            ),
        ));
    }
    let (wu, hu) = (
        u32::try_from(w).map_err(std::io::Error::other)?,
        u32::try_from(h).map_err(std::io::Error::other)?,
    );
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(BufWriter::new(file), wu, hu);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    writer
        .write_image_data(rgb)
        .map_err(std::io::Error::other)?;
    writer.finish().map_err(std::io::Error::other)?;
    Ok(())
}

/// Nearest-neighbour upscaling of an RGB image by an integer `factor` (for viewing small frames).
pub fn upscale_nearest(rgb: &[u8], w: usize, h: usize, factor: usize) -> Vec<u8> {
    let f = factor.max(1);
    let mut out = vec![0u8; w * f * h * f * 3];
    for y in 0..h * f {
        for x in 0..w * f {
            let s = ((y / f) * w + x / f) * 3;
            let d = (y * w * f + x) * 3;
            out[d..d + 3].copy_from_slice(&rgb[s..s + 3]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlay_lines_show_time_laps_progress_lap_times_and_the_race() {
        let overlay = Overlay {
            track_name: "oval",
            time_s: 61.236,
            laps: 2,
            progress_laps: 2.5,
            last_lap_time_s: 30.0,
            best_lap_time_s: 29.994,
            race_won: Some(false),
        };
        assert_eq!(
            overlay.lines(),
            [
                "oval t 61.24 s lap 2 progress 250.0%",
                "last 30.00 best 29.99",
                "race lost"
            ]
        );
        let start = Overlay {
            time_s: 0.0,
            laps: 0,
            progress_laps: 0.0,
            last_lap_time_s: f64::NAN,
            best_lap_time_s: f64::NAN,
            race_won: None,
            ..overlay
        };
        assert_eq!(
            start.lines(),
            ["oval t 0.00 s lap 0 progress 0.0%", "last - best -"]
        );
    }
}

/// The top-down debug rendering of a whole track.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderConfig {
    /// Pixels along the image's longer side (600).
    pub long_side_px: usize,
    /// Empty border around the walls' bounding box, meters (1.0).
    pub margin_m: f32,
    /// Background (off-track) color, RGB.
    pub background_rgb: [u8; 3],
    /// Drivable floor color, RGB.
    pub floor_rgb: [u8; 3],
    /// Wall color, RGB.
    pub wall_rgb: [u8; 3],
    /// Wall line thickness, pixels (2).
    pub wall_px: usize,
    /// Color of the heading mark drawn on every car, RGB.
    pub heading_rgb: [u8; 3],
    /// LiDAR ray color, RGB.
    pub lidar_rgb: [u8; 3],
    /// LiDAR hit-point color, RGB.
    pub lidar_hit_rgb: [u8; 3],
    /// Text color, RGB.
    pub text_rgb: [u8; 3],
    /// Text scale: pixels per font dot (2; the font is 3x5 dots).
    pub text_scale: usize,
    /// Fill color of the ego car, RGB.
    pub ego_rgb: [u8; 3],
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            long_side_px: 600,
            margin_m: 1.0,
            background_rgb: [30, 70, 35],
            floor_rgb: [110, 110, 115],
            wall_rgb: [245, 245, 245],
            wall_px: 2,
            heading_rgb: [255, 255, 0],
            lidar_rgb: [255, 170, 60],
            lidar_hit_rgb: [255, 60, 0],
            text_rgb: [255, 255, 255],
            text_scale: 2,
            ego_rgb: [40, 200, 60],
        }
    }
}
