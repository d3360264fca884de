//! The app's CPU time per frame (a bench binary, not a timed test), native, one thread:
//! the embedded default weights, OSP + gait switching live on the gait, 1400×900 points, as
//! the web page starts. Frames are driven through `egui::Context::run_ui` with a simulated
//! clock at two frame rates: 60 fps (a real browser) and 7.5 fps (the 133 ms frames of the
//! headless software-WebGL Chromium of the e2e test, where every frame carries 8× the
//! simulation). Prints, per part, the median and 95th percentile over 600 frames (after 60
//! warm-up frames): the simulation, the BRT slice, the app's whole `show` (layout
//! included), egui's end of frame (`run_ui` minus `show`) and the tessellation; the sum is
//! what eframe reports as the frame's CPU time, less the GL upload.
//!
//! `cargo bench --bench app`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Instant;

use gaitreach::app::{GaitreachApp, default_config, p50_p95};

fn main() {
    for (label, dt) in [("60 fps", 1.0 / 60.0), ("7.5 fps", 0.1333)] {
        let ctx = egui::Context::default();
        let mut app = GaitreachApp::new(default_config());
        let mut parts: [Vec<f64>; 5] = Default::default();
        let mut t = 0.0;
        for frame in 0..660 {
            t += dt;
            let input = egui::RawInput {
                screen_rect: Some(egui::Rect::from_min_size(
                    egui::Pos2::ZERO,
                    egui::vec2(1400.0, 900.0),
                )),
                time: Some(t),
                predicted_dt: dt as f32,
                ..Default::default()
            };
            let t0 = Instant::now();
            let out = ctx.run_ui(input, |ui| app.show(ui));
            let t1 = Instant::now();
            let prims = ctx.tessellate(out.shapes, out.pixels_per_point);
            let t2 = Instant::now();
            let vertices: usize = prims
                .iter()
                .map(|p| match &p.primitive {
                    egui::epaint::Primitive::Mesh(m) => m.vertices.len(),
                    egui::epaint::Primitive::Callback(_) => 0,
                })
                .sum();
            if frame == 659 && std::env::var_os("APP_BENCH_MESHES").is_some() {
                let mut by: Vec<(String, usize)> = Vec::new();
                for p in &prims {
                    if let egui::epaint::Primitive::Mesh(m) = &p.primitive {
                        let r = p.clip_rect;
                        let key = format!(
                            "{:.0},{:.0} {:.0}x{:.0}",
                            r.min.x,
                            r.min.y,
                            r.width(),
                            r.height()
                        );
                        match by.iter_mut().find(|(k, _)| *k == key) {
                            Some(e) => e.1 += m.vertices.len(),
                            None => by.push((key, m.vertices.len())),
                        }
                    }
                }
                by.sort_by_key(|e| std::cmp::Reverse(e.1));
                for (k, n) in by.iter().take(12) {
                    println!("    clip {k}: {n} vertices");
                }
            }
            let n_prims = prims.len();
            std::hint::black_box(prims);
            if frame >= 60 {
                let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
                parts[0].push(ms(t0, t1));
                parts[1].push(ms(t1, t2));
                parts[2].push(ms(t0, t2));
                parts[3].push(vertices as f64);
                parts[4].push(n_prims as f64);
            }
        }
        let live = app.live().expect("the app loaded");
        let p = live.profile.borrow();
        let show = |name: &str, xs: &mut dyn Iterator<Item = f64>| {
            let (a, b) = p50_p95(xs).unwrap_or((f64::NAN, f64::NAN));
            println!("  {name:<28} p50 {a:6.2} ms  p95 {b:6.2} ms");
        };
        println!(
            "{label}: t = {:.1} s simulated, {} steps, β active {:.4}",
            live.harness.sim().t,
            live.harness.sim().steps,
            live.harness.active_beta()
        );
        show("simulation", &mut p.sim_ms.iter().copied());
        show("BRT slice", &mut p.slice_ms.iter().copied());
        show("plots (layout)", &mut p.plots_ms.iter().copied());
        show("walker view (layout)", &mut p.view_ms.iter().copied());
        show("show (layout included)", &mut p.show_ms.iter().copied());
        show("run_ui", &mut parts[0].iter().copied());
        show("tessellate", &mut parts[1].iter().copied());
        show("run_ui + tessellate", &mut parts[2].iter().copied());
        let (v50, v95) = p50_p95(parts[3].iter().copied()).unwrap_or_default();
        println!("  vertices tessellated        p50 {v50:.0}  p95 {v95:.0}");
        // Each primitive is a draw call with its own buffer uploads (WebGL on the web).
        let (p50, p95) = p50_p95(parts[4].iter().copied()).unwrap_or_default();
        println!("  clipped primitives          p50 {p50:.0}  p95 {p95:.0}");
    }
}
