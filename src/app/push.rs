//! Drag-to-push: press on the robot (hip or a leg), drag an impulse arrow, release to apply
//! it. The impulse is `P = PUSH_GAIN_NS_PER_M × (drag vector in world metres)`, capped at
//! [`MAX_IMPULSE_NS`]; the harness turns it into the velocity jump `Δdq = D(q)⁻¹ J(q)ᵀ P`
//! at the grabbed point (see [`super::SimHarness::push_velocity_jump`]). While dragging, the
//! preview shows `V(T, x+; β*)` and the feasible gait set `B_feas(x+)` as a strip over β.
//! Nothing is applied before the release, and nothing of the preview is kept after it.

use egui::{Color32, Pos2, Rect, Stroke, Vec2};

use super::feasibility::{self, Tone};
use super::harness::{Action, PushSpec, SimHarness};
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
    /// Whether the point is on the stance leg (else on the swing leg).
    pub on_stance_leg: bool,
    /// Distance from the hip along the leg (m).
    pub along_m: f64,
}

/// A drag moved less than this (points) is a tap: it pushes nothing.
pub const TAP_PT: f32 = 6.0;

/// What the last drawn preview claimed: the gaits feasible at `x⁺` and whether β* is
/// certified there (for the page's status line: the e2e test compares it with the panel
/// after the release).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PreviewClaim {
    /// The gaits β feasible at `x⁺` (rad).
    pub feasible: Vec<f64>,
    /// Whether `V(T, x⁺; β*) ≤ δ(β*)`; `None` when the preview could not tell.
    pub certified: Option<bool>,
}

/// The drag in progress.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PushTool {
    /// The grabbed point, while a drag is on the robot.
    pub grab: Option<Grab>,
    /// Where the press began (screen).
    pub origin: Option<Pos2>,
    /// Current pointer (screen).
    pub pointer: Option<Pos2>,
    /// A touch drag not yet decided: a push once it moves mostly sideways, a scroll of the
    /// page once it moves mostly up or down.
    pub undecided: bool,
    /// A touch drag that scrolls the page instead of pushing.
    pub scrolling: bool,
    /// The walker was running when the push began: paused for the drag (the preview is
    /// of the state the push meets), resumed on release.
    pub resume: bool,
    /// Where the readout was drawn in the last frame (screen).
    pub last_readout: Option<Rect>,
    /// The preview of the last frame that drew one (kept after the release).
    pub last_claim: Option<PreviewClaim>,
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

    /// Handles the pointer on the walker canvas. A press on the robot starts a push: the
    /// walker pauses while the user drags (so the preview is of the state the push is
    /// applied to), and the release queues the push and resumes. A drag shorter than
    /// [`TAP_PT`] is a tap and pushes nothing. With a finger, the drag pushes only once it
    /// has moved mostly sideways; a mostly vertical one scrolls `ui` (the page's column)
    /// instead.
    pub fn interact(
        &mut self,
        ui: &mut egui::Ui,
        resp: &egui::Response,
        h: &mut SimHarness,
        tf: &ViewTransform,
    ) {
        if resp.drag_started() {
            let origin = resp.ctx.input(|i| i.pointer.press_origin());
            let touch = resp.ctx.input(|i| i.any_touches());
            self.grab = origin.and_then(|p| pick(h, tf, p));
            self.origin = origin;
            self.undecided = touch;
            self.scrolling = false;
            if self.grab.is_some() && !touch {
                self.begin(h);
            }
        }
        if self.scrolling {
            ui.scroll_with_delta(Vec2::new(0.0, resp.drag_delta().y));
        }
        if self.grab.is_some() {
            if let Some(p) = resp.interact_pointer_pos() {
                self.pointer = Some(p);
            }
            if self.undecided
                && let (Some(o), Some(p)) = (self.origin, self.pointer)
                && (p - o).length() >= TAP_PT
            {
                self.undecided = false;
                if (p - o).x.abs() >= (p - o).y.abs() {
                    self.begin(h);
                } else {
                    // A vertical swipe: scroll, from where the finger started.
                    self.grab = None;
                    self.scrolling = true;
                    ui.scroll_with_delta(Vec2::new(0.0, (p - o).y));
                }
            }
        }
        if resp.drag_stopped() {
            let moved = match (self.origin, self.pointer) {
                (Some(o), Some(p)) => (p - o).length() >= TAP_PT,
                _ => false,
            };
            if self.grab.is_some()
                && !self.undecided
                && moved
                && let Some(spec) = self.spec(h, tf)
            {
                h.queue(Action::Push(spec));
            }
            if std::mem::take(&mut self.resume) {
                h.queue(Action::Play);
            }
            self.grab = None;
            self.origin = None;
            self.pointer = None;
            self.undecided = false;
            self.scrolling = false;
        }
    }

    /// A push begins: pause a running walker until the release.
    fn begin(&mut self, h: &mut SimHarness) {
        if h.mode() == super::harness::RunMode::Running && h.fall().is_none() {
            h.queue(Action::Pause);
            self.resume = true;
        }
    }

    /// Whether a push is being dragged (decided: not a tap or a scroll yet to be told).
    pub fn dragging(&self) -> bool {
        self.grab.is_some() && !self.undecided
    }

    /// Draws the arrow (to the capped impulse, not past it), the readout (kept inside
    /// `rect`) and the preview band while dragging. Returns whether it drew anything.
    pub fn paint(
        &mut self,
        painter: &egui::Painter,
        rect: Rect,
        h: &SimHarness,
        tf: &ViewTransform,
    ) -> bool {
        self.last_readout = None;
        let (Some(grab), Some(pointer), true) = (self.grab, self.pointer, self.dragging()) else {
            return false;
        };
        let Some(spec) = self.spec(h, tf) else {
            return false;
        };
        let from_world = grab_point_world(h, &grab);
        let from = tf.to_screen(from_world);
        let p = spec.impulse_ns;
        let tip = tf.to_screen([
            from_world[0] + p[0] / PUSH_GAIN_NS_PER_M,
            from_world[1] + p[1] / PUSH_GAIN_NS_PER_M,
        ]);
        let preview = h.preview_push(&spec);
        let ok = preview.value_at_desired.map(|(v, d)| v <= d);
        self.last_claim = Some(PreviewClaim {
            feasible: preview
                .feasible
                .iter()
                .filter(|f| f.2)
                .map(|f| f.0)
                .collect(),
            certified: ok,
        });
        let colour = match ok {
            Some(true) => Color32::from_rgb(60, 200, 90),
            Some(false) => Color32::from_rgb(230, 70, 60),
            None => Color32::from_rgb(240, 200, 60),
        };
        painter.arrow(from, tip - from, Stroke::new(3.0, colour));
        if (pointer - tip).length() > 2.0 {
            // Past the impulse limit: the pointer's leash, thin and grey.
            painter.line_segment([tip, pointer], Stroke::new(1.0, Color32::from_gray(120)));
        }
        let capped = (p[0].hypot(p[1]) - MAX_IMPULSE_NS).abs() < 1e-9;
        let mut text = format!(
            "P = ({:+.2}, {:+.2}) N s{}\nΔdq = ({:+.2}, {:+.2}) rad/s",
            p[0],
            p[1],
            if capped { " (limit)" } else { "" },
            preview.ddq[0],
            preview.ddq[1]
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
        let galley = painter.layout_no_wrap(text, egui::FontId::monospace(12.0), colour);
        let at = readout_rect(pointer, galley.size(), rect);
        painter.rect_filled(
            at.expand(3.0),
            3.0,
            Color32::from_rgba_unmultiplied(15, 18, 22, 200),
        );
        painter.galley(at.min, galley, colour);
        self.last_readout = Some(at);
        if let Some(vm) = h.value_model() {
            let margins: Vec<(f64, f64)> = preview
                .feasible
                .iter()
                .map(|(b, v, _)| (*b, v - vm.delta(*b)))
                .collect();
            let (lo, hi) = h.library().range();
            let line = match preview.value_at_desired {
                Some((v, d)) if v <= d => (
                    Tone::Ok,
                    "after this push β* is certified: x+ is inside its calibrated BRT".to_string(),
                ),
                Some(_) => (
                    Tone::Warn,
                    format!(
                        "after this push β* is not certified; {} certified (not a prediction of a fall: the BRT is an inner estimate)",
                        match margins.iter().filter(|(_, m)| *m <= 0.0).count() {
                            0 => "no gait is".to_string(),
                            k => format!("{k} of {} gaits are", margins.len()),
                        }
                    ),
                ),
                None => (Tone::Plain, String::new()),
            };
            feasibility::paint_band(
                painter,
                rect,
                Some(feasibility::Strip {
                    margins: &margins,
                    beta_star: h.desired_beta(),
                    active: None,
                }),
                &format!(
                    "B_feas(x+) after the push: V − δ over β in [{lo:.3}, {hi:.3}] (white bar: β*)"
                ),
                line,
            );
        }
        true
    }
}

/// Where the readout of a drag goes: up and right of the pointer, flipped to the other
/// side near an edge, and always inside `canvas` (as far as it fits).
pub fn readout_rect(pointer: Pos2, size: Vec2, canvas: Rect) -> Rect {
    let gap = 12.0;
    let mut x = pointer.x + gap;
    if x + size.x > canvas.right() - 4.0 {
        x = pointer.x - gap - size.x;
    }
    let mut y = pointer.y - gap - size.y;
    if y < canvas.top() + 4.0 {
        y = pointer.y + gap;
    }
    let max_x = (canvas.right() - 4.0 - size.x).max(canvas.left() + 4.0);
    let max_y = (canvas.bottom() - 4.0 - size.y).max(canvas.top() + 4.0);
    let min = Pos2::new(
        x.clamp(canvas.left() + 4.0, max_x),
        y.clamp(canvas.top() + 4.0, max_y),
    );
    Rect::from_min_size(min, size)
}
