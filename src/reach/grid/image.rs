//! PNG pictures of q1–q2 slices: a value panel (inside the BRT blue, outside grey, the
//! switching surface `2 q1 + q2 = 0, q1 < -0.03` black) and a disagreement panel.

use std::path::Path;

use super::compare::SliceRaster;
use crate::walker::IMPACT_Q1_THRESHOLD;

/// An RGB picture.
#[derive(Clone, Debug)]
pub struct Picture {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixel bytes, row-major from the top, 3 per pixel (R, G, B).
    pub rgb: Vec<u8>,
}

impl Picture {
    /// A `width` × `height` picture filled with colour `fill`.
    pub fn new(width: usize, height: usize, fill: [u8; 3]) -> Self {
        Self {
            width,
            height,
            rgb: fill
                .iter()
                .copied()
                .cycle()
                .take(width * height * 3)
                .collect(),
        }
    }

    /// Sets pixel `(i, j)` (column, row) to `c`; does nothing outside the picture.
    pub fn set(&mut self, i: usize, j: usize, c: [u8; 3]) {
        if i < self.width && j < self.height {
            let o = 3 * (j * self.width + i);
            self.rgb[o..o + 3].copy_from_slice(&c);
        }
    }

    /// Panels side by side with a gap of `gap` white pixels.
    pub fn side_by_side(panels: &[Picture], gap: usize) -> Picture {
        let height = panels.iter().map(|p| p.height).max().unwrap_or(1);
        let width =
            panels.iter().map(|p| p.width).sum::<usize>() + gap * panels.len().saturating_sub(1);
        let mut out = Picture::new(width.max(1), height, [255, 255, 255]);
        let mut x0 = 0;
        for p in panels {
            for j in 0..p.height {
                for i in 0..p.width {
                    let o = 3 * (j * p.width + i);
                    out.set(x0 + i, j, [p.rgb[o], p.rgb[o + 1], p.rgb[o + 2]]);
                }
            }
            x0 += p.width + gap;
        }
        out
    }

    /// Writes the picture as an 8-bit RGB PNG file.
    pub fn write_png(&self, path: &Path) -> std::io::Result<()> {
        let file = std::fs::File::create(path)?;
        let mut enc = png::Encoder::new(
            std::io::BufWriter::new(file),
            self.width as u32,
            self.height as u32,
        );
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(&self.rgb)
            .map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)?;
        Ok(())
    }
}

/// Colour of a value: inside (`v <= 0`) blue, darker deeper; outside grey, lighter further.
fn value_colour(v: f64, cap: f64) -> [u8; 3] {
    let s = (v.abs() / cap.max(1e-9)).clamp(0.0, 1.0);
    if v <= 0.0 {
        let k = (1.0 - 0.6 * s) as f32;
        [(40.0 * k) as u8, (90.0 * k) as u8, (230.0 * k) as u8]
    } else {
        let g = (150.0 + 105.0 * s) as u8;
        [g, g, g]
    }
}

/// Draws the switching surface on a picture of the raster's q1–q2 box.
fn draw_surface(p: &mut Picture, r: &SliceRaster) {
    let (q1a, q1b) = r.q1_range;
    let (q2a, q2b) = r.q2_range;
    for i in 0..r.width {
        let q1 = q1a + (q1b - q1a) * i as f64 / (r.width - 1).max(1) as f64;
        if q1 >= IMPACT_Q1_THRESHOLD {
            continue;
        }
        let q2 = -2.0 * q1;
        let j = ((q2b - q2) / (q2b - q2a) * (r.height - 1) as f64).round();
        if j >= 0.0 && (j as usize) < r.height {
            p.set(i, j as usize, [0, 0, 0]);
        }
    }
}

/// A panel of values.
pub fn value_panel(r: &SliceRaster, values: &[f64], cap: f64) -> Picture {
    let mut p = Picture::new(r.width, r.height, [255, 255, 255]);
    for j in 0..r.height {
        for i in 0..r.width {
            if let Some(&v) = values.get(j * r.width + i) {
                p.set(i, j, value_colour(v, cap));
            }
        }
    }
    draw_surface(&mut p, r);
    p
}

/// Disagreement: both inside light blue, false inside (other only) red, false outside
/// (grid only) orange, neither white.
pub fn disagreement_panel(r: &SliceRaster) -> Picture {
    let mut p = Picture::new(r.width, r.height, [255, 255, 255]);
    for j in 0..r.height {
        for i in 0..r.width {
            let k = j * r.width + i;
            let (g, o) = (r.grid[k] <= 0.0, r.other[k] <= 0.0);
            let c = match (g, o) {
                (true, true) => [150, 190, 250],
                (false, true) => [220, 30, 30],
                (true, false) => [250, 160, 30],
                (false, false) => [255, 255, 255],
            };
            p.set(i, j, c);
        }
    }
    draw_surface(&mut p, r);
    p
}

/// Grid | other | disagreement.
pub fn comparison_picture(r: &SliceRaster, cap: f64) -> Picture {
    Picture::side_by_side(
        &[
            value_panel(r, &r.grid, cap),
            value_panel(r, &r.other, cap),
            disagreement_panel(r),
        ],
        6,
    )
}
