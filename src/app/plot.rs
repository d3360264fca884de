//! Small live plots painted straight onto the panel: a framed data area fitted to the data,
//! grid lines at round values with their labels, the axis names and the polylines.
//!
//! The phase panel redraws its four plots every frame and never scrolls, drags or zooms
//! them, so a plotting widget's machinery (axis widgets laid out as child UIs, the plot's
//! memory, per-item bounds and hover) was most of what those plots cost in layout. This
//! draws the same picture with the panel's painter, in the panel's clip rect: no clip rect
//! of its own, so a plot adds no draw call. No point leaves the frame, since the bounds
//! hold every point with a margin of 5 % of the extent on each side (a wide stroke may
//! reach the frame's edge in a short plot). A time series is painted as a band with one
//! sample per column one point wide ([`columns`]), as egui_plot did, so its vertices follow
//! the plot's width, not the number of samples. Under the pointer a plot shows a crosshair
//! and the coordinates there, as egui_plot did.

use egui::epaint::{BandPoint, BandShape, TextShape};
use egui::{Color32, Pos2, Rect, Sense, Shape, Stroke, StrokeKind, TextStyle, Ui, pos2, vec2};

/// A set of polylines of one colour and width (one polyline per run, so that no line
/// crosses a jump).
#[derive(Clone, Copy, Debug)]
pub struct Trace<'a> {
    /// The polylines, each a list of `[x, y]` points in data units.
    pub runs: &'a [Vec<[f64; 2]>],
    /// Line colour.
    pub color: Color32,
    /// Line width (points).
    pub width: f32,
}

impl<'a> Trace<'a> {
    /// The runs in `color`, 1.5 points wide (egui_plot's default: thinner lines look ragged
    /// on screens of low density).
    pub fn new(runs: &'a [Vec<[f64; 2]>], color: Color32) -> Self {
        Self {
            runs,
            color,
            width: 1.5,
        }
    }

    /// The same, `width` points wide.
    pub fn width(self, width: f32) -> Self {
        Self { width, ..self }
    }
}

/// The data range of a plot, `[x, y]` each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Smallest `[x, y]` of the data.
    pub min: [f64; 2],
    /// Largest `[x, y]` of the data.
    pub max: [f64; 2],
}

/// The part of the extent added on each side of the data.
const MARGIN: f64 = 0.05;
/// The least distance between grid lines and between tick labels (points).
const MIN_SPACING: [f32; 2] = [44.0, 24.0];
/// An extent below this part of the values' size counts as none (its labels would need
/// more digits than a plot has room for).
const FLAT: f64 = 1e-9;
/// The most ticks [`ticks`] returns; a smaller step gives none.
const MAX_TICKS: f64 = 64.0;
/// Space between the frame, the tick labels and the axis names (points).
const GAP: f32 = 3.0;

impl Bounds {
    /// The bounding box of the points with both coordinates finite, widened by `MARGIN`
    /// of its extent on each side. An axis with no extent, or one below `FLAT` of its
    /// values' size, gets ±10 % of its value (±0.5 at zero); no points at all, or bounds
    /// that overflow, give `[0, 1]`.
    pub fn around<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>) -> Self {
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for p in points
            .into_iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            for d in 0..2 {
                min[d] = min[d].min(p[d]);
                max[d] = max[d].max(p[d]);
            }
        }
        for d in 0..2 {
            if min[d] > max[d] {
                (min[d], max[d]) = (0.0, 1.0);
                continue;
            }
            let w = max[d] - min[d];
            let size = min[d].abs().max(max[d].abs());
            let (lo, hi) = if w > FLAT * size {
                (min[d] - MARGIN * w, max[d] + MARGIN * w)
            } else if size > 0.0 {
                let c = 0.5 * (min[d] + max[d]);
                (c - 0.1 * size, c + 0.1 * size)
            } else {
                (-0.5, 0.5)
            };
            (min[d], max[d]) = if lo.is_finite() && hi.is_finite() && hi > lo {
                (lo, hi)
            } else {
                (0.0, 1.0)
            };
        }
        Self { min, max }
    }

    /// The data point at screen position `p` in `frame` ([`Bounds::to_screen`]'s inverse).
    pub fn data_at(&self, frame: Rect, p: Pos2) -> [f64; 2] {
        let fx = f64::from((p.x - frame.left()) / frame.width());
        let fy = f64::from((frame.bottom() - p.y) / frame.height());
        [
            self.min[0] + fx * (self.max[0] - self.min[0]),
            self.min[1] + fy * (self.max[1] - self.min[1]),
        ]
    }

    /// Screen position of `p` in `frame` (y up).
    pub fn to_screen(&self, frame: Rect, p: [f64; 2]) -> Pos2 {
        let fx = (p[0] - self.min[0]) / (self.max[0] - self.min[0]);
        let fy = (p[1] - self.min[1]) / (self.max[1] - self.min[1]);
        pos2(
            frame.left() + frame.width() * fx as f32,
            frame.bottom() - frame.height() * fy as f32,
        )
    }
}

/// Round values in `[lo, hi]`, `step` apart: the smallest step of 1, 2 or 5 × 10^k that
/// keeps them at least `min_step` apart. Empty where the range or `min_step` is not a
/// positive finite number, or where there would be more than `MAX_TICKS`.
pub fn ticks(lo: f64, hi: f64, min_step: f64) -> (f64, Vec<f64>) {
    if !(lo.is_finite() && hi.is_finite() && hi > lo && min_step.is_finite() && min_step > 0.0)
        || (hi - lo) / min_step > MAX_TICKS
    {
        return (f64::NAN, Vec::new());
    }
    let decade = 10f64.powf(min_step.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * decade)
        .find(|s| *s >= min_step)
        .unwrap_or(10.0 * decade);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let values = (first..=last).map(|k| k as f64 * step).collect();
    (step, values)
}

/// `v` with as many decimals as `step` needs (at most 12); zero as `0`, without a sign or
/// decimals (as egui_plot labelled it).
pub fn format_tick(v: f64, step: f64) -> String {
    let decimals = if step.is_finite() && step > 0.0 {
        (-step.log10().floor()).clamp(0.0, 12.0) as usize
    } else {
        0
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".to_owned()
    } else {
        s
    }
}

/// A polyline whose x never decreases (a time series) as a band of columns one point wide
/// (a pixel at a scale of 1), each spanning the line's points in it, widened by the stroke
/// `width`: where many points share a column (u(t) jumps at every hold of a strike), the
/// band has one sample per column instead of one per point, and looks the same. `None` where x decreases somewhere or the
/// band would not have fewer samples than the line has points.
pub fn columns(pts: &[Pos2], width: f32) -> Option<Vec<BandPoint>> {
    if pts.windows(2).any(|w| w[1].x < w[0].x) {
        return None;
    }
    let mut band: Vec<BandPoint> = Vec::with_capacity(pts.len());
    for p in pts {
        match band.last_mut() {
            Some(b) if p.x - b.x <= 1.0 => {
                b.y.min = b.y.min.min(p.y);
                b.y.max = b.y.max.max(p.y);
            }
            _ => band.push(BandPoint::new(p.x, p.y..=p.y)),
        }
    }
    if band.len() < 2 || band.len() >= pts.len() {
        return None;
    }
    // A column's sample sits at its middle; the last at the last point.
    let last = band.len() - 1;
    for (k, b) in band.iter_mut().enumerate() {
        if k == last {
            b.x = pts[pts.len() - 1].x;
        } else if k > 0 {
            b.x += 0.5;
        }
        let c = b.y.center();
        let half = 0.5 * (b.y.span() + width);
        b.y = (c - half..=c + half).into();
    }
    Some(band)
}

/// Draws a plot `height` points tall across the available width: axis names `axes` (x,
/// y), the traces in order (later ones on top).
pub fn show(ui: &mut Ui, height: f32, axes: (&str, &str), traces: &[Trace<'_>]) {
    let (rect, response) =
        ui.allocate_exact_size(vec2(ui.available_width(), height), Sense::hover());
    if !ui.is_rect_visible(rect) {
        return;
    }
    // The bounds of what is drawn: runs of two points or more.
    let drawn = traces
        .iter()
        .flat_map(|t| t.runs.iter().filter(|r| r.len() >= 2));
    let bounds = Bounds::around(drawn.flatten());
    let visuals = ui.visuals();
    let text = visuals.text_color();
    let tick_color = visuals.weak_text_color();
    let font = TextStyle::Body.resolve(ui.style());
    let row = ui.text_style_height(&TextStyle::Body);
    let painter = ui.painter();

    // The data frame: the axis name and the tick labels below it and to its left.
    let bottom = rect.bottom() - 2.0 * row - 2.0 * GAP;
    let y_span = (bottom - rect.top()).max(1.0);
    let y_range = bounds.max[1] - bounds.min[1];
    // At least three ticks where the labels fit (a row apart), halving the spacing asked.
    let least = y_range * f64::from((row + GAP) / y_span);
    let mut spacing = y_range * f64::from(MIN_SPACING[1] / y_span);
    let (mut y_step, mut y_ticks) = ticks(bounds.min[1], bounds.max[1], spacing);
    while y_ticks.len() < 3 && spacing > least {
        spacing = (0.5 * spacing).max(least);
        (y_step, y_ticks) = ticks(bounds.min[1], bounds.max[1], spacing);
    }
    let y_labels: Vec<_> = y_ticks
        .iter()
        .map(|v| painter.layout_no_wrap(format_tick(*v, y_step), font.clone(), tick_color))
        .collect();
    let label_w = y_labels.iter().map(|g| g.size().x).fold(0.0, f32::max);
    let left = rect.left() + row + label_w + 3.0 * GAP;
    let frame = Rect::from_min_max(pos2(left, rect.top()), pos2(rect.right(), bottom));
    if frame.width() < 4.0 || frame.height() < 4.0 {
        return;
    }
    let (x_step, x_ticks) = ticks(
        bounds.min[0],
        bounds.max[0],
        (bounds.max[0] - bounds.min[0]) * f64::from(MIN_SPACING[0] / frame.width()),
    );

    let mut shapes = Vec::with_capacity(8 + x_ticks.len() + y_ticks.len() + traces.len());
    shapes.push(Shape::Rect(egui::epaint::RectShape::new(
        frame,
        2,
        visuals.extreme_bg_color,
        visuals.widgets.noninteractive.bg_stroke,
        StrokeKind::Inside,
    )));
    // Grid lines; the zero lines stronger.
    let grid = |v: f64| {
        if v == 0.0 {
            Stroke::new(1.0, text.gamma_multiply(0.45))
        } else {
            Stroke::new(1.0, text.gamma_multiply(0.15))
        }
    };
    for &v in &x_ticks {
        let x = bounds.to_screen(frame, [v, bounds.min[1]]).x;
        shapes.push(Shape::line_segment(
            [pos2(x, frame.top()), pos2(x, frame.bottom())],
            grid(v),
        ));
    }
    for &v in &y_ticks {
        let y = bounds.to_screen(frame, [bounds.min[0], v]).y;
        shapes.push(Shape::line_segment(
            [pos2(frame.left(), y), pos2(frame.right(), y)],
            grid(v),
        ));
    }
    for t in traces {
        for run in t.runs {
            let pts: Vec<Pos2> = run
                .iter()
                .filter(|p| p[0].is_finite() && p[1].is_finite())
                .map(|p| bounds.to_screen(frame, *p))
                .collect();
            if pts.len() < 2 {
                continue;
            }
            match columns(&pts, t.width) {
                Some(band) => shapes.push(BandShape::filled(band, t.color).into()),
                None => shapes.push(Shape::line(pts, Stroke::new(t.width, t.color))),
            }
        }
    }
    // Tick labels: x centred under their lines, y right-aligned left of theirs.
    for &v in &x_ticks {
        let g = painter.layout_no_wrap(format_tick(v, x_step), font.clone(), tick_color);
        let x = bounds.to_screen(frame, [v, bounds.min[1]]).x;
        // Kept inside the plot's rect: the last label is not clipped at the right edge.
        let left = (x - 0.5 * g.size().x).min(rect.right() - g.size().x);
        let pos = pos2(left, frame.bottom() + GAP);
        shapes.push(Shape::galley(pos, g, tick_color));
    }
    for (&v, g) in y_ticks.iter().zip(y_labels) {
        let y = bounds.to_screen(frame, [bounds.min[0], v]).y;
        let pos = pos2(frame.left() - GAP - g.size().x, y - 0.5 * g.size().y);
        shapes.push(Shape::galley(pos, g, tick_color));
    }
    // Axis names: x centred under the tick labels, y turned up along the left edge.
    let gx = painter.layout_no_wrap(axes.0.to_owned(), font.clone(), text);
    let pos = pos2(frame.center().x - 0.5 * gx.size().x, rect.bottom() - row);
    shapes.push(Shape::galley(pos, gx, text));
    // Cut short with an ellipsis where the plot is not tall enough for it.
    let mut job = egui::text::LayoutJob::simple_singleline(axes.1.to_owned(), font, text);
    job.wrap = egui::text::TextWrapping::truncate_at_width(rect.height());
    let gy = painter.layout_job(job);
    let pos = pos2(rect.left(), frame.center().y + 0.5 * gy.size().x);
    shapes.push(
        TextShape::new(pos, gy, text)
            .with_angle(-std::f32::consts::FRAC_PI_2)
            .into(),
    );
    // Under the pointer: a crosshair and its coordinates in the frame's top left corner.
    if let Some(p) = response.hover_pos().filter(|p| frame.contains(*p)) {
        let v = bounds.data_at(frame, p);
        let weak = Stroke::new(1.0, text.gamma_multiply(0.6));
        shapes.push(Shape::line_segment(
            [pos2(p.x, frame.top()), pos2(p.x, frame.bottom())],
            weak,
        ));
        shapes.push(Shape::line_segment(
            [pos2(frame.left(), p.y), pos2(frame.right(), p.y)],
            weak,
        ));
        let label = format!(
            "{}, {}",
            format_tick(v[0], 0.1 * x_step),
            format_tick(v[1], 0.1 * y_step)
        );
        let g = painter.layout_no_wrap(label, TextStyle::Monospace.resolve(ui.style()), text);
        let at = Rect::from_min_size(frame.min + vec2(4.0, 4.0), g.size());
        shapes.push(Shape::rect_filled(
            at.expand(2.0),
            2,
            visuals.extreme_bg_color.gamma_multiply(0.85),
        ));
        shapes.push(Shape::galley(at.min, g, text));
    }
    painter.extend(shapes);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_in_range_and_far_enough_apart() {
        for (lo, hi, min) in [
            (-0.13, 0.17, 0.04),
            (0.0, 31.6, 7.0),
            (-1.2, 2.5, 0.5),
            (1e-4, 3e-4, 3e-5),
            (-7.0, -3.0, 1.0),
        ] {
            let (step, v) = ticks(lo, hi, min);
            assert!(
                step >= min && step <= 2.5 * min + 1e-12,
                "{lo} {hi} {min}: {step}"
            );
            let mantissa = step / 10f64.powf(step.log10().floor());
            assert!(
                [1.0, 2.0, 5.0, 10.0]
                    .iter()
                    .any(|m| (mantissa - m).abs() < 1e-9),
                "{step}"
            );
            assert!(!v.is_empty());
            for w in v.windows(2) {
                assert!((w[1] - w[0] - step).abs() < 1e-9 * step.max(1.0));
            }
            assert!(v.iter().all(|x| *x >= lo - 1e-12 && *x <= hi + 1e-12));
            // Nothing round was left out at either end.
            assert!(v[0] - step < lo && v[v.len() - 1] + step > hi);
        }
        // More than MAX_TICKS ticks: none, instead of a huge vector.
        assert!(ticks(0.0, 1e12, 1e-3).1.is_empty());
        assert!(ticks(1.0, 1.0, 0.1).1.is_empty());
        assert!(ticks(0.0, f64::NAN, 0.1).1.is_empty());
        assert!(ticks(0.0, 1.0, 0.0).1.is_empty());
    }

    #[test]
    fn a_time_series_becomes_one_band_sample_per_column() {
        // 40 points over 10 px: at most one sample per column, spanning the points there.
        let pts: Vec<Pos2> = (0..40)
            .map(|k| pos2(k as f32 * 0.25, if k % 2 == 0 { 0.0 } else { 8.0 }))
            .collect();
        let band = columns(&pts, 2.0).unwrap();
        assert!(band.len() <= 11, "{}", band.len());
        assert_eq!(band[0].x, 0.0);
        assert_eq!(band[band.len() - 1].x, pts[39].x);
        for b in &band[..band.len() - 1] {
            // Every column holds points at both levels, plus the stroke's width.
            assert_eq!((b.y.min, b.y.max), (-1.0, 9.0));
        }
        assert!(band.windows(2).all(|w| w[0].x < w[1].x));
        // A line that turns back, or one with no two points in a column, stays a line.
        assert!(columns(&[pos2(0.0, 0.0), pos2(5.0, 1.0), pos2(4.0, 2.0)], 1.0).is_none());
        assert!(columns(&[pos2(0.0, 0.0), pos2(5.0, 1.0), pos2(10.0, 2.0)], 1.0).is_none());
    }

    #[test]
    fn tick_labels_have_the_steps_decimals_and_no_negative_zero() {
        assert_eq!(format_tick(0.1, 0.05), "0.10");
        assert_eq!(format_tick(-0.1, 0.1), "-0.1");
        assert_eq!(format_tick(30.0, 10.0), "30");
        assert_eq!(format_tick(-1e-17, 0.1), "0");
        assert_eq!(format_tick(2.5, 0.5), "2.5");
        assert_eq!(format_tick(0.0, 0.05), "0");
        assert_eq!(format_tick(1.0, 1e-300), format!("{:.12}", 1.0));
    }

    #[test]
    fn bounds_hold_the_data_with_a_margin_and_map_to_the_frame() {
        let pts = [
            [-0.1, 2.0],
            [0.3, -1.0],
            [f64::NAN, 5.0],
            [0.1, f64::INFINITY],
        ];
        let b = Bounds::around(&pts);
        assert!((b.min[0] - (-0.1 - 0.02)).abs() < 1e-12);
        assert!((b.max[0] - (0.3 + 0.02)).abs() < 1e-12);
        // The points that are not drawn do not count.
        assert!((b.min[1] - (-1.0 - 0.15)).abs() < 1e-12);
        assert!((b.max[1] - (2.0 + 0.15)).abs() < 1e-12);
        let frame = Rect::from_min_max(pos2(10.0, 20.0), pos2(110.0, 70.0));
        let p = b.to_screen(frame, [b.min[0], b.min[1]]);
        assert!((p - frame.left_bottom()).length() < 1e-4);
        let p = b.to_screen(frame, [b.max[0], b.max[1]]);
        assert!((p - frame.right_top()).length() < 1e-4);
        // The hover read-out's inverse: back to the data within f32's resolution.
        for q in [[0.0, 0.0], [0.25, 1.5], [-0.05, -0.9]] {
            let back = b.data_at(frame, b.to_screen(frame, q));
            assert!((back[0] - q[0]).abs() < 1e-5 && (back[1] - q[1]).abs() < 1e-5);
        }
        // Every data point lands inside the frame, at least 5 % of it from each edge.
        for p in pts.iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
            let s = b.to_screen(frame, *p);
            assert!(frame.shrink2(vec2(4.5, 2.2)).contains(s), "{s:?}");
        }
        assert_eq!(
            Bounds::around(&[]),
            Bounds {
                min: [0.0, 0.0],
                max: [1.0, 1.0]
            }
        );
        let flat = Bounds::around(&[[2.0, 0.0], [2.0, 0.0]]);
        assert_eq!((flat.min, flat.max), ([1.8, -0.5], [2.2, 0.5]));
        // An extent far below the values' size is flat too (its labels would need 13 digits).
        let nearly = Bounds::around(&[[1.0, 5.0], [1.0 + 1e-12, 5.0]]);
        assert!((nearly.max[0] - nearly.min[0] - 0.2).abs() < 1e-9);
        // Bounds that would overflow fall back to [0, 1].
        let huge = Bounds::around(&[[-f64::MAX, 0.0], [f64::MAX, 1.0]]);
        assert_eq!((huge.min[0], huge.max[0]), (0.0, 1.0));
    }
}
