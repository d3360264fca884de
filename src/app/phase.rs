//! Phase portraits q1–dq1 and q2–dq2 (last seconds of trajectory, the active gait's orbit
//! drawn over it as a wide translucent band) and time series of u, β (active and desired),
//! V and TTR. Lines break at every jump of the state (foot strikes, pushes); legends sit
//! above the plots, outside the data; every axis has a name and a unit.

use egui::Color32;

use super::harness::{Sample, SimHarness};
use super::plot::{self, Trace};

/// Seconds of trajectory drawn in the phase portraits.
pub const TRAIL_S: f64 = 3.0;

const TRAJECTORY: Color32 = Color32::from_rgb(240, 150, 50);
const ORBIT: Color32 = Color32::from_rgb(90, 200, 255);
const TORQUE: Color32 = Color32::from_rgb(200, 120, 230);
const BETA_ACTIVE: Color32 = Color32::from_rgb(120, 210, 130);
// Mid grey: visible on the dark and the light theme alike.
const BETA_STAR: Color32 = Color32::from_rgb(150, 150, 160);
const VALUE: Color32 = Color32::from_rgb(240, 110, 95);
const TTR: Color32 = Color32::from_rgb(90, 170, 255);

/// The panel of four plots: the q1–dq1 and q2–dq2 phase portraits, the torque and the value.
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

fn phase_plot(
    ui: &mut egui::Ui,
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
    let orbit: Vec<[f64; 2]> = orbit.iter().map(|s| [s[a], s[b]]).collect();
    // Points closer than 1/125 of the data's extent (1-2 px) add vertices, not detail.
    let extent = bounding_extent(runs.iter().flatten().chain(&orbit));
    let thin = |pts: &[[f64; 2]]| thin_points(pts, extent, 1.0 / 125.0);
    let runs: Vec<Vec<[f64; 2]>> = runs.iter().map(|r| thin(r)).collect();
    let orbit = [thin(&orbit)];
    plot::show(
        ui,
        height,
        axes,
        &[
            Trace::new(&runs, TRAJECTORY),
            // Drawn last: on top of the trajectory that follows it, as a wide translucent
            // band (distinct from the thin trajectory, which shows through it; one stroke,
            // where a dashed line is a shape per dash).
            Trace::new(&orbit, ORBIT.gamma_multiply(0.55)).width(4.0),
        ],
    );
}

/// The width and height of the points' bounding box (1 where a side is empty or flat).
fn bounding_extent<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>) -> [f64; 2] {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    std::array::from_fn(|d| {
        let w = hi[d] - lo[d];
        if w.is_finite() && w > 0.0 { w } else { 1.0 }
    })
}

/// `points` without those closer than `min` (in units of `extent` per axis) to the last
/// one kept; the first and last points are always kept.
pub fn thin_points(points: &[[f64; 2]], extent: [f64; 2], min: f64) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(points.len());
    for (k, p) in points.iter().enumerate() {
        let far = out.last().is_none_or(|q| {
            let dx = (p[0] - q[0]) / extent[0];
            let dy = (p[1] - q[1]) / extent[1];
            dx * dx + dy * dy >= min * min
        });
        if far || k + 1 == points.len() {
            out.push(*p);
        }
    }
    out
}

/// Thins every run of the series of one plot ([`thin_points`], 1/200 of their common
/// extent): flat stretches (β, mostly) collapse to their ends.
fn thin_series(lines: &mut [Vec<Vec<[f64; 2]>>]) {
    let extent = bounding_extent(lines.iter().flatten().flatten());
    for runs in lines.iter_mut() {
        for run in runs.iter_mut() {
            *run = thin_points(run, extent, 1.0 / 200.0);
        }
    }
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
    let mut lines = [
        series(h, |s| Some(s.u)),
        series(h, |s| Some(10.0 * s.beta_active)),
        series(h, |s| Some(10.0 * s.beta_star)),
    ];
    thin_series(&mut lines);
    let [u, active, star] = lines;
    plot::show(
        ui,
        height,
        ("t (s)", "u (N m); β ×10 (rad)"),
        &[
            Trace::new(&u, TORQUE),
            Trace::new(&active, BETA_ACTIVE).width(3.0),
            // Thin and on top, so it shows where it equals β active.
            Trace::new(&star, BETA_STAR).width(1.0),
        ],
    );
}

fn value_plot(ui: &mut egui::Ui, h: &SimHarness, height: f32) {
    let has_value = h.history().iter().any(|s| s.value.is_some());
    if has_value {
        legend(ui, &[("V(T, x; β active)", VALUE), ("TTR (s)", TTR)]);
    } else {
        legend(ui, &[("no value function loaded", Color32::GRAY)]);
    }
    let axes = ("t (s)", "V (−); TTR (s)");
    if !has_value {
        plot::show(ui, height, axes, &[]);
        return;
    }
    // Samples without a value (the plain ones at strikes) are skipped, not joined to 0.
    let mut lines = [series(h, |s| s.value), series(h, |s| s.ttr)];
    thin_series(&mut lines);
    let [value, ttr] = lines;
    plot::show(
        ui,
        height,
        axes,
        &[Trace::new(&value, VALUE), Trace::new(&ttr, TTR)],
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_ends_and_drops_only_near_points() {
        // 1,001 points along a line: at 1/100 of the extent, about 100 remain.
        let pts: Vec<[f64; 2]> = (0..=1000).map(|i| [i as f64 * 1e-3, 0.5]).collect();
        let thin = thin_points(&pts, bounding_extent(&pts), 1e-2);
        assert_eq!(thin.first(), pts.first());
        assert_eq!(thin.last(), pts.last());
        assert!((100..=102).contains(&thin.len()), "{}", thin.len());
        // No two kept neighbours closer than the threshold, except the forced last point.
        for w in thin[..thin.len() - 1].windows(2) {
            assert!(w[1][0] - w[0][0] >= 1e-2 - 1e-12);
        }
        // A jump is never thinned away.
        let mut step = pts.clone();
        step[500][1] = 3.0;
        let thin = thin_points(&step, bounding_extent(&step), 1e-2);
        assert!(thin.iter().any(|p| p[1] == 3.0));
        assert!(thin_points(&[], [1.0, 1.0], 0.1).is_empty());
    }
}
