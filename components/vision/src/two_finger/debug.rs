//! Debug images of a two-finger detection: height, gradient magnitude and gradient
//! direction (hue) with the found grasps drawn, as 8-bit PNG files (cf. reference
//! Fig. 4.20).

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use nalgebra::{Rotation2, Vector2};

use super::TwoFingerResult;
use crate::error::VisionError;

fn io_err(path: &Path, e: impl std::fmt::Display) -> VisionError {
    VisionError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes an RGB8 image.
fn write_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<(), VisionError> {
    let file = File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| io_err(path, e))?;
    w.write_image_data(rgb).map_err(|e| io_err(path, e))?;
    w.finish().map_err(|e| io_err(path, e))
}

fn gray(values: &[f32], lo: f32, hi: f32) -> Vec<u8> {
    let span = (hi - lo).max(1e-9);
    values
        .iter()
        .flat_map(|v| {
            let g = if v.is_finite() {
                (((v - lo) / span).clamp(0.0, 1.0) * 255.0) as u8
            } else {
                0
            };
            [g, g, g]
        })
        .collect()
}

/// Hue (radians) to RGB at full saturation and value `v`.
fn hue(angle: f64, v: f64) -> [u8; 3] {
    let h = angle.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * 6.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [
        (r * v * 255.0) as u8,
        (g * v * 255.0) as u8,
        (b * v * 255.0) as u8,
    ]
}

fn draw_line(rgb: &mut [u8], w: usize, h: usize, a: (f64, f64), b: (f64, f64), colour: [u8; 3]) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1) * 2;
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
            let i = (y as usize * w + x as usize) * 3;
            rgb[i..i + 3].copy_from_slice(&colour);
        }
    }
}

fn percentile(values: &[f32], q: f64) -> f32 {
    let mut v: Vec<f32> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f64 * q) as usize;
    let (_, m, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *m
}

impl TwoFingerResult {
    /// Writes `height.png`, `gradient_magnitude.png` and `gradient_direction.png` into
    /// `dir` (created if missing); grasps are drawn on both gradient images: green jaw lines
    /// joined by a red closing line on the grey magnitude, white joined by grey on the
    /// direction hues.
    pub fn debug_images(&self, dir: &Path) -> Result<(), VisionError> {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        let img = &self.image;
        let (w, h) = (img.width, img.height);
        let lo = percentile(&img.data, 0.0);
        let hi = percentile(&img.data, 1.0);
        write_png(&dir.join("height.png"), w, h, &gray(&img.data, lo, hi))?;
        let mag_hi = percentile(&self.gradient.magnitude, 0.99).max(1e-6);
        let mut magnitude = gray(&self.gradient.magnitude, 0.0, mag_hi);
        self.draw_grasps(&mut magnitude, w, h, [0, 255, 0], [255, 0, 0]);
        write_png(&dir.join("gradient_magnitude.png"), w, h, &magnitude)?;
        let mut rgb = Vec::with_capacity(w * h * 3);
        for k in 0..w * h {
            let v = (self.gradient.magnitude[k] / mag_hi).clamp(0.0, 1.0) as f64;
            rgb.extend_from_slice(&hue(self.gradient.direction[k] as f64, v));
        }
        self.draw_grasps(&mut rgb, w, h, [255, 255, 255], [128, 128, 128]);
        write_png(&dir.join("gradient_direction.png"), w, h, &rgb)
    }

    /// Draws every candidate into an RGB8 image of the height image's size: the jaws at the
    /// approach opening in `jaw`, joined by the closing line in `closing`.
    fn draw_grasps(&self, rgb: &mut [u8], w: usize, h: usize, jaw: [u8; 3], closing: [u8; 3]) {
        let px = self.image.pixel;
        for c in &self.candidates {
            let rot = Rotation2::new(c.jaws.angle);
            let to_px = |l: Vector2<f64>| {
                let p = c.jaws.centre + rot * l;
                (p.x / px, p.y / px)
            };
            let half = c.approach_opening / 2.0;
            let hl = c.jaw_length / 2.0;
            draw_line(
                rgb,
                w,
                h,
                to_px(Vector2::new(-half, 0.0)),
                to_px(Vector2::new(half, 0.0)),
                closing,
            );
            for s in [-half, half] {
                draw_line(
                    rgb,
                    w,
                    h,
                    to_px(Vector2::new(s, -hl)),
                    to_px(Vector2::new(s, hl)),
                    jaw,
                );
            }
        }
    }
}
