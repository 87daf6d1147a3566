//! Grayscale decoding of ROS map images: PNG (8/16-bit gray, gray+alpha, RGB, RGBA, palette)
//! and PGM (binary P5 and ASCII P2, 8 or 16 bit), parsed by hand.

use super::checks::{check_allocatable, IMAGE_BYTES_PER_PIXEL};
use crate::error::TrackError;
use std::io::Cursor;

/// Largest image accepted, pixels (guards against absurd headers).
pub const MAX_PIXELS: usize = 64 * 1024 * 1024;

/// A grayscale image, row 0 at the top; values in `[0, 1]` (0 black, 1 white).
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major values in `[0, 1]`, `width * height` of them.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// Value at column `col`, row `row` (row 0 at the top).
    pub fn get(&self, col: usize, row: usize) -> f32 {
        self.data[row * self.width + col]
    }
}

fn err(what: &str, message: impl Into<String>) -> TrackError {
    TrackError::Parse {
        what: what.to_string(),
        message: message.into(),
    }
}

fn check_size(what: &str, width: usize, height: usize) -> Result<(), TrackError> {
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_PIXELS {
        return Err(err(
            what,
            format!("image is {width} x {height} pixels; allowed is 1 to {MAX_PIXELS} pixels"),
        ));
    }
    check_allocatable(
        IMAGE_BYTES_PER_PIXEL * (width * height) as u64,
        &format!("decoding map image {what} ({width} x {height} pixels)"),
    )
}

/// Decodes PNG or PGM bytes (chosen by their magic number); `what` names the file in errors.
///
/// # Errors
/// [`TrackError::Parse`] when the bytes are neither PNG nor PGM, or cannot be decoded.
pub fn decode(bytes: &[u8], what: &str) -> Result<GrayImage, TrackError> {
    if bytes.starts_with(b"\x89PNG") {
        decode_png(bytes, what)
    } else if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        decode_pgm(bytes, what)
    } else {
        Err(err(
            what,
            "not a PNG (\\x89PNG) or PGM (P5/P2) image: unknown magic bytes",
        ))
    }
}

/// Decodes a PNG, converting color to gray by the mean of R, G, B (as ROS map_server does);
/// alpha is ignored.
///
/// # Errors
/// [`TrackError::Parse`] when the PNG cannot be decoded.
pub fn decode_png(bytes: &[u8], what: &str) -> Result<GrayImage, TrackError> {
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder
        .read_info()
        .map_err(|e| err(what, format!("bad PNG: {e}")))?;
    let (w, h) = {
        let info = reader.info();
        (info.width as usize, info.height as usize)
    };
    check_size(what, w, h)?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| err(what, "PNG output size overflows"))?;
    let mut buf = vec![0u8; size];
    let out = reader
        .next_frame(&mut buf)
        .map_err(|e| err(what, format!("bad PNG data: {e}")))?;
    let channels = match out.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => {
            return Err(err(what, "palette PNG was not expanded"));
        }
    };
    let color = if channels >= 3 { 3 } else { 1 };
    let (bytes_per_sample, max) = match out.bit_depth {
        png::BitDepth::Sixteen => (2, 65535.0f32),
        png::BitDepth::Eight => (1, 255.0),
        d => {
            return Err(err(
                what,
                format!("unexpected PNG bit depth {d:?} after expansion"),
            ))
        }
    };
    let mut data = Vec::with_capacity(w * h);
    for row in 0..h {
        let line = &buf[row * out.line_size..(row + 1) * out.line_size];
        for col in 0..w {
            let px = &line[col * channels * bytes_per_sample..];
            let mut sum = 0.0f32;
            for c in 0..color {
                sum += if bytes_per_sample == 2 {
                    u16::from_be_bytes([px[2 * c], px[2 * c + 1]]) as f32
                } else {
                    px[c] as f32
                };
            }
            data.push(sum / (color as f32 * max));
        }
    }
    Ok(GrayImage {
        width: w,
        height: h,
        data,
    })
}

/// Header tokens of a PGM: skips whitespace and `#` comments; returns the token and the
/// position after it.
fn pgm_token(bytes: &[u8], mut pos: usize) -> Option<(&[u8], usize)> {
    loop {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if pos < bytes.len() && bytes[pos] == b'#' {
            while pos < bytes.len() && bytes[pos] != b'\n' {
                pos += 1;
            }
            continue;
        }
        break;
    }
    let start = pos;
    while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && bytes[pos] != b'#' {
        pos += 1;
    }
    (pos > start).then(|| (&bytes[start..pos], pos))
}

fn pgm_number(
    bytes: &[u8],
    pos: usize,
    field: &str,
    what: &str,
) -> Result<(usize, usize), TrackError> {
    let (tok, next) = pgm_token(bytes, pos)
        .ok_or_else(|| err(what, format!("PGM header ends before its {field}")))?;
    let text = std::str::from_utf8(tok).unwrap_or("?");
    let v = text.parse::<usize>().map_err(|_| {
        err(
            what,
            format!("PGM {field} {text:?} is not a non-negative integer"),
        )
    })?;
    Ok((v, next))
}

/// Decodes a PGM (P5 binary or P2 ASCII; maxval up to 65535, 16-bit samples big-endian).
///
/// # Errors
/// [`TrackError::Parse`] naming what in the PGM cannot be read.
pub fn decode_pgm(bytes: &[u8], what: &str) -> Result<GrayImage, TrackError> {
    let binary = match bytes.get(..2) {
        Some(b"P5") => true,
        Some(b"P2") => false,
        _ => return Err(err(what, "PGM must start with P5 or P2")),
    };
    let (w, pos) = pgm_number(bytes, 2, "width", what)?;
    let (h, pos) = pgm_number(bytes, pos, "height", what)?;
    let (maxval, pos) = pgm_number(bytes, pos, "maxval", what)?;
    check_size(what, w, h)?;
    if !(1..=65535).contains(&maxval) {
        return Err(err(
            what,
            format!("PGM maxval {maxval} must be in 1..=65535"),
        ));
    }
    let max = maxval as f32;
    let n = w * h;
    let mut data = Vec::with_capacity(n.min(bytes.len()));
    if binary {
        // Exactly one whitespace byte separates the header from the raster.
        let start = pos + 1;
        let bps = if maxval < 256 { 1 } else { 2 };
        let need = n * bps;
        let raster = bytes
            .get(start..)
            .filter(|r| r.len() >= need)
            .ok_or_else(|| {
                err(
                    what,
                    format!(
                        "PGM raster has {} bytes; {w} x {h} at {bps} byte(s) per pixel needs {need}",
                        bytes.len().saturating_sub(start)
                    ),
                )
            })?;
        for k in 0..n {
            let v = if bps == 1 {
                raster[k] as f32
            } else {
                u16::from_be_bytes([raster[2 * k], raster[2 * k + 1]]) as f32
            };
            data.push((v / max).min(1.0));
        }
    } else {
        let mut pos = pos;
        for k in 0..n {
            let (v, next) = pgm_number(bytes, pos, &format!("pixel {k}"), what)?;
            if v > maxval {
                return Err(err(
                    what,
                    format!("PGM pixel {k} is {v}, above maxval {maxval}"),
                ));
            }
            data.push(v as f32 / max);
            pos = next;
        }
    }
    Ok(GrayImage {
        width: w,
        height: h,
        data,
    })
}
