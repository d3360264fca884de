//! Phase portraits q1–dq1 and q2–dq2 (last seconds of trajectory, the active gait's orbit
//! drawn over it, dashed) and time series of u, β (active and desired), V and TTR. Lines
//! break at every jump of the state (foot strikes, pushes); legends sit above the plots,
//! outside the data; every axis has a name and a unit.

use egui::Color32;
use egui_plot::{Line, LineStyle, Plot, PlotPoints};

use super::harness::{Sample, SimHarness};

/// Seconds of trajectory drawn in the phase portraits.
pub const TRAIL_S: f64 = 3.0;

const TRAJECTORY: Color32 = Color32::from_rgb(240, 150, 50);
const ORBIT: Color32 = Color32::from_rgb(90, 200, 255);
const TORQUE: Color32 = Color32::from_rgb(200, 120, 230);
const BETA_ACTIVE: Color32 = Color32::from_rgb(120, 210, 130);
const BETA_STAR: Color32 = Color32::from_rgb(230, 230, 230);
const VALUE: Color32 = Color32::from_rgb(240, 110, 95);
const TTR: Color32 = Color32::from_rgb(90, 170, 255);

#[derive(Clone, Debug, Default)]
pub struct PhasePanel;

/// Draws one plot of the given height.
type PlotFn<'a> = &'a dyn Fn(&mut egui::Ui, f32);

/// Splits `(segment, point)` pairs into runs of one segment: one polyline per run, so no
/// line crosses a jump.
pub fn split_at_jumps(points: impl IntoIterator<Item = (u64, [f64; 2])>) -> Vec<Vec<[f64; 2]>> {
    let mut out: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut last = None;
    for (seg, p) in points {
        if !(p[0].is_finite() && p[1].is_finite()) {
            last = None;
            continue;
        }
        if last != Some(seg) {
            out.push(Vec::new());
            last = Some(seg);
        }
        if let Some(run) = out.last_mut() {
            run.push(p);
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

impl PhasePanel {
    /// The four plots in `columns` columns (4, 2 or 1).
    pub fn ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness, columns: usize) {
        let beta = h.active_beta();
        let orbit: Vec<[f64; 4]> = h
            .gait(beta)
            .map(|g| g.orbit.iter().map(|s| [s[0], s[1], s[2], s[3]]).collect())
            .unwrap_or_default();
        let t_now = h.sim().t;
        let trail: Vec<&Sample> = h
            .history()
            .iter()
            .filter(|s| s.t >= t_now - TRAIL_S)
            .collect();
        let h: &SimHarness = h;
        let plots: [PlotFn<'_>; 4] = [
            &|ui, height| {
                phase_plot(
                    ui,
                    "q1 – dq1",
                    ("q1 (rad)", "dq1 (rad/s)"),
                    0,
                    2,
                    &orbit,
                    &trail,
                    height,
                )
            },
            &|ui, height| {
                phase_plot(
                    ui,
                    "q2 – dq2",
                    ("q2 (rad)", "dq2 (rad/s)"),
                    1,
                    3,
                    &orbit,
                    &trail,
                    height,
                )
            },
            &|ui, height| torque_plot(ui, h, height),
            &|ui, height| value_plot(ui, h, height),
        ];
        match columns {
            1 => {
                for p in plots {
                    p(ui, 170.0);
                    ui.add_space(6.0);
                }
            }
            2 => {
                let per_row = (ui.available_height() - ui.spacing().item_spacing.y) / 2.0;
                let height = (per_row - legend_height(ui) - 2.0).max(90.0);
                for row in plots.chunks(2) {
                    ui.columns(2, |cols| {
                        for (c, p) in cols.iter_mut().zip(row) {
                            p(c, height);
                        }
                    });
                }
            }
            _ => {
                let height = (ui.available_height() - legend_height(ui) - 2.0).max(90.0);
                ui.columns(4, |cols| {
                    for (c, p) in cols.iter_mut().zip(plots) {
                        p(c, height);
                    }
                });
            }
        }
    }
}

/// A legend as one line of coloured names above a plot (cut short, never wrapped, so the
/// plot below keeps its height).
fn legend(ui: &mut egui::Ui, entries: &[(&str, Color32)]) {
    let mut job = egui::text::LayoutJob::default();
    let font = egui::TextStyle::Small.resolve(ui.style());
    for (k, (name, c)) in entries.iter().enumerate() {
        let text = if k == 0 {
            format!("— {name}")
        } else {
            format!("   — {name}")
        };
        job.append(&text, 0.0, egui::TextFormat::simple(font.clone(), *c));
    }
    ui.add(egui::Label::new(job).truncate());
}

/// Height of a legend line and the spacing under it.
fn legend_height(ui: &egui::Ui) -> f32 {
    ui.text_style_height(&egui::TextStyle::Small) + ui.spacing().item_spacing.y
}

/// A plot that does not scroll, drag or zoom (the panel redraws it live), with axis names.
fn static_plot<'a>(id: &'a str, height: f32, axes: (&'a str, &'a str)) -> Plot<'a> {
    Plot::new(id)
        .height(height)
        .allow_scroll(false)
        .allow_drag(false)
        .allow_zoom(false)
        .x_axis_label(axes.0)
        .y_axis_label(axes.1)
}

#[allow(clippy::too_many_arguments)]
fn phase_plot(
    ui: &mut egui::Ui,
    id: &str,
    axes: (&str, &str),
    a: usize,
    b: usize,
    orbit: &[[f64; 4]],
    trail: &[&Sample],
    height: f32,
) {
    legend(
        ui,
        &[("trajectory", TRAJECTORY), ("gait orbit (active β)", ORBIT)],
    );
    let runs = split_at_jumps(trail.iter().map(|s| (s.segment, [s.x[a], s.x[b]])));
    let orbit: PlotPoints = orbit.iter().map(|s| [s[a], s[b]]).collect();
    static_plot(id, height, axes).show(ui, |p| {
        for run in runs {
            p.line(Line::new("trajectory", PlotPoints::from(run)).color(TRAJECTORY));
        }
        // Drawn last: on top of the trajectory that follows it.
        p.line(
            Line::new("gait orbit", orbit)
                .color(ORBIT)
                .width(2.0)
                .style(LineStyle::dashed_dense()),
        );
    });
}

fn series(h: &SimHarness, f: impl Fn(&Sample) -> Option<f64>) -> Vec<Vec<[f64; 2]>> {
    split_at_jumps(
        h.history()
            .iter()
            .filter_map(|s| f(s).map(|v| (s.segment, [s.t, v]))),
    )
}

fn torque_plot(ui: &mut egui::Ui, h: &SimHarness, height: f32) {
    legend(
        ui,
        &[
            ("u (N m)", TORQUE),
            ("β active ×10 (rad)", BETA_ACTIVE),
            ("β* ×10 (rad)", BETA_STAR),
        ],
    );
    static_plot("u-beta", height, ("t (s)", "u (N m); β ×10 (rad)")).show(ui, |p| {
        for run in series(h, |s| Some(s.u)) {
            p.line(Line::new("u", PlotPoints::from(run)).color(TORQUE));
        }
        for run in series(h, |s| Some(10.0 * s.beta_active)) {
            p.line(Line::new("β active", PlotPoints::from(run)).color(BETA_ACTIVE));
        }
        for run in series(h, |s| Some(10.0 * s.beta_star)) {
            p.line(
                Line::new("β*", PlotPoints::from(run))
                    .color(BETA_STAR)
                    .style(LineStyle::dashed_dense()),
            );
        }
    });
}

fn value_plot(ui: &mut egui::Ui, h: &SimHarness, height: f32) {
    let has_value = h.history().iter().any(|s| s.value.is_some());
    if has_value {
        legend(ui, &[("V(T, x; β active)", VALUE), ("TTR (s)", TTR)]);
    } else {
        legend(ui, &[("no value function loaded", Color32::GRAY)]);
    }
    static_plot("value-ttr", height, ("t (s)", "V (−); TTR (s)")).show(ui, |p| {
        if !has_value {
            return;
        }
        // Samples without a value (the plain ones at strikes) are skipped, not joined to 0.
        for run in series(h, |s| s.value) {
            p.line(Line::new("V", PlotPoints::from(run)).color(VALUE));
        }
        for run in series(h, |s| s.ttr) {
            p.line(Line::new("TTR", PlotPoints::from(run)).color(TTR));
        }
    });
}
