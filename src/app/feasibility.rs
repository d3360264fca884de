//! The gait-switching rule made visible: the live `B_feas(x)` strip under the walker (every
//! library gait's calibrated margin `V(T, x; β) − δ(β)` as colour over β, β* and the active
//! β marked) and one line that says what the selected controller does with β* now and why.

use egui::{Color32, Pos2, Rect, Stroke};

use super::harness::{Feasibility, SimHarness};
use super::plugins::ControllerKind;

/// Margin magnitude (value units) at which the strip's colours saturate.
const MARGIN_SCALE: f64 = 0.1;

/// How a reason line reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tone {
    /// β* is feasible.
    Ok,
    /// β* is infeasible or not taken; a caution.
    Warn,
    /// No gait is feasible.
    Error,
    /// Neutral information (nothing checked, or no feasibility data).
    Plain,
}

impl Tone {
    /// The colour on a panel of these visuals (light or dark).
    pub fn colour_on(self, v: &egui::Visuals) -> Color32 {
        match self {
            Tone::Ok if !v.dark_mode => Color32::from_rgb(30, 120, 50),
            Tone::Ok => self.colour(),
            Tone::Warn => v.warn_fg_color,
            Tone::Error => v.error_fg_color,
            Tone::Plain => v.text_color(),
        }
    }

    /// The colour on the (always dark) walker view.
    pub fn colour(self) -> Color32 {
        match self {
            Tone::Ok => Color32::from_rgb(120, 210, 130),
            Tone::Warn => Color32::from_rgb(240, 180, 70),
            Tone::Error => Color32::from_rgb(240, 110, 95),
            Tone::Plain => Color32::from_gray(200),
        }
    }
}

/// The rule the selected controller applies to β*, in a few words.
pub fn rule_text(kind: ControllerKind) -> &'static str {
    match kind {
        ControllerKind::OspSwitchingNearest => {
            "rule: keep β* if feasible, else the feasible gait nearest β* (checked at every foot strike)"
        }
        ControllerKind::OspSwitching => {
            "rule (paper, Algorithm 1): keep β* if feasible, else the gait of smallest margin V − δ"
        }
        ControllerKind::OspFixed => "rule: β* is taken at the next foot strike, without a check",
        ControllerKind::Pi0 => "rule: π0 takes β* at the next foot strike, without a check",
    }
}

fn span(f: &Feasibility) -> String {
    let ok: Vec<f64> = f.feasible().collect();
    match (ok.first(), ok.last()) {
        (Some(a), Some(b)) if ok.len() > 1 => {
            format!(
                "{} of {} gaits, β in [{a:.4}, {b:.4}]",
                ok.len(),
                f.margins.len()
            )
        }
        (Some(a), _) => format!("1 of {} gaits, β = {a:.4}", f.margins.len()),
        _ => format!("none of {} gaits", f.margins.len()),
    }
}

/// What the controller does with β* at the state of the last snapshot, and why.
pub fn reason(h: &SimHarness) -> (Tone, String) {
    let Some(f) = h.feasibility() else {
        return (
            Tone::Plain,
            "no value function: the feasible gait set is unknown".into(),
        );
    };
    let kind = h.controller_kind();
    let (beta_star, m_star) = f.desired;
    let (active, m_active) = f.active;
    let checks = matches!(
        kind,
        ControllerKind::OspSwitching | ControllerKind::OspSwitchingNearest
    );
    if f.feasible().next().is_none() {
        return (
            Tone::Error,
            format!(
                "B_feas empty: no gait's calibrated set holds the state (β* margin {m_star:+.3}); stability is not ensured"
            ),
        );
    }
    if !checks {
        let state = if m_star <= 0.0 {
            "feasible"
        } else {
            "not feasible"
        };
        let what = if (beta_star - active).abs() < 1e-9 {
            "active".to_string()
        } else {
            "taken at the next foot strike, unchecked".to_string()
        };
        return (
            Tone::Plain,
            format!(
                "β* = {beta_star:.4} {what}; its margin V − δ = {m_star:+.3} ({state}). Feasible now: {}",
                span(f)
            ),
        );
    }
    if (beta_star - active).abs() < 1e-9 {
        return if m_active <= 0.0 {
            (
                Tone::Ok,
                format!("β* = {beta_star:.4} active, margin V − δ = {m_active:+.3} (feasible)"),
            )
        } else {
            (
                Tone::Warn,
                format!(
                    "β* = {beta_star:.4} active but outside its calibrated set (V − δ = {m_active:+.3}); feasible now: {}",
                    span(f)
                ),
            )
        };
    }
    if m_star <= 0.0 {
        return (
            Tone::Ok,
            format!(
                "β* = {beta_star:.4} feasible (V − δ = {m_star:+.3}): taken at the next foot strike"
            ),
        );
    }
    let then = match kind {
        ControllerKind::OspSwitchingNearest => match f.nearest_feasible() {
            Some(b) if (b - active).abs() > 1e-9 => {
                format!("next: the nearest feasible, β = {b:.4}")
            }
            _ => format!("keeps β = {active:.4}, the feasible gait nearest β*"),
        },
        _ => format!("keeps the smallest margin, β = {active:.4} ({m_active:+.3})"),
    };
    (
        Tone::Warn,
        format!(
            "β* = {beta_star:.4} refused: V(T, x; β*) − δ(β*) = {m_star:+.3} > 0 (the state is outside its calibrated BRT). Feasible now: {}; {then}",
            span(f)
        ),
    )
}

/// Colour of a margin: green shades where feasible (≤ 0), red shades where not.
pub fn margin_colour(m: f64) -> Color32 {
    super::brt_slice::colour(m, MARGIN_SCALE)
}

/// Draws `margins` (β order) as cells across `strip`, with β* (white bar) and the active β
/// (yellow triangle) marked, and `label` above it.
pub fn paint_strip(
    painter: &egui::Painter,
    strip: Rect,
    margins: &[(f64, f64)],
    beta_star: f64,
    active: Option<f64>,
    label: &str,
) {
    if margins.is_empty() {
        return;
    }
    let n = margins.len() as f32;
    for (k, (_, m)) in margins.iter().enumerate() {
        let x0 = strip.left() + strip.width() * k as f32 / n;
        let x1 = strip.left() + strip.width() * (k + 1) as f32 / n;
        painter.rect_filled(
            Rect::from_min_max(Pos2::new(x0, strip.top()), Pos2::new(x1, strip.bottom())),
            0.0,
            margin_colour(*m),
        );
    }
    let (lo, hi) = (margins[0].0, margins[margins.len() - 1].0);
    let at = |b: f64| {
        let s = if hi > lo {
            ((b - lo) / (hi - lo)) as f32
        } else {
            0.5
        };
        // Cell centres: the first at half a cell in, the last half a cell from the end.
        strip.left() + strip.width() * (s.clamp(0.0, 1.0) * (n - 1.0) + 0.5) / n
    };
    let xs = at(beta_star);
    painter.line_segment(
        [
            Pos2::new(xs, strip.top() - 3.0),
            Pos2::new(xs, strip.bottom() + 3.0),
        ],
        Stroke::new(2.5, Color32::WHITE),
    );
    if let Some(a) = active {
        let xa = at(a);
        let y = strip.bottom() + 1.0;
        painter.add(egui::Shape::convex_polygon(
            vec![
                Pos2::new(xa, y),
                Pos2::new(xa - 5.0, y + 7.0),
                Pos2::new(xa + 5.0, y + 7.0),
            ],
            Color32::from_rgb(255, 225, 60),
            Stroke::NONE,
        ));
    }
    painter.text(
        Pos2::new(strip.left(), strip.top() - 3.0),
        egui::Align2::LEFT_BOTTOM,
        label,
        egui::FontId::proportional(12.0),
        Color32::LIGHT_GRAY,
    );
}

/// What a strip shows: margins over β, β* and (optionally) the active β.
#[derive(Clone, Copy, Debug)]
pub struct Strip<'a> {
    /// `(β, V(T, x; β) − δ(β))` per gait, in β order (≤ 0: feasible).
    pub margins: &'a [(f64, f64)],
    /// The desired gait β*, marked by a white bar (rad).
    pub beta_star: f64,
    /// The active gait, marked in yellow, if shown (rad).
    pub active: Option<f64>,
}

/// A strip with its label and a line of text under it, along the bottom of `rect` (the
/// walker view), over a dark band. Returns the band's rect (nothing else is drawn there).
pub fn paint_band(
    painter: &egui::Painter,
    rect: Rect,
    strip: Option<Strip<'_>>,
    label: &str,
    line: (Tone, String),
) -> Rect {
    let width = (rect.width() - 24.0).max(40.0);
    let galley = painter.layout(
        line.1,
        egui::FontId::proportional(12.0),
        line.0.colour(),
        width,
    );
    let text_pos = Pos2::new(rect.left() + 12.0, rect.bottom() - 6.0 - galley.size().y);
    let bar = Rect::from_min_max(
        Pos2::new(rect.left() + 12.0, text_pos.y - 24.0),
        Pos2::new(rect.right() - 12.0, text_pos.y - 12.0),
    );
    let band = Rect::from_min_max(Pos2::new(rect.left(), bar.top() - 20.0), rect.max);
    painter.rect_filled(band, 0.0, Color32::from_rgba_unmultiplied(15, 18, 22, 210));
    if let Some(st) = strip {
        paint_strip(painter, bar, st.margins, st.beta_star, st.active, label);
    }
    painter.galley(text_pos, galley, Color32::WHITE);
    band
}

/// The live `B_feas(x)` strip and the reason line (see [`paint_band`]).
pub fn paint_live(painter: &egui::Painter, rect: Rect, h: &SimHarness) -> Rect {
    let (lo, hi) = h.library().range();
    let label = if rect.width() < 640.0 {
        format!("B_feas(x): V − δ over β in [{lo:.3}, {hi:.3}]")
    } else {
        format!(
            "B_feas(x) now: V − δ over β in [{lo:.3}, {hi:.3}] (green: feasible; white bar: β*, yellow mark: active)"
        )
    };
    let strip = h.feasibility().map(|f| Strip {
        margins: &f.margins,
        beta_star: f.desired.0,
        active: Some(f.active.0),
    });
    paint_band(painter, rect, strip, &label, reason(h))
}
