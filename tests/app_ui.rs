//! The app driven headlessly through egui_kittest: it starts, play/pause, a drag on the
//! robot applies the velocity jump `Δdq = D⁻¹ Jᵀ P`, the gait slider sets β*, and the BRT
//! slice panel finishes refining with a synthetic value function.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gaitreach::app::{
    AppConfig, GaitreachApp, RunMode, SyntheticValue, VALUE_EVERY_SAMPLES, ValueModel,
};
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
    let spec = rec.spec.expect("a user's push has its impulse");
    // Grabbed at the hip; P = gain × drag in metres (screen y points down).
    assert!(spec.along_m == 0.0, "{spec:?}");
    let gain = gaitreach::app::push::PUSH_GAIN_NS_PER_M;
    assert!(
        (spec.impulse_ns[0] - gain * drag.x as f64 / ppm).abs() < 1e-2,
        "{:?} {ppm}",
        rec.spec
    );
    assert!(
        (spec.impulse_ns[1] + gain * drag.y as f64 / ppm).abs() < 1e-2,
        "{:?}",
        rec.spec
    );
    // Δdq = D⁻¹ Jᵀ P with the hip Jacobian J = l [[-cos q1, 0], [-sin q1, 0]].
    let p = live.harness.params();
    let (q1, q2) = (x_before[0], x_before[1]);
    let l = p.leg_length_m;
    let jt_p = nalgebra::Vector2::new(
        -l * q1.cos() * spec.impulse_ns[0] - l * q1.sin() * spec.impulse_ns[1],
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

/// The slider shows β* with 4 decimals but keeps the value it did not set: a keyboard step
/// (a 20th of the range, 0.00365 rad) is not rounded to 0.0001 the frame after.
#[test]
fn the_gait_slider_does_not_round_a_beta_it_did_not_set() {
    let mut h = app_harness(config());
    let b = 0.13 - 0.00365;
    h.state_mut()
        .live_mut()
        .unwrap()
        .harness
        .queue(gaitreach::app::Action::SetDesiredBeta(b));
    h.run_steps(3);
    assert_eq!(h.state().live().unwrap().harness.desired_beta(), b);
    assert!(h.query_by_label_contains("0.1264").is_some() || h.query_by_value("0.1264").is_some());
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
    // A query count per frame, not a time: the test does not depend on the machine.
    h.state_mut().live_mut().unwrap().slice.frame_budget_ms = None;
    h.get_by_role_and_label(Role::Button, "Pause").click();
    h.run_steps(2);
    // A new β* restarts the slice at the coarsest level.
    h.get_by_role_and_label(Role::Slider, "β* (rad)")
        .set_value_accesskit(0.1);
    h.run_steps(2);
    assert!(!h.state().live().unwrap().slice.cache().is_finished());
    let mut frames = 0;
    while !h.state().live().unwrap().slice.cache().is_finished() {
        h.run_steps(1);
        frames += 1;
        assert!(frames < 100, "refinement never finished");
    }
    assert!(frames > 2, "refined across frames, not in one: {frames}");
    let live = h.state().live().unwrap();
    let grid = live.slice.cache().shown().unwrap().clone();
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
    // V and TTR are recorded while walking, on one sample of every VALUE_EVERY_SAMPLES.
    let recent: Vec<_> = live
        .harness
        .history()
        .iter()
        .rev()
        .take(2 * VALUE_EVERY_SAMPLES)
        .collect();
    let valued = recent.iter().filter(|s| s.value.is_some()).count();
    assert!(valued >= 1 && valued < recent.len(), "{recent:?}");
    assert!(recent.iter().all(|s| s.value.is_none_or(f64::is_finite)));
}

fn app_at(config: AppConfig, size: egui::Vec2) -> Harness<'static, GaitreachApp> {
    let mut h = Harness::builder()
        .with_size(size)
        .with_step_dt(1.0 / 60.0)
        .build_ui_state(
            |ui, app: &mut GaitreachApp| app.show(ui),
            GaitreachApp::new(config),
        );
    h.run_steps(4);
    h
}

fn synthetic_config() -> AppConfig {
    let lib = Library::embedded().unwrap();
    AppConfig {
        value: Some(ValueModel::new(
            "synthetic",
            Arc::new(SyntheticValue::new(lib, 0.5, 0.4)),
        )),
        ..config()
    }
}

#[test]
fn the_scenario_buttons_hold_still_when_notices_and_refusals_appear() {
    let mut h = app_harness(synthetic_config());
    let rects = |h: &Harness<'static, GaitreachApp>| {
        ["β increasing", "β min/max every 2 steps", "Reset on β*"]
            .map(|label| h.get_by_role_and_label(Role::Button, label).rect())
    };
    let before = rects(&h);
    // A notice (an unavailable controller), a far β* and a scenario with a push: the
    // note above the list changes its text, the list stays put.
    {
        let live = h.state_mut().live_mut().unwrap();
        live.harness.queue(gaitreach::app::Action::SelectController(
            gaitreach::app::ControllerKind::OspSwitching,
        ));
        live.harness
            .queue(gaitreach::app::Action::SetDesiredBeta(0.078));
    }
    h.run_steps(3);
    assert!(h.state().live().unwrap().harness.notice().is_some());
    assert_eq!(rects(&h), before, "a notice moved the buttons");
    h.get_by_role_and_label(Role::Button, "push at β = 0.096")
        .click();
    for _ in 0..6 {
        h.run_steps(50);
        assert_eq!(rects(&h), before, "the scenario moved the buttons");
    }
}

/// Every top-level panel lies inside the window, none overlaps another, and the walker
/// view has the width the layout promises.
fn check_layout(size: egui::Vec2) {
    let mut h = app_at(synthetic_config(), size);
    h.run_steps(10);
    let live = h.state().live().unwrap();
    let screen = egui::Rect::from_min_size(egui::Pos2::ZERO, size).expand(0.5);
    let rects = &live.panel_rects;
    assert!(rects.iter().any(|(n, _)| *n == "walker"), "{rects:?}");
    for (name, r) in rects {
        assert!(
            screen.contains_rect(*r),
            "{size:?}: {name} {r:?} leaves the window"
        );
    }
    for (i, (a, ra)) in rects.iter().enumerate() {
        for (b, rb) in &rects[i + 1..] {
            let overlap = ra.intersect(*rb);
            let area = overlap.width().max(0.0) * overlap.height().max(0.0);
            // Panels share their borders (a point or so), never their insides.
            assert!(
                area <= 2.0 * ra.width().max(rb.height()),
                "{size:?}: {a} {ra:?} overlaps {b} {rb:?}"
            );
        }
    }
    let walker = rects.iter().find(|(n, _)| *n == "walker").unwrap().1;
    match live.layout {
        gaitreach::app::Layout::Wide => assert!(size.x >= 1200.0),
        gaitreach::app::Layout::Medium | gaitreach::app::Layout::Narrow => {
            assert!(
                walker.width() >= 0.6 * size.x,
                "{size:?}: the walker is {} wide",
                walker.width()
            )
        }
    }
    assert!(walker.height() >= 250.0, "{size:?}: walker {walker:?}");
    // The slider and the scenarios are reachable: in the side panel or further down the
    // one column.
    assert!(
        h.query_by_label("β increasing").is_some() || live.layout == gaitreach::app::Layout::Medium
    );
}

#[test]
fn the_layout_fits_a_phone() {
    check_layout(egui::vec2(390.0, 844.0));
    let h = app_at(synthetic_config(), egui::vec2(390.0, 844.0));
    assert_eq!(
        h.state().live().unwrap().layout,
        gaitreach::app::Layout::Narrow
    );
}

#[test]
fn the_layout_fits_a_small_laptop() {
    check_layout(egui::vec2(1024.0, 640.0));
}

#[test]
fn the_layout_fits_a_full_hd_screen() {
    check_layout(egui::vec2(1920.0, 1080.0));
}

#[test]
fn the_push_readout_stays_inside_the_view_and_the_impulse_is_capped() {
    let mut h = app_harness(synthetic_config());
    h.get_by_role_and_label(Role::Button, "Pause").click();
    h.run_steps(20);
    let (hip, view) = {
        let live = h.state().live().unwrap();
        (
            live.view.hip_on_screen(&live.harness).unwrap(),
            live.view.last_rect.unwrap(),
        )
    };
    // Far to the left, down to the bottom: past the impulse limit and to the view's edges.
    let far = egui::pos2(view.left() + 3.0, view.bottom() - 3.0);
    h.hover_at(hip);
    h.run_steps(1);
    h.drag_at(hip);
    h.run_steps(1);
    for k in 1..=8 {
        h.hover_at(hip + (far - hip) * (k as f32 / 8.0));
        h.run_steps(1);
    }
    let live = h.state().live().unwrap();
    let readout = live.push.last_readout.expect("a readout while dragging");
    assert!(view.contains_rect(readout), "{readout:?} outside {view:?}");
    // At every corner, any readout that fits the view stays in it.
    for corner in [
        view.left_top(),
        view.right_top(),
        view.left_bottom(),
        view.right_bottom(),
    ] {
        let r = gaitreach::app::push::readout_rect(corner, egui::vec2(300.0, 50.0), view);
        assert!(view.contains_rect(r), "{corner:?}: {r:?}");
    }
    // Further, out of the view over the side panel: the impulse stops at its limit.
    let out = egui::pos2(1.0, 890.0);
    h.hover_at(out);
    h.run_steps(1);
    let live = h.state().live().unwrap();
    let tf = live.view.last_transform.unwrap();
    let mut tool = live.push.clone();
    tool.pointer = Some(hip + egui::vec2(-5000.0, 3000.0));
    let spec = tool.spec(&live.harness, &tf).unwrap();
    let p = spec.impulse_ns[0].hypot(spec.impulse_ns[1]);
    assert!(
        (p - gaitreach::app::push::MAX_IMPULSE_NS).abs() < 1e-9,
        "P = {p}"
    );
    h.drop_at(out);
    h.run_steps(2);
}

#[test]
fn a_current_velocities_slice_finishes_while_the_robot_walks() {
    let mut h = app_harness(synthetic_config());
    {
        let live = h.state_mut().live_mut().unwrap();
        live.slice.velocities = gaitreach::app::brt_slice::Velocities::Current;
        // A query count per frame, not a time: the test does not depend on the machine.
        live.slice.frame_budget_ms = None;
    }
    let mut finest = None;
    for frame in 0..120 {
        h.run_steps(1);
        let live = h.state().live().unwrap();
        if finest.is_none() && live.slice.cache().shown().is_some_and(|g| g.n == 96) {
            finest = Some(frame);
        }
    }
    let live = h.state().live().unwrap();
    assert!(live.harness.sim().t > 1.5, "it walked");
    assert!(
        finest.is_some_and(|f| f < 20),
        "96×96 reached at frame {finest:?}"
    );
    assert_eq!(
        live.slice.cache().abandoned,
        0,
        "no computation was restarted unfinished"
    );
    // It keeps following the robot: the slice shown is of recent velocities.
    let shown = live.slice.cache().shown().unwrap().clone();
    assert_eq!(shown.n, 96);
    let x = live.harness.state();
    let spec = *live.slice.cache().spec().unwrap();
    assert!((spec.velocities[0] - x[2]).abs() < 2.0 && (spec.velocities[1] - x[3]).abs() < 4.0);
}

#[test]
fn the_gait_note_says_why_a_far_beta_star_is_refused_or_taken() {
    let mut h = app_harness(synthetic_config());
    h.get_by_role_and_label(Role::Slider, "β* (rad)")
        .set_value_accesskit(0.09);
    h.run_steps(3);
    let live = h.state().live().unwrap();
    let f = live
        .harness
        .feasibility()
        .expect("a snapshot with a value model");
    assert!((f.desired.0 - 0.09).abs() < 1e-9);
    assert_eq!(f.margins.len(), live.harness.library().betas().len());
    let (_, why) = gaitreach::app::feasibility::reason(&live.harness);
    assert!(
        why.contains("0.0900") && why.contains("V − δ") || why.contains("B_feas empty"),
        "{why}"
    );
    assert!(
        h.query_by_label_contains(why.as_str()).is_some(),
        "shown: {why}"
    );
}

#[test]
fn the_speed_box_and_the_overlay_agree_after_seven_minus_presses() {
    let mut h = app_harness(config());
    for _ in 0..7 {
        h.key_press(egui::Key::Minus);
        h.run_steps(1);
    }
    let live = h.state().live().unwrap();
    let s = live.harness.speed();
    assert_eq!(s, 0.1, "the ladder ends at the slowest speed");
    let line = gaitreach::app::walker_view::speed_line(&live.harness);
    assert!(line.starts_with("×0.1 asked"), "{line}");
    h.key_press(egui::Key::Plus);
    h.run_steps(1);
    assert_eq!(h.state().live().unwrap().harness.speed(), 0.15);
}

/// Presses that land in one frame all count: the page at 20 fps got 8 of 11 ArrowLeft
/// presses 50 ms apart when each frame counted one. `controls::keyboard` is driven with a
/// bare context, so that egui's arrow-key focus navigation, which the whole app's widgets
/// take part in, does not enter the count.
#[test]
fn every_key_press_in_one_frame_counts() {
    use gaitreach::app::controls::keyboard;
    use gaitreach::app::harness::speed_step;

    let lib = Arc::new(Library::embedded().unwrap());
    let (lo, hi) = lib.range();
    let step = (hi - lo) / 20.0;
    let mut sim = gaitreach::app::SimHarness::new(lib, 0.13).unwrap();
    let ctx = egui::Context::default();
    let frame = |sim: &mut gaitreach::app::SimHarness, keys: &[egui::Key]| {
        let press = |key: egui::Key, pressed: bool| egui::Event::Key {
            key,
            physical_key: None,
            pressed,
            repeat: false,
            modifiers: egui::Modifiers::NONE,
        };
        let input = egui::RawInput {
            events: keys
                .iter()
                .flat_map(|&k| [press(k, true), press(k, false)])
                .collect(),
            ..Default::default()
        };
        let _ = ctx.run_ui(input, |ui| keyboard(ui, sim));
        sim.update(0.0);
    };

    let b0 = sim.desired_beta();
    frame(&mut sim, &[egui::Key::ArrowLeft; 3]);
    let b1 = sim.desired_beta();
    assert!(
        (b1 - (b0 - 3.0 * step)).abs() < 1e-12,
        "three presses in one frame, three steps: {b0} -> {b1} (step {step})"
    );
    use egui::Key::{ArrowLeft, ArrowRight, Minus};
    frame(&mut sim, &[ArrowRight, ArrowLeft, ArrowRight]);
    let b2 = sim.desired_beta();
    assert!(
        (b2 - (b1 + step)).abs() < 1e-12,
        "net one step right: {b1} -> {b2}"
    );

    let s0 = sim.speed();
    frame(&mut sim, &[Minus, Minus]);
    let expected = speed_step(speed_step(s0, false), false);
    assert!(
        expected < speed_step(s0, false),
        "two distinct rungs below {s0}"
    );
    assert_eq!(sim.speed(), expected);
}

/// The slice's time per frame shrinks as the simulation's grows, within its bounds.
#[test]
fn the_slice_gets_what_the_simulation_leaves_of_the_frame() {
    use gaitreach::app::brt_slice::{
        SIM_AND_SLICE_FRAME_MS, SLICE_FRAME_MS, SLICE_MIN_FRAME_MS, slice_frame_ms,
    };
    assert_eq!(slice_frame_ms(0.0), SLICE_FRAME_MS);
    assert!((slice_frame_ms(1.5) - (SIM_AND_SLICE_FRAME_MS - 1.5)).abs() < 1e-12);
    assert_eq!(slice_frame_ms(10.0), SLICE_MIN_FRAME_MS);
    assert_eq!(slice_frame_ms(f64::NAN), SLICE_MIN_FRAME_MS);
}

/// The panels are left unfilled and the frame is cleared to their colour instead (one
/// blended full-window fill and a primitive per panel fewer for WebGL): after the first
/// frame both themes' panel fill is transparent, and the clear colour is each theme's
/// stock panel colour, so the picture is what the filled panels drew.
#[test]
fn panels_are_cleared_not_filled() {
    use eframe::App as _;
    let h = app_harness(config());
    // No shape of the frame is a rectangle in a stock panel colour (what the panels' frames
    // painted before).
    let stock = [
        egui::Visuals::dark().panel_fill,
        egui::Visuals::light().panel_fill,
    ];
    let filled = h
        .output()
        .shapes
        .iter()
        .filter(|c| matches!(&c.shape, egui::Shape::Rect(r) if stock.contains(&r.fill)))
        .count();
    assert_eq!(filled, 0, "rectangles filled with a panel colour");
    for (theme, stock) in [
        (egui::Theme::Dark, egui::Visuals::dark()),
        (egui::Theme::Light, egui::Visuals::light()),
    ] {
        let visuals = &h.ctx.style_of(theme).visuals;
        assert_eq!(visuals.panel_fill, egui::Color32::TRANSPARENT, "{theme:?}");
        assert_ne!(stock.panel_fill, egui::Color32::TRANSPARENT);
        assert_eq!(
            h.state().clear_color(visuals),
            stock.panel_fill.to_normalized_gamma_f32(),
            "{theme:?}"
        );
    }
}

/// A push dragged while the walker runs: the walker stands still for the drag (the preview
/// is of the state the push meets), the release applies the push and resumes, and what the
/// preview claimed (the feasible gaits, β* certified or not) is what the panel's snapshot
/// at `x⁺` says. A press released within a few points is a tap: no push.
#[test]
fn a_push_dragged_while_walking_meets_the_previewed_state_and_a_tap_pushes_nothing() {
    let mut h = app_harness(synthetic_config());
    h.run_steps(40);
    let hip = {
        let live = h.state().live().unwrap();
        assert_eq!(live.harness.mode(), RunMode::Running);
        live.view.hip_on_screen(&live.harness).unwrap()
    };
    // A tap: press and release 2 points away.
    h.hover_at(hip);
    h.run_steps(1);
    h.drag_at(hip);
    h.run_steps(1);
    h.hover_at(hip + egui::vec2(2.0, 0.0));
    h.run_steps(1);
    h.drop_at(hip + egui::vec2(2.0, 0.0));
    h.run_steps(2);
    assert_eq!(
        h.state().live().unwrap().harness.pushes_applied(),
        0,
        "a tap pushed"
    );
    assert_eq!(h.state().live().unwrap().harness.mode(), RunMode::Running);

    let hip = {
        let live = h.state().live().unwrap();
        live.view.hip_on_screen(&live.harness).unwrap()
    };
    let drag = egui::vec2(70.0, -10.0);
    h.hover_at(hip);
    h.run_steps(1);
    h.drag_at(hip);
    h.run_steps(1);
    let mut during = Vec::new();
    for k in 1..=6 {
        h.hover_at(hip + drag * (k as f32 / 6.0));
        h.run_steps(1);
        during.push(h.state().live().unwrap().harness.state());
    }
    assert_eq!(h.state().live().unwrap().harness.mode(), RunMode::Paused);
    assert!(
        during.windows(2).skip(1).all(|w| w[0] == w[1]),
        "the walker stood still while dragged"
    );
    let claim = h
        .state()
        .live()
        .unwrap()
        .push
        .last_claim
        .clone()
        .expect("a preview while dragging");
    let x_previewed = h.state().live().unwrap().harness.state();
    h.drop_at(hip + drag);
    h.run_steps(3);
    let live = h.state().live().unwrap();
    assert_eq!(live.harness.mode(), RunMode::Running, "resumed");
    let rec = live.harness.last_push().expect("the drag pushed");
    assert_eq!(rec.x_before, <[f64; 4]>::from(x_previewed));
    let at = live
        .harness
        .feasibility_at_push()
        .expect("a snapshot at x+");
    assert_eq!(claim.feasible, at.feasible().collect::<Vec<_>>());
    assert_eq!(claim.certified, Some(at.desired.1 <= 0.0));
}

/// The walker picker: clicking a shipped walker reloads the app on its bundle (its leg
/// length, its gait range); a bundle whose files belong to another walker is refused with
/// the reason, and the running walker stays.
#[test]
fn the_walker_picker_switches_bundles_and_refuses_mixed_ones() {
    let mut h = app_harness(gaitreach::app::AppConfig {
        fixed_dt_s: Some(1.0 / 60.0),
        ..gaitreach::app::default_config()
    });
    assert_eq!(h.state().live().unwrap().walkers.current, "paper");
    assert_eq!(h.state().live().unwrap().harness.params().leg_length_m, 1.0);
    h.get_by_role_and_label(Role::Button, "short-legs").click();
    h.run_steps(6);
    let live = h.state().live().expect("reloaded");
    assert_eq!(live.walkers.current, "short-legs");
    assert_eq!(live.harness.params().leg_length_m, 0.8);
    assert_eq!(live.harness.params().torque_limit_nm, 2.5);
    assert!(
        live.harness.value_model().is_some(),
        "the bundle's value runs"
    );

    // Another walker's gait library in the short-legs bundle: refused, walker kept.
    let mut files = gaitreach::app::walkers::files_of("short-legs").unwrap();
    files.gaits = Some(gaitreach::gait::EMBEDDED_GAITS.to_string());
    h.state_mut().live_mut().unwrap().walkers.offer(files);
    h.run_steps(3);
    let live = h.state().live().unwrap();
    assert_eq!(live.walkers.current, "short-legs");
    let (ok, msg) = live.walkers.message.clone().unwrap();
    assert!(!ok && msg.contains("made for another walker"), "{msg}");

    h.get_by_role_and_label(Role::Button, "paper").click();
    h.run_steps(6);
    let live = h.state().live().unwrap();
    assert_eq!(live.walkers.current, "paper");
    assert_eq!(live.harness.params().leg_length_m, 1.0);
}

/// The final layout from the first frame: at a small laptop, the default window and a
/// large screen, every panel's rectangle stays where the first live frame put it while the
/// walker walks and the plots fill (a resizable plots panel used to shrink to its content a
/// few pixels a frame, so the robot rescaled for seconds).
#[test]
fn the_layout_does_not_move_after_the_first_frame() {
    for (w, hgt) in [(1024.0, 768.0), (1400.0, 900.0), (1920.0, 1080.0)] {
        let mut h = Harness::builder()
            .with_size(egui::vec2(w, hgt))
            .with_step_dt(1.0 / 60.0)
            .build_ui_state(
                |ui, app: &mut GaitreachApp| app.show(ui),
                GaitreachApp::new(AppConfig {
                    fixed_dt_s: Some(1.0 / 60.0),
                    ..gaitreach::app::default_config()
                }),
            );
        h.run_steps(3);
        let first = h.state().live().expect("loaded").panel_rects.clone();
        assert!(first.iter().any(|(n, _)| *n == "walker"), "{first:?}");
        for _ in 0..240 {
            h.run_steps(1);
            let now = &h.state().live().unwrap().panel_rects;
            assert_eq!(now, &first, "{w}x{hgt}: the layout moved");
        }
    }
}
