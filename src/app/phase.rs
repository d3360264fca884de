//! Phase portraits q1–dq1 and q2–dq2 (last seconds of trajectory, the active gait's orbit
//! overlaid) and time series of u, β (active and desired), V and TTR.

use egui::Color32;
use egui_plot::{Legend, Line, Plot, PlotPoints};

use super::harness::SimHarness;

/// Seconds of trajectory drawn in the phase portraits.
pub const TRAIL_S: f64 = 3.0;

#[derive(Clone, Debug, Default)]
pub struct PhasePanel;

impl PhasePanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness) {
        let beta = h.active_beta();
        let orbit: Vec<[f64; 4]> = h
            .gait(beta)
            .map(|g| g.orbit.iter().map(|s| [s[0], s[1], s[2], s[3]]).collect())
            .unwrap_or_default();
        let t_now = h.sim().t;
        let trail: Vec<[f64; 4]> = h
            .history()
            .iter()
            .filter(|s| s.t >= t_now - TRAIL_S && s.x.iter().all(|v| v.is_finite()))
            .map(|s| s.x)
            .collect();
        let height = (ui.available_height() - 8.0).max(180.0);
        ui.columns(4, |cols| {
            phase_plot(&mut cols[0], "q1–dq1", 0, 2, &orbit, &trail, height);
            phase_plot(&mut cols[1], "q2–dq2", 1, 3, &orbit, &trail, height);
            series_plot(&mut cols[2], "u (N m), β (rad ×10)", h, height, false);
            series_plot(&mut cols[3], "V(T, x; β), TTR (s)", h, height, true);
        });
    }
}

fn phase_plot(
    ui: &mut egui::Ui,
    name: &str,
    a: usize,
    b: usize,
    orbit: &[[f64; 4]],
    trail: &[[f64; 4]],
    height: f32,
) {
    let orbit: PlotPoints = orbit.iter().map(|s| [s[a], s[b]]).collect();
    let trail: PlotPoints = trail.iter().map(|s| [s[a], s[b]]).collect();
    static_plot(name, height).show(ui, |p| {
        p.line(Line::new(format!("{name} gait"), orbit).color(Color32::from_rgb(80, 160, 255)));
        p.line(
            Line::new(format!("{name} trajectory"), trail).color(Color32::from_rgb(240, 150, 50)),
        );
    });
}

/// A plot with a legend that does not scroll, drag or zoom (the panel redraws it live).
fn static_plot(name: &str, height: f32) -> Plot<'_> {
    Plot::new(name)
        .height(height)
        .legend(Legend::default())
        .allow_scroll(false)
        .allow_drag(false)
        .allow_zoom(false)
}

fn series_plot(ui: &mut egui::Ui, name: &str, h: &SimHarness, height: f32, value: bool) {
    let hist = h.history();
    let has_value = hist.iter().any(|s| s.value.is_some());
    static_plot(name, height).show(ui, |p| {
        let series = |f: &dyn Fn(&super::harness::Sample) -> Option<f64>| -> PlotPoints {
            hist.iter()
                .filter_map(|s| f(s).filter(|v| v.is_finite()).map(|v| [s.t, v]))
                .collect()
        };
        if value {
            if has_value {
                p.line(Line::new("V(T, x; β)", series(&|s| s.value)));
                p.line(Line::new("TTR", series(&|s| s.ttr)));
            } else {
                p.line(Line::new("no value function", PlotPoints::default()));
            }
        } else {
            p.line(Line::new("u", series(&|s| Some(s.u))));
            p.line(Line::new(
                "β active ×10",
                series(&|s| Some(10.0 * s.beta_active)),
            ));
            p.line(Line::new("β* ×10", series(&|s| Some(10.0 * s.beta_star))));
        }
    });
}
