//! Play / pause / step / reset, speed, the controller selector, the gait slider β*, the
//! scenario presets, keyboard shortcuts and the state readout.

use egui::Key;

use super::Layout;
use super::harness::{Action, RunMode, SPEED_RANGE, SimHarness, speed_step};
use super::plugins::ControllerKind;
use super::readout::Readout;

/// The theme menu's words.
fn theme_label(t: egui::ThemePreference) -> &'static str {
    match t {
        egui::ThemePreference::System => "theme: system",
        egui::ThemePreference::Light => "theme: light",
        egui::ThemePreference::Dark => "theme: dark",
    }
}

/// Lines of text the gait note keeps room for (its height never changes).
pub const NOTE_LINES: usize = 6;

/// Runs `add` in an area exactly `lines` text lines high and as wide as `ui`, clipped:
/// whatever it shows, the widgets after it stay where they are.
pub fn fixed_height(
    ui: &mut egui::Ui,
    lines: usize,
    id: &str,
    add: impl FnOnce(&mut egui::Ui),
) -> egui::Rect {
    let row = ui.text_style_height(&egui::TextStyle::Body) + ui.spacing().item_spacing.y;
    let size = egui::vec2(ui.available_width(), row * lines as f32);
    let (rect, _) = ui.allocate_exact_size(size, egui::Sense::hover());
    let mut child = ui.new_child(
        egui::UiBuilder::new()
            .id_salt(id)
            .max_rect(rect)
            .layout(egui::Layout::top_down(egui::Align::Min)),
    );
    child.set_clip_rect(rect.intersect(ui.clip_rect()));
    add(&mut child);
    rect
}

/// Keyboard shortcuts (ignored while a text field has focus).
pub const SHORTCUTS: &str = "Space play/pause · S step · R reset · +/− speed · Left/Right β*";

/// The toolbar and the side panel's controls: gait, scenario presets and the state readout.
#[derive(Clone, Debug, Default)]
pub struct ControlsPanel {
    /// The State grid's numbers (see [`Readout`]).
    state: Readout<Vec<String>>,
}

/// The State grid's rows: the four coordinates, the torque, steps, pushes, then `V` and the
/// time to reach from the newest sample that has them.
const STATE_ROWS: [&str; 9] = [
    "q1 (rad)",
    "q2 (rad)",
    "dq1 (rad/s)",
    "dq2 (rad/s)",
    "u (N m)",
    "steps",
    "pushes",
    "V(T, x; β) (−)",
    "TTR (s)",
];

/// The State grid's numbers, one per [`STATE_ROWS`] row it shows.
fn state_numbers(h: &SimHarness) -> Vec<String> {
    let x = h.state();
    let mut out: Vec<String> = x.iter().map(|v| format!("{v:+.4}")).collect();
    out.push(format!("{:+.3}", h.last_torque()));
    out.push(format!("{}", h.sim().steps));
    out.push(format!("{}", h.pushes_applied()));
    // The newest sample with a value (the plain ones at strikes carry none).
    let valued = h.history().iter().rev().find(|s| s.value.is_some());
    if let Some(s) = valued.or(h.history().back()) {
        out.push(s.value.map_or("—".into(), |v| format!("{v:+.3}")));
        out.push(s.ttr.map_or("—".into(), |v| format!("{v:.3}")));
    }
    out
}

/// Applies the keyboard shortcuts. Every press counts, also where several land in one frame
/// (a slow page, a quick hand): three ArrowLeft presses move β* three steps, two Minus
/// presses the speed two rungs down, two Space presses toggle twice.
pub fn keyboard(ui: &egui::Ui, h: &mut SimHarness) {
    if ui.ctx().egui_wants_keyboard_input() {
        return;
    }
    let (lo, hi) = h.library().range();
    let step = (hi - lo) / 20.0;
    ui.input(|i| {
        let mut actions = Vec::new();
        for _ in 0..i.num_presses(Key::Space) {
            actions.push(Action::TogglePlay);
        }
        for _ in 0..i.num_presses(Key::S) {
            actions.push(Action::Step);
        }
        if i.key_pressed(Key::R) {
            actions.push(Action::Reset);
        }
        let ups = i.num_presses(Key::Plus) + i.num_presses(Key::Equals);
        let downs = i.num_presses(Key::Minus);
        if ups + downs > 0 {
            let mut speed = h.speed();
            for up in std::iter::repeat_n(true, ups).chain(std::iter::repeat_n(false, downs)) {
                speed = speed_step(speed, up);
            }
            actions.push(Action::SetSpeed(speed));
        }
        let beta_steps =
            i.num_presses(Key::ArrowRight) as f64 - i.num_presses(Key::ArrowLeft) as f64;
        if beta_steps != 0.0 {
            actions.push(Action::SetDesiredBeta(h.desired_beta() + beta_steps * step));
        }
        actions
    })
    .into_iter()
    .for_each(|a| h.queue(a));
}

impl ControlsPanel {
    /// The toolbar's widgets (the caller lays them out in a wrapping row).
    pub fn toolbar_ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness, layout: Layout) {
        {
            ui.strong("gaitreach");
            ui.separator();
            let playing = h.mode() == RunMode::Running;
            if ui.button(if playing { "Pause" } else { "Play" }).clicked() {
                h.queue(if playing { Action::Pause } else { Action::Play });
            }
            if ui.button("Step").clicked() {
                h.queue(Action::Step);
            }
            if ui.button("Reset").clicked() {
                h.queue(Action::Reset);
            }
            if layout == Layout::Narrow {
                ui.end_row();
            } else {
                ui.separator();
            }
            let mut speed = h.speed();
            let r = ui.add(
                egui::Slider::new(&mut speed, SPEED_RANGE.0..=SPEED_RANGE.1)
                    .logarithmic(true)
                    .max_decimals(2)
                    .text("speed ×"),
            );
            if r.changed() {
                h.queue(Action::SetSpeed(speed));
            }
            if layout == Layout::Narrow {
                ui.end_row();
            } else {
                ui.separator();
            }
            let current = h.controller_kind();
            egui::ComboBox::from_label("controller")
                .selected_text(current.label())
                .show_ui(ui, |ui| {
                    for kind in ControllerKind::ALL {
                        let available = h.is_available(kind);
                        let text = if available {
                            kind.label().to_string()
                        } else {
                            format!("{} (not available)", kind.label())
                        };
                        let r = ui.add_enabled(
                            available,
                            egui::Button::selectable(kind == current, text),
                        );
                        if r.clicked() {
                            h.queue(Action::SelectController(kind));
                        }
                    }
                });
            ui.separator();
            // Follows the system's light/dark preference until one is picked here (words,
            // not egui's icon buttons: the default fonts lack their glyphs).
            let mut theme = ui.options(|o| o.theme_preference);
            let before = theme;
            egui::ComboBox::from_id_salt("theme")
                .selected_text(theme_label(theme))
                .show_ui(ui, |ui| {
                    for t in [
                        egui::ThemePreference::System,
                        egui::ThemePreference::Light,
                        egui::ThemePreference::Dark,
                    ] {
                        ui.selectable_value(&mut theme, t, theme_label(t));
                    }
                });
            if theme != before {
                ui.ctx().set_theme(theme);
                // This frame's panels keep the old theme's style, while the web and wgpu
                // painters clear to the new theme's panel colour (the panels are unfilled,
                // `unfilled_panels`): draw the next frame at once, even when paused.
                ui.ctx().request_repaint();
            }
            if layout == Layout::Wide {
                ui.separator();
                ui.weak(SHORTCUTS);
            }
        }
    }

    /// The side panel: the β* slider and gait note, the paper's scenarios and the State grid.
    pub fn side_ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness) {
        ui.heading("Gait");
        let (lo, hi) = h.library().range();
        let mut beta = h.desired_beta();
        let r = ui.add(
            // Shown with 4 decimals, not rounded to them: a fixed-decimals slider stores its
            // rounding, which would move a β* set by the keyboard (a 20th of the range).
            egui::Slider::new(&mut beta, lo..=hi)
                .text("β* (rad)")
                .custom_formatter(|v, _| format!("{v:.4}")),
        );
        if r.changed() {
            h.queue(Action::SetDesiredBeta(beta));
        }
        // "Reset on β*" beside the active gait, above the note: the note's fixed height
        // (which keeps the buttons below still) then ends the section instead of opening a
        // gap above the button.
        ui.horizontal(|ui| {
            ui.label(format!("active β = {:.4} rad", h.active_beta()));
            if ui.button("Reset on β*").clicked() {
                h.queue(Action::ResetAt(h.desired_beta()));
            }
        });
        // The rule and what it does with β* now, in a fixed-height area: the text changes
        // every decision, the buttons below never move.
        let (tone, why) = super::feasibility::reason(h);
        let rule = super::feasibility::rule_text(h.controller_kind());
        fixed_height(ui, NOTE_LINES, "gait-note", |ui| {
            ui.weak(rule);
            ui.colored_label(tone.colour_on(ui.visuals()), why);
        });
        ui.separator();
        ui.heading("Scenarios (paper)");
        // The evaluation's scenarios, the ones the report shows.
        let running = h.scenario().map(|r| r.index);
        let mut start = None;
        for (i, sc) in h.scenarios().iter().enumerate() {
            let button = egui::Button::selectable(running == Some(i), sc.label.as_str());
            if ui.add(button).on_hover_text(&sc.description).clicked() {
                start = Some(i);
            }
        }
        if let Some(i) = start {
            h.queue(Action::StartScenario(i));
        }
        if h.scenario().is_some() && ui.button("Stop scenario").clicked() {
            h.queue(Action::StopScenario);
        }

        ui.separator();
        ui.heading("State");
        let now = ui.input(|i| i.time);
        let numbers = self
            .state
            .get(now, h.clock_stands_still(), || state_numbers(h));
        egui::Grid::new("state").num_columns(2).show(ui, |ui| {
            for (name, v) in STATE_ROWS.iter().zip(numbers) {
                ui.label(*name);
                ui.monospace(v.as_str());
                ui.end_row();
            }
        });
        if let Some(p) = h.last_push() {
            ui.weak(format!(
                "last push at t = {:.2} s: Δdq = ({:+.3}, {:+.3}) rad/s",
                p.t, p.ddq[0], p.ddq[1]
            ));
        }
        ui.weak("Drag from the hip or a leg to push; release to apply.");
    }
}
