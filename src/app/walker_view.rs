//! The walker view: ground, footprints and hip trail, stance (blue) and swing (orange) legs,
//! the camera following the hip, step counter, active β and desired β*, switch flashes.
//! Drags on the robot are handed to [`super::push::PushTool`].

use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};

use super::feasibility;
use super::harness::{RunMode, SimHarness, speed_text};
use super::push::PushTool;
use super::readout::Readout;

const STANCE: Color32 = Color32::from_rgb(70, 140, 230);
const SWING: Color32 = Color32::from_rgb(240, 150, 50);
/// Seconds of simulated time a gait switch stays flashed.
const FLASH_S: f64 = 0.6;

/// World ↔ screen mapping of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewTransform {
    /// Screen point of world `(camera_x, 0)`.
    pub origin: Pos2,
    /// World x at the screen point `origin` (m).
    pub camera_x: f64,
    /// Scale (screen points per metre).
    pub pixels_per_m: f32,
}

impl ViewTransform {
    /// Screen point of world point `p = [x, y]` (m).
    pub fn to_screen(&self, p: [f64; 2]) -> Pos2 {
        Pos2::new(
            self.origin.x + ((p[0] - self.camera_x) as f32) * self.pixels_per_m,
            self.origin.y - (p[1] as f32) * self.pixels_per_m,
        )
    }

    /// World point `[x, y]` (m) of screen point `p`.
    pub fn to_world(&self, p: Pos2) -> [f64; 2] {
        [
            self.camera_x + ((p.x - self.origin.x) / self.pixels_per_m) as f64,
            ((self.origin.y - p.y) / self.pixels_per_m) as f64,
        ]
    }
}

/// The last frame's transform.
#[derive(Clone, Debug, Default)]
pub struct WalkerView {
    /// The overlay's text (see [`Readout`]).
    overlay: Readout<String>,
    /// The transform used for the last frame (tests and the web status line read it).
    pub last_transform: Option<ViewTransform>,
    /// The view's rect in the last frame.
    pub last_rect: Option<Rect>,
}

impl WalkerView {
    /// Screen position of the hip in the last frame drawn.
    pub fn hip_on_screen(&self, h: &SimHarness) -> Option<Pos2> {
        Some(self.last_transform?.to_screen(h.hip_in_world()))
    }

    /// Draws the walker, the ground and overlays, and handles the push drag.
    pub fn ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness, push: &mut PushTool) {
        let rect = ui.available_rect_before_wrap();
        let resp = ui.allocate_rect(rect, Sense::click_and_drag());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Canvas, true, "walker view"));
        let hip = h.hip_in_world();
        // The camera follows the hip exactly: the hip stays put on screen (so a press lands
        // where it was seen) and the ground ticks and footprints show the motion.
        let cam = if hip[0].is_finite() { hip[0] } else { 0.0 };
        // Room for the B_feas band at the bottom: the ground sits above it.
        let band_h = if rect.width() < 560.0 { 96.0 } else { 76.0 };
        let ground = (0.2 * rect.height()).max(band_h + 8.0);
        let ppm = ((rect.height() - ground) / 1.6).clamp(40.0, 600.0);
        let tf = ViewTransform {
            origin: Pos2::new(rect.center().x, rect.bottom() - ground),
            camera_x: cam,
            pixels_per_m: ppm,
        };
        self.last_transform = Some(tf);
        self.last_rect = Some(rect);
        push.interact(ui, &resp, h, &tf);

        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_rgb(22, 26, 32));
        draw_ground(&painter, rect, &tf);
        draw_trail(&painter, h, &tf);
        draw_robot(&painter, h, &tf);
        let now = ui.input(|i| i.time);
        let overlay = self
            .overlay
            .get(now, h.clock_stands_still(), || overlay_lines(h).join("\n"));
        draw_overlay(&painter, rect, h, overlay);
        // The push preview replaces the live strip while a drag is in progress.
        if !push.paint(&painter, rect, h, &tf) {
            feasibility::paint_live(&painter, rect, h);
        }
    }
}

fn draw_ground(painter: &egui::Painter, rect: Rect, tf: &ViewTransform) {
    let y = tf.origin.y;
    painter.rect_filled(
        Rect::from_min_max(Pos2::new(rect.left(), y), rect.max),
        0.0,
        Color32::from_rgb(40, 44, 50),
    );
    painter.line_segment(
        [Pos2::new(rect.left(), y), Pos2::new(rect.right(), y)],
        Stroke::new(2.0, Color32::from_gray(150)),
    );
    // Ticks every 0.25 m so the motion reads even when the camera follows.
    let w = tf.to_world(Pos2::new(rect.left(), y))[0];
    let e = tf.to_world(Pos2::new(rect.right(), y))[0];
    let mut k = (w / 0.25).floor();
    while k * 0.25 <= e {
        let p = tf.to_screen([k * 0.25, 0.0]);
        let len = if (k as i64) % 4 == 0 { 10.0 } else { 5.0 };
        painter.line_segment(
            [p, p + Vec2::new(0.0, len)],
            Stroke::new(1.0, Color32::from_gray(110)),
        );
        k += 1.0;
    }
}

fn draw_trail(painter: &egui::Painter, h: &SimHarness, tf: &ViewTransform) {
    let w = h.world();
    for (k, fx) in w.footprints.iter().enumerate() {
        let a = 60 + (150 * (k + 1) / w.footprints.len().max(1)) as u8;
        let p = tf.to_screen([*fx, 0.0]);
        painter.rect_filled(
            Rect::from_center_size(p + Vec2::new(0.0, 3.0), Vec2::new(10.0, 4.0)),
            1.0,
            Color32::from_rgba_unmultiplied(200, 200, 200, a),
        );
    }
    // Thinned to 2 px: its 300 samples are 1-2 px apart, and each point is tessellated.
    let pts = super::brt_slice::thin_polyline(w.hip_trail.iter().map(|p| tf.to_screen(*p)), 2.0);
    if pts.len() >= 2 {
        painter.line(
            pts,
            Stroke::new(1.5, Color32::from_rgba_unmultiplied(180, 180, 255, 90)),
        );
    }
}

/// A fallen walker as it lies: the figure (`hip`, `swing_foot`, world m) turned about the
/// stance foot, toward the side the hip leans, until the hip is `rest` above the ground;
/// the swing foot, where that turn takes it under the ground, lies on it.
pub fn toppled(foot: [f64; 2], hip: [f64; 2], swing_foot: [f64; 2], rest: f64) -> [[f64; 2]; 2] {
    let dir = if hip[0] >= foot[0] { -1.0 } else { 1.0 };
    let turn = |p: [f64; 2], a: f64| {
        let (s, c) = (a * dir).sin_cos();
        let (dx, dy) = (p[0] - foot[0], p[1] - foot[1]);
        [foot[0] + c * dx - s * dy, foot[1] + s * dx + c * dy]
    };
    // The hip's height falls monotonically over the turn (it starts on the side it leans
    // to): bisection for the angle where it reaches `rest`.
    let (mut lo, mut hi) = (0.0, std::f64::consts::PI);
    if turn(hip, lo)[1] > rest {
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if turn(hip, mid)[1] > rest {
                lo = mid
            } else {
                hi = mid
            }
        }
    } else {
        hi = 0.0;
    }
    let mut s = turn(swing_foot, hi);
    s[1] = s[1].max(0.0);
    [turn(hip, hi), s]
}

fn draw_robot(painter: &egui::Painter, h: &SimHarness, tf: &ViewTransform) {
    let x = h.state();
    if !x.iter().all(|v| v.is_finite()) {
        return;
    }
    let p = h.params();
    let foot = [h.world().stance_foot_x, 0.0];
    let hip = h.hip_in_world();
    let sw = p.swing_foot_position(x[0], x[1]);
    let mut swing_foot = [foot[0] + sw[0], sw[1]];
    let mut hip = hip;
    if h.fall().is_some() {
        [hip, swing_foot] = toppled(foot, hip, swing_foot, 0.02 * p.leg_length_m);
    }
    let (f, hp, s) = (
        tf.to_screen(foot),
        tf.to_screen(hip),
        tf.to_screen(swing_foot),
    );
    let fell = h.fall().is_some();
    let (cs, cw) = if fell {
        (Color32::from_gray(120), Color32::from_gray(90))
    } else {
        (STANCE, SWING)
    };
    painter.line_segment([hp, s], Stroke::new(6.0, cw));
    painter.line_segment([f, hp], Stroke::new(6.0, cs));
    painter.circle_filled(f.lerp(hp, 0.5), 7.0, cs);
    painter.circle_filled(hp.lerp(s, 0.5), 7.0, cw);
    painter.circle_filled(hp, 11.0, Color32::from_gray(230));
    // Flash a ring around the hip after a gait switch.
    if let Some(ev) = h.switches().back() {
        let age = h.sim().t - ev.t;
        if (0.0..FLASH_S).contains(&age) {
            let a = (255.0 * (1.0 - age / FLASH_S)) as u8;
            painter.circle_stroke(
                hp,
                22.0 + 30.0 * age as f32,
                Stroke::new(3.0, Color32::from_rgba_unmultiplied(255, 230, 60, a)),
            );
        }
    }
}

/// The speed line: the requested factor and the one achieved against the wall clock.
pub fn speed_line(h: &SimHarness) -> String {
    let asked = speed_text(h.speed());
    match (h.mode(), h.achieved_rate()) {
        (RunMode::Paused, _) => format!("×{asked} asked · PAUSED"),
        (_, Some(rate)) => format!("×{asked} asked · ×{} achieved", speed_text(rate)),
        (_, None) => format!("×{asked} asked"),
    }
}

/// The overlay's text, top left of the view.
pub fn overlay_lines(h: &SimHarness) -> Vec<String> {
    let mut lines = vec![
        format!("t = {:.2} s   steps {}", h.sim().t, h.sim().steps),
        h.controller_kind().label().to_string(),
        speed_line(h),
        format!(
            "active β = {:.4}   β* = {:.4}",
            h.active_beta(),
            h.desired_beta()
        ),
    ];
    if let Some(ev) = h.switches().back()
        && (0.0..FLASH_S * 2.0).contains(&(h.sim().t - ev.t))
    {
        lines.push(format!("gait switch β {:.4} -> {:.4}", ev.from, ev.to));
    }
    lines
}

/// The overlay's `text` (the [`overlay_lines`] of a recent frame), the notice and a fall.
fn draw_overlay(painter: &egui::Painter, rect: Rect, h: &SimHarness, text: &str) {
    let wrap = (rect.width() - 20.0).max(40.0);
    let galley = painter.layout(
        text.to_owned(),
        egui::FontId::monospace(12.0),
        Color32::from_gray(220),
        wrap,
    );
    let below = rect.top() + 8.0 + galley.size().y + 4.0;
    painter.galley(
        rect.left_top() + Vec2::new(10.0, 8.0),
        galley,
        Color32::WHITE,
    );
    // Notices sit under the overlay, painted on the view: they never move a widget.
    if let Some(n) = h.notice() {
        let g = painter.layout(
            n.text.clone(),
            egui::FontId::proportional(13.0),
            if n.is_error {
                Color32::from_rgb(240, 120, 100)
            } else {
                Color32::LIGHT_GRAY
            },
            wrap,
        );
        painter.galley(Pos2::new(rect.left() + 10.0, below), g, Color32::WHITE);
    }
    if let Some(f) = h.fall() {
        let g = painter.layout(
            format!("FELL: {} — press R or Reset", f.describe()),
            egui::FontId::proportional(20.0),
            Color32::from_rgb(240, 90, 80),
            wrap,
        );
        let pos = Pos2::new(
            rect.center().x - 0.5 * g.size().x,
            rect.top() + 0.35 * rect.height(),
        );
        painter.galley(pos, g, Color32::WHITE);
    }
}

#[cfg(test)]
mod tests {
    use super::toppled;

    #[test]
    fn a_toppled_walker_lies_with_its_hip_on_the_ground() {
        let foot = [0.3, 0.0];
        for (hip, swing) in [
            ([0.5, 0.98], [0.75, 0.1]),
            ([0.1, 0.97], [-0.2, 0.2]),
            ([0.3, 1.0], [0.3, 0.0]),
        ] {
            let [h2, s2] = toppled(foot, hip, swing, 0.02);
            let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
            assert!(
                (d(foot, h2) - d(foot, hip)).abs() < 1e-9,
                "the stance leg keeps its length"
            );
            assert!(
                (h2[1] - 0.02).abs() < 1e-9,
                "the hip rests on the ground: {h2:?}"
            );
            assert!(
                s2[1] >= 0.0,
                "the swing foot is not under the ground: {s2:?}"
            );
            // Toward the side the hip leaned (forward when upright).
            assert!((h2[0] - foot[0]) * (hip[0] - foot[0]) >= 0.0 && h2[0] != foot[0]);
        }
    }
}
