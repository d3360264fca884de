//! The app driven headlessly through egui_kittest: it starts, play/pause, a drag on the
//! robot applies the velocity jump `Δdq = D⁻¹ Jᵀ P`, the gait slider sets β*, and the BRT
//! slice panel finishes refining with a synthetic value function.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gaitreach::app::{AppConfig, GaitreachApp, RunMode, SyntheticValue, ValueModel};
use gaitreach::gait::Library;

fn app_harness(config: AppConfig) -> Harness<'static, GaitreachApp> {
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .with_step_dt(1.0 / 60.0)
        .build_ui_state(
            |ui, app: &mut GaitreachApp| app.show(ui),
            GaitreachApp::new(config),
        );
    h.run_steps(3);
    h
}

fn config() -> AppConfig {
    AppConfig {
        fixed_dt_s: Some(1.0 / 60.0),
        ..AppConfig::default()
    }
}

#[test]
fn starts_walking_and_pauses_and_plays() {
    let mut h = app_harness(config());
    let live = h.state().live().expect("loaded");
    assert!(h.state().error().is_none());
    let t0 = live.harness.sim().t;
    h.run_steps(30);
    let t1 = h.state().live().unwrap().harness.sim().t;
    assert!(
        (t1 - t0 - 0.5).abs() < 0.02,
        "30 frames at 60 fps walk 0.5 s: {}",
        t1 - t0
    );

    h.get_by_role_and_label(Role::Button, "Pause").click();
    h.run_steps(2);
    assert_eq!(h.state().live().unwrap().harness.mode(), RunMode::Paused);
    let tp = h.state().live().unwrap().harness.sim().t;
    h.run_steps(10);
    assert_eq!(h.state().live().unwrap().harness.sim().t, tp);

    h.get_by_role_and_label(Role::Button, "Play").click();
    h.run_steps(10);
    assert!(h.state().live().unwrap().harness.sim().t > tp);

    h.key_press(egui::Key::Space);
    h.run_steps(2);
    assert_eq!(h.state().live().unwrap().harness.mode(), RunMode::Paused);
}

#[test]
fn a_drag_on_the_hip_applies_the_impulse_as_a_velocity_jump() {
    let mut h = app_harness(config());
    h.get_by_role_and_label(Role::Button, "Pause").click();
    // Let the layout and the following camera settle.
    h.run_steps(40);
    let (hip, x_before) = {
        let live = h.state().live().unwrap();
        (
            live.view.hip_on_screen(&live.harness).unwrap(),
            live.harness.state(),
        )
    };
    let ppm = h
        .state()
        .live()
        .unwrap()
        .view
        .last_transform
        .unwrap()
        .pixels_per_m as f64;
    let drag = egui::vec2(60.0, -20.0);
    h.hover_at(hip);
    h.run_steps(1);
    h.drag_at(hip);
    h.run_steps(1);
    for k in 1..=6 {
        h.hover_at(hip + drag * (k as f32 / 6.0));
        h.run_steps(1);
    }
    h.drop_at(hip + drag);
    h.run_steps(3);
    let live = h.state().live().unwrap();
    let rec = live.harness.last_push().expect("the drag pushed");
    assert_eq!(rec.x_before, <[f64; 4]>::from(x_before));
    // Grabbed at the hip; P = gain × drag in metres (screen y points down).
    assert!(rec.spec.along_m == 0.0, "{:?}", rec.spec);
    let gain = gaitreach::app::push::PUSH_GAIN_NS_PER_M;
    assert!(
        (rec.spec.impulse_ns[0] - gain * drag.x as f64 / ppm).abs() < 1e-2,
        "{:?} {ppm}",
        rec.spec
    );
    assert!(
        (rec.spec.impulse_ns[1] + gain * drag.y as f64 / ppm).abs() < 1e-2,
        "{:?}",
        rec.spec
    );
    // Δdq = D⁻¹ Jᵀ P with the hip Jacobian J = l [[-cos q1, 0], [-sin q1, 0]].
    let p = live.harness.params();
    let (q1, q2) = (x_before[0], x_before[1]);
    let l = p.leg_length_m;
    let jt_p = nalgebra::Vector2::new(
        -l * q1.cos() * rec.spec.impulse_ns[0] - l * q1.sin() * rec.spec.impulse_ns[1],
        0.0,
    );
    let ddq = p.inertia(q2).lu().solve(&jt_p).unwrap();
    assert!((rec.ddq[0] - ddq[0]).abs() < 1e-9 && (rec.ddq[1] - ddq[1]).abs() < 1e-9);
    let x = live.harness.state();
    assert!((x[2] - x_before[2] - ddq[0]).abs() < 1e-9);
    assert!((x[3] - x_before[3] - ddq[1]).abs() < 1e-9);
    assert!(ddq[0].abs() > 0.05, "a visible push: {ddq}");
}

#[test]
fn the_gait_slider_sets_the_desired_beta() {
    let mut h = app_harness(config());
    let slider = h.get_by_role_and_label(Role::Slider, "β* (rad)");
    slider.set_value_accesskit(0.1);
    h.run_steps(3);
    let b = h.state().live().unwrap().harness.desired_beta();
    assert!((b - 0.1).abs() < 1e-9, "β* = {b}");
    // Out of range is clamped to the library.
    h.get_by_role_and_label(Role::Slider, "β* (rad)")
        .set_value_accesskit(0.5);
    h.run_steps(3);
    let b = h.state().live().unwrap().harness.desired_beta();
    assert!((b - 0.145).abs() < 1e-9, "β* = {b}");
}

#[test]
fn the_slice_panel_says_when_there_is_no_value_function() {
    let mut h = app_harness(config());
    h.run_steps(2);
    assert!(
        h.query_by_label_contains("No value function loaded")
            .is_some()
    );
}

#[test]
fn the_slice_panel_finishes_refining_with_a_synthetic_value_function() {
    let lib = Library::embedded().unwrap();
    let vf = Arc::new(SyntheticValue::new(lib.clone(), 0.5, 0.4));
    let mut h = app_harness(AppConfig {
        value: Some(ValueModel::new("synthetic", vf.clone())),
        ..config()
    });
    h.get_by_role_and_label(Role::Button, "Pause").click();
    h.run_steps(2);
    // A new β* restarts the slice at the coarsest level.
    h.get_by_role_and_label(Role::Slider, "β* (rad)")
        .set_value_accesskit(0.1);
    h.run_steps(2);
    assert!(!h.state().live().unwrap().slice.cache.is_finished());
    let mut frames = 0;
    while !h.state().live().unwrap().slice.cache.is_finished() {
        h.run_steps(1);
        frames += 1;
        assert!(frames < 100, "refinement never finished");
    }
    assert!(frames > 2, "refined across frames, not in one: {frames}");
    let live = h.state().live().unwrap();
    let grid = live.slice.cache.shown().unwrap();
    assert_eq!(grid.n, *gaitreach::app::slice::LEVELS.last().unwrap());
    // The grid holds V(T, ·) of the synthetic function at the cell centres.
    for (i, j) in [(0, 0), (17, 40), (95, 95)] {
        let q = grid.centre(i, j);
        let s = grid.spec;
        let v = gaitreach::reach::ValueFunction::value(
            vf.as_ref(),
            s.t,
            &[q[0], q[1], s.velocities[0], s.velocities[1]],
            s.beta,
        );
        assert_eq!(grid.values[j * grid.n + i], v);
    }
    // The zero level set exists (the gait's own orbit lies inside its target).
    assert!(!grid.contour(0.0).is_empty());
    assert!(h.query_by_label_contains("96×96, done").is_some());
    // V and TTR are recorded while walking.
    let s = live.harness.history().back().unwrap();
    assert!(s.value.is_some_and(f64::is_finite));
}
