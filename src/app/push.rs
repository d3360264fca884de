//! Drag-to-push: press on the robot (hip or a leg), drag an impulse arrow, release to apply
//! it. The impulse is `P = PUSH_GAIN_NS_PER_M × (drag vector in world metres)`, capped at
//! [`MAX_IMPULSE_NS`]; the harness turns it into the velocity jump `Δdq = D(q)⁻¹ J(q)ᵀ P`
//! at the grabbed point (see [`super::SimHarness::push_velocity_jump`]). While dragging, the
//! preview shows `V(T, x+; β*)` and the feasible gait set `B_feas(x+)` as a strip over β.
//! Nothing is applied before the release, and nothing of the preview is kept after it.

use egui::{Color32, Pos2, Rect, Stroke, Vec2};

use super::harness::{Action, PushPreview, PushSpec, SimHarness};
use super::walker_view::ViewTransform;

/// Impulse per metre of drag (N s / m).
pub const PUSH_GAIN_NS_PER_M: f64 = 4.0;
/// Largest impulse a drag can make (N s).
pub const MAX_IMPULSE_NS: f64 = 12.0;
/// How near the robot a press must be to grab it (points).
pub const GRAB_RADIUS_PT: f32 = 18.0;

/// The grabbed point: which leg and how far from the hip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grab {
    pub on_stance_leg: bool,
    pub along_m: f64,
}

/// The drag in progress.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PushTool {
    pub grab: Option<Grab>,
    /// Current pointer (screen).
    pub pointer: Option<Pos2>,
}

/// World position of a grabbed point for the state `x`, stance foot at `foot_x`.
pub fn grab_point_world(h: &SimHarness, grab: &Grab) -> [f64; 2] {
    let x = h.state();
    let p = h.params();
    let hip = h.hip_in_world();
    let dir = if grab.on_stance_leg {
        x[0].sin()
    } else {
        (x[0] + x[1]).sin()
    };
    let dir_y = if grab.on_stance_leg {
        -x[0].cos()
    } else {
        -(x[0] + x[1]).cos()
    };
    let a = grab.along_m.clamp(0.0, p.leg_length_m);
    [hip[0] + a * dir, hip[1] + a * dir_y]
}

/// The nearest grabbable point to `pointer` within [`GRAB_RADIUS_PT`], if any.
pub fn pick(h: &SimHarness, tf: &ViewTransform, pointer: Pos2) -> Option<Grab> {
    let l = h.params().leg_length_m;
    let hip = tf.to_screen(h.hip_in_world());
    let mut best: Option<(f32, Grab)> = None;
    for on_stance_leg in [true, false] {
        let foot = tf.to_screen(grab_point_world(
            h,
            &Grab {
                on_stance_leg,
                along_m: l,
            },
        ));
        let seg = foot - hip;
        let len2 = seg.length_sq().max(1e-6);
        let s = ((pointer - hip).dot(seg) / len2).clamp(0.0, 1.0);
        let d = (hip + seg * s - pointer).length();
        if d <= GRAB_RADIUS_PT && best.is_none_or(|(bd, _)| d < bd) {
            // Snap presses near the hip onto the hip itself.
            let along_m = if (pointer - hip).length() < GRAB_RADIUS_PT * 0.6 {
                0.0
            } else {
                s as f64 * l
            };
            best = Some((
                d,
                Grab {
                    on_stance_leg,
                    along_m,
                },
            ));
        }
    }
    best.map(|(_, g)| g)
}

impl PushTool {
    /// The push the current drag would apply.
    pub fn spec(&self, h: &SimHarness, tf: &ViewTransform) -> Option<PushSpec> {
        let grab = self.grab?;
        let pointer = self.pointer?;
        let from = grab_point_world(h, &grab);
        let to = tf.to_world(pointer);
        let mut p = [
            PUSH_GAIN_NS_PER_M * (to[0] - from[0]),
            PUSH_GAIN_NS_PER_M * (to[1] - from[1]),
        ];
        let norm = (p[0] * p[0] + p[1] * p[1]).sqrt();
        if !norm.is_finite() {
            return None;
        }
        if norm > MAX_IMPULSE_NS {
            p = [p[0] * MAX_IMPULSE_NS / norm, p[1] * MAX_IMPULSE_NS / norm];
        }
        Some(PushSpec {
            on_stance_leg: grab.on_stance_leg,
            along_m: grab.along_m,
            impulse_ns: p,
        })
    }

    /// Handles the pointer on the walker canvas; queues the push on release.
    pub fn interact(&mut self, resp: &egui::Response, h: &mut SimHarness, tf: &ViewTransform) {
        if resp.drag_started() {
            let origin = resp.ctx.input(|i| i.pointer.press_origin());
            self.grab = origin.and_then(|p| pick(h, tf, p));
        }
        if self.grab.is_some() {
            if let Some(p) = resp.interact_pointer_pos() {
                self.pointer = Some(p);
            }
            if resp.drag_stopped() {
                if let Some(spec) = self.spec(h, tf) {
                    h.queue(Action::Push(spec));
                }
                self.grab = None;
                self.pointer = None;
            }
        }
    }

    /// Draws the arrow and the preview while dragging.
    pub fn paint(&self, painter: &egui::Painter, rect: Rect, h: &SimHarness, tf: &ViewTransform) {
        let (Some(grab), Some(pointer)) = (self.grab, self.pointer) else {
            return;
        };
        let Some(spec) = self.spec(h, tf) else {
            return;
        };
        let from = tf.to_screen(grab_point_world(h, &grab));
        let preview = h.preview_push(&spec);
        let ok = preview.value_at_desired.map(|(v, d)| v <= d);
        let colour = match ok {
            Some(true) => Color32::from_rgb(60, 200, 90),
            Some(false) => Color32::from_rgb(230, 70, 60),
            None => Color32::from_rgb(240, 200, 60),
        };
        painter.arrow(from, pointer - from, Stroke::new(3.0, colour));
        let p = spec.impulse_ns;
        let mut text = format!(
            "P = ({:+.2}, {:+.2}) N s\nΔdq = ({:+.2}, {:+.2}) rad/s",
            p[0], p[1], preview.ddq[0], preview.ddq[1]
        );
        match preview.value_at_desired {
            // What the preview can claim: certified (inside the calibrated set) or not; an
            // uncertified push may still be recovered, the BRT being an inner estimate.
            Some((v, d)) => text.push_str(&format!(
                "\nV(T, x+; β*) = {v:+.3} ({})",
                if v <= d {
                    "certified: inside the calibrated BRT"
                } else if v <= 0.0 {
                    "inside the BRT, not certified"
                } else {
                    "not certified: outside the BRT"
                }
            )),
            None => text.push_str("\nno value function: no preview"),
        }
        painter.text(
            pointer + Vec2::new(12.0, -12.0),
            egui::Align2::LEFT_BOTTOM,
            text,
            egui::FontId::monospace(12.0),
            colour,
        );
        feasibility_strip(painter, rect, h, &preview);
    }
}

/// `B_feas(x+)` as a strip over β along the bottom of the walker view: green inside, red
/// outside, with β* marked.
fn feasibility_strip(painter: &egui::Painter, rect: Rect, h: &SimHarness, pre: &PushPreview) {
    if pre.feasible.is_empty() {
        return;
    }
    let strip = Rect::from_min_max(
        Pos2::new(rect.left() + 20.0, rect.bottom() - 34.0),
        Pos2::new(rect.right() - 20.0, rect.bottom() - 18.0),
    );
    let n = pre.feasible.len() as f32;
    for (k, (_, _, ok)) in pre.feasible.iter().enumerate() {
        let x0 = strip.left() + strip.width() * k as f32 / n;
        let x1 = strip.left() + strip.width() * (k + 1) as f32 / n;
        let c = if *ok {
            Color32::from_rgb(50, 170, 80)
        } else {
            Color32::from_rgb(190, 50, 45)
        };
        painter.rect_filled(
            Rect::from_min_max(Pos2::new(x0, strip.top()), Pos2::new(x1, strip.bottom())),
            0.0,
            c,
        );
    }
    let (lo, hi) = h.library().range();
    let s = ((h.desired_beta() - lo) / (hi - lo)) as f32;
    let x = strip.left() + strip.width() * s.clamp(0.0, 1.0);
    painter.line_segment(
        [
            Pos2::new(x, strip.top() - 4.0),
            Pos2::new(x, strip.bottom() + 4.0),
        ],
        Stroke::new(2.0, Color32::WHITE),
    );
    painter.text(
        Pos2::new(strip.left(), strip.top() - 2.0),
        egui::Align2::LEFT_BOTTOM,
        format!("B_feas(x+) over β in [{lo:.3}, {hi:.3}]   (| = β*)"),
        egui::FontId::proportional(12.0),
        Color32::LIGHT_GRAY,
    );
}
