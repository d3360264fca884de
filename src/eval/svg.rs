//! Minimal hand-written SVG: line-plot panels and a cell map. No dependencies.

use std::fmt::Write;

/// One polyline (or point set) of a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// Stroke and fill colour (any SVG colour, e.g. `#1f77b4`).
    pub color: String,
    /// Data points `(x, y)` in plot units.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

/// A panel with axes.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Label of the x axis.
    pub xlabel: String,
    /// Label of the y axis.
    pub ylabel: String,
    /// The series drawn in the panel.
    pub series: Vec<Series>,
}

/// Default series colours, in order of use.
pub const PALETTE: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#555555",
];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(raw);
    let mut t = (lo / step).ceil() * step;
    let mut v = Vec::new();
    while t <= hi + 1e-9 * span && v.len() < 20 {
        v.push(if t.abs() < 1e-12 * span { 0.0 } else { t });
        t += step;
    }
    v
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

impl Panel {
    /// Draws the panel into `out` at offset `(ox, oy)` with size `w × h`.
    pub fn draw(&self, out: &mut String, ox: f64, oy: f64, w: f64, h: f64) {
        let (ml, mr, mt, mb) = (58.0, 12.0, 26.0, 42.0);
        let (pw, ph) = (w - ml - mr, h - mt - mb);
        let pts = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 - x0 < 1e-9 {
            x0 -= 0.5;
            x1 += 0.5;
        }
        if y1 - y0 < 1e-9 {
            y0 -= 0.5;
            y1 += 0.5;
        }
        let pad = 0.04 * (y1 - y0);
        y0 -= pad;
        y1 += pad;
        let sx = |x: f64| ox + ml + (x - x0) / (x1 - x0) * pw;
        let sy = |y: f64| oy + mt + (1.0 - (y - y0) / (y1 - y0)) * ph;
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{pw:.1}" height="{ph:.1}" fill="white" stroke="#444"/>"##,
            ox + ml,
            oy + mt
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="13" text-anchor="middle">{}</text>"#,
            ox + ml + pw / 2.0,
            oy + 17.0,
            esc(&self.title)
        );
        for t in nice_ticks(x0, x1) {
            let x = sx(t);
            let _ = writeln!(
                out,
                r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#ddd"/><text x="{x:.1}" y="{:.1}" font-size="10" text-anchor="middle">{}</text>"##,
                oy + mt,
                oy + mt + ph,
                oy + mt + ph + 13.0,
                fmt_tick(t)
            );
        }
        for t in nice_ticks(y0, y1) {
            let y = sy(t);
            let _ = writeln!(
                out,
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end">{}</text>"##,
                ox + ml,
                ox + ml + pw,
                ox + ml - 4.0,
                y + 3.0,
                fmt_tick(t)
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#,
            ox + ml + pw / 2.0,
            oy + h - 8.0,
            esc(&self.xlabel)
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle" transform="rotate(-90 {:.1} {:.1})">{}</text>"#,
            ox + 14.0,
            oy + mt + ph / 2.0,
            ox + 14.0,
            oy + mt + ph / 2.0,
            esc(&self.ylabel)
        );
        for (k, s) in self.series.iter().enumerate() {
            if s.markers {
                for &(x, y) in s
                    .points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                {
                    let _ = writeln!(
                        out,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="{}"/>"#,
                        sx(x),
                        sy(y),
                        s.color
                    );
                }
            } else {
                // Decimate to at most ~1500 vertices.
                let stride = (s.points.len() / 1500).max(1);
                let mut d = String::new();
                let mut first = true;
                for (i, &(x, y)) in s.points.iter().enumerate() {
                    if !(x.is_finite() && y.is_finite()) {
                        first = true;
                        continue;
                    }
                    if i % stride != 0 && i + 1 != s.points.len() {
                        continue;
                    }
                    let _ = write!(
                        d,
                        "{}{:.1},{:.1} ",
                        if first { "M" } else { "L" },
                        sx(x),
                        sy(y)
                    );
                    first = false;
                }
                let _ = writeln!(
                    out,
                    r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.3"/>"#,
                    s.color
                );
            }
            let ly = oy + mt + 12.0 + 13.0 * k as f64;
            let lx = ox + ml + pw - 110.0;
            let _ = writeln!(
                out,
                r#"<rect x="{:.1}" y="{:.1}" width="10" height="3" fill="{}"/><text x="{:.1}" y="{:.1}" font-size="10">{}</text>"#,
                lx,
                ly - 4.0,
                s.color,
                lx + 14.0,
                ly,
                esc(&s.name)
            );
        }
    }
}

/// Panels laid out in a row.
pub fn panels_row(title: &str, panels: &[Panel], w: f64, h: f64) -> String {
    let total_w = w * panels.len() as f64;
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{total_w:.0}" height="{:.0}" font-family="sans-serif">"#,
        h + 24.0
    );
    let _ = writeln!(
        out,
        r#"<rect width="100%" height="100%" fill="white"/><text x="8" y="16" font-size="14" font-weight="bold">{}</text>"#,
        esc(title)
    );
    for (i, p) in panels.iter().enumerate() {
        p.draw(&mut out, w * i as f64, 24.0, w, h);
    }
    out.push_str("</svg>\n");
    out
}

/// A map of cell values in [0, 1] (None: no valid state there), rows = y cells.
pub struct CellMap {
    /// Title above the map.
    pub title: String,
    /// Label of the x axis.
    pub xlabel: String,
    /// Label of the y axis.
    pub ylabel: String,
    /// `(x0, x1)` and `(y0, y1)`: centres of the first and last cells.
    pub x_range: (f64, f64),
    /// Centres of the first and last cells along y.
    pub y_range: (f64, f64),
    /// `values[ix][iy]`.
    pub values: Vec<Vec<Option<f64>>>,
}

impl CellMap {
    /// Renders the map as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let nx = self.values.len().max(1);
        let ny = self.values.first().map_or(1, |c| c.len().max(1));
        let (ml, mt, pw, ph) = (64.0, 34.0, 360.0, 420.0);
        let (cw, ch) = (pw / nx as f64, ph / ny as f64);
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" font-family="sans-serif">"#,
            ml + pw + 90.0,
            mt + ph + 50.0
        );
        let _ = writeln!(
            out,
            r#"<rect width="100%" height="100%" fill="white"/><text x="8" y="20" font-size="12">{}</text>"#,
            esc(&self.title)
        );
        for (ix, col) in self.values.iter().enumerate() {
            for (iy, v) in col.iter().enumerate() {
                let x = ml + ix as f64 * cw;
                let y = mt + (ny - 1 - iy) as f64 * ch;
                let fill = match v {
                    None => "#cccccc".to_string(),
                    Some(f) => shade(*f),
                };
                let _ = writeln!(
                    out,
                    r##"<rect x="{x:.1}" y="{y:.1}" width="{cw:.1}" height="{ch:.1}" fill="{fill}" stroke="#f4f4f4" stroke-width="0.5"/>"##
                );
            }
        }
        let _ = writeln!(
            out,
            r##"<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>"##
        );
        let lerp = |(a, b): (f64, f64), k: usize, n: usize| {
            if n <= 1 {
                a
            } else {
                a + (b - a) * k as f64 / (n - 1) as f64
            }
        };
        for ix in (0..nx).step_by(nx.div_ceil(6).max(1)) {
            let x = ml + (ix as f64 + 0.5) * cw;
            let _ = writeln!(
                out,
                r#"<text x="{x:.1}" y="{:.1}" font-size="10" text-anchor="middle">{}</text>"#,
                mt + ph + 14.0,
                fmt_tick(lerp(self.x_range, ix, nx))
            );
        }
        for iy in (0..ny).step_by(ny.div_ceil(8).max(1)) {
            let y = mt + (ny - 1 - iy) as f64 * ch + ch / 2.0 + 3.0;
            let _ = writeln!(
                out,
                r#"<text x="{:.1}" y="{y:.1}" font-size="10" text-anchor="end">{}</text>"#,
                ml - 4.0,
                fmt_tick(lerp(self.y_range, iy, ny))
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#,
            ml + pw / 2.0,
            mt + ph + 34.0,
            esc(&self.xlabel)
        );
        let _ = writeln!(
            out,
            r#"<text x="16" y="{:.1}" font-size="11" text-anchor="middle" transform="rotate(-90 16 {:.1})">{}</text>"#,
            mt + ph / 2.0,
            mt + ph / 2.0,
            esc(&self.ylabel)
        );
        // Colour bar.
        let bx = ml + pw + 20.0;
        for k in 0..20 {
            let f = k as f64 / 19.0;
            let y = mt + ph - (k as f64 + 1.0) * ph / 20.0;
            let _ = writeln!(
                out,
                r#"<rect x="{bx:.1}" y="{y:.1}" width="16" height="{:.1}" fill="{}"/>"#,
                ph / 20.0 + 0.5,
                shade(f)
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="10">1</text><text x="{:.1}" y="{:.1}" font-size="10">0</text><text x="{:.1}" y="{:.1}" font-size="10">grey: filtered</text>"#,
            bx + 20.0,
            mt + 8.0,
            bx + 20.0,
            mt + ph,
            bx - 4.0,
            mt + ph + 34.0
        );
        out.push_str("</svg>\n");
        out
    }
}

/// White (0) to dark green (1).
fn shade(f: f64) -> String {
    let f = f.clamp(0.0, 1.0);
    let c = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    format!(
        "#{:02x}{:02x}{:02x}",
        c(255.0, 0.0),
        c(255.0, 100.0),
        c(255.0, 40.0)
    )
}
