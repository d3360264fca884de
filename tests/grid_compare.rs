//! Scoring against a grid: a value function built from the grid itself scores IoU 1 with
//! no false inside or outside; a shifted one scores lower, and the rates add up.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::reach::grid::{CompareOptions, GridFile, GridHeader, GridValue, compare};
use gaitreach::reach::{ValueFunction, ValueQuery};

/// A synthetic grid: `V = |W (x - c)| - 1` on a 4-D box.
fn ball_grid() -> GridValue {
    let shape = vec![9, 11, 11, 13];
    let lo = vec![-0.5, -1.0, -4.0, -8.0];
    let hi = vec![0.5, 1.0, 4.0, 8.0];
    let n: usize = shape.iter().product();
    let c = [0.1, -0.2, -0.5, 0.3];
    let w = [3.0, 1.5, 0.4, 0.2];
    let mut values = Vec::with_capacity(n);
    for i in 0..n {
        let mut rest = i;
        let mut x = [0.0; 4];
        for d in (0..4).rev() {
            let m = rest % shape[d];
            rest /= shape[d];
            x[d] = lo[d] + m as f64 * (hi[d] - lo[d]) / (shape[d] - 1) as f64;
        }
        let r = (0..4)
            .map(|d| (w[d] * (x[d] - c[d])).powi(2))
            .sum::<f64>()
            .sqrt();
        values.push((r - 1.0) as f32);
    }
    let header = GridHeader {
        axes: ["q1", "q2", "dq1", "dq2"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        nodes_inside: vec![values.iter().filter(|&&v| v <= 0.0).count() as u64],
        shape,
        lo,
        hi,
        beta: 0.13,
        horizon: 0.5,
        dt: 0.05,
        hold_s: 0.001,
        controls: vec![],
        segments: 1,
        scheme: "synthetic".into(),
        remap: "off".into(),
        cap: 10.0,
        times: vec![0.5],
        command: String::new(),
        commit: String::new(),
        wall_s: 0.0,
        setup_s: 0.0,
        dp_s: 0.0,
        peak_rss_mib: None,
        downsampled: None,
        sparse: None,
        band: None,
    };
    GridValue::new(GridFile {
        header,
        values: vec![values],
    })
    .unwrap()
}

/// Another value function: the grid shifted in q1 (multiples of the 0.125 spacing).
struct Shifted<'a> {
    inner: &'a GridValue,
    dq1: f64,
}

impl ValueFunction for Shifted<'_> {
    fn horizon(&self) -> f64 {
        self.inner.horizon()
    }
    fn beta_range(&self) -> (f64, f64) {
        self.inner.beta_range()
    }
    fn values(&self, queries: &[ValueQuery]) -> Vec<f64> {
        queries
            .iter()
            .map(|q| {
                let mut x = q.x;
                x[0] -= self.dq1;
                self.inner.at(q.t, &x)
            })
            .collect()
    }
}

fn opts() -> CompareOptions {
    CompareOptions {
        t: 0.5,
        stride: 1,
        slices: vec![("a".into(), [-0.5, 0.3]), ("b".into(), [0.0, 0.0])],
        raster: (41, 51),
        batch: 1000,
    }
}

#[test]
fn the_grid_against_itself_scores_one() {
    let g = ball_grid();
    let c = compare(&g, &g, &opts());
    assert!(c.whole.both > 0);
    assert_eq!(c.whole.iou(), 1.0);
    assert_eq!(c.whole.false_inside_rate(), 0.0);
    assert_eq!(c.whole.false_outside_rate(), 0.0);
    assert_eq!(c.whole.total() as usize, g.axes().len());
    let s = &c.slices[0];
    assert!(s.confusion.both > 0);
    assert_eq!(s.confusion.iou(), 1.0);
}

#[test]
fn a_shifted_value_scores_lower_and_the_rates_are_consistent() {
    let g = ball_grid();
    let small = compare(
        &g,
        &Shifted {
            inner: &g,
            dq1: 0.125,
        },
        &opts(),
    );
    let large = compare(
        &g,
        &Shifted {
            inner: &g,
            dq1: 0.25,
        },
        &opts(),
    );
    let w = &small.whole;
    assert!(w.iou() < 1.0 && w.iou() > 0.0);
    assert!(large.whole.iou() < w.iou());
    assert!(w.false_inside_rate() > 0.0 && w.false_outside_rate() > 0.0);
    // A whole-cell shift preserves the node count inside (the ball stays in the box), so
    // false inside and false outside counts match.
    let (a, b) = (w.other_only as f64, w.grid_only as f64);
    assert_eq!(a, b);
    let iou = w.both as f64 / (w.both + w.grid_only + w.other_only) as f64;
    assert_eq!(w.iou(), iou);
    assert!(small.slices[0].confusion.iou() < 1.0);
    // Slice pixels are scored at the slice velocities.
    let s = &small.slices[0];
    assert_eq!(s.grid.len(), 41 * 51);
    assert_eq!(s.state(0, 0), [-0.5, 1.0, -0.5, 0.3]);
    assert_eq!(s.state(40, 50), [0.5, -1.0, -0.5, 0.3]);
}

#[test]
fn compare_cli_writes_scores_and_pictures() {
    let g = ball_grid();
    let dir = std::env::temp_dir().join(format!("gaitreach-compare-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ball.grid");
    g.file.write(&path).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args(["compare", "--grid"])
        .arg(&path)
        .arg("--value")
        .arg(&path)
        .args(["--slice", "0,0", "--out-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).unwrap()).unwrap();
    assert_eq!(j["whole"]["iou"], 1.0);
    let png = std::fs::read(dir.join("compare_dq0_0.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // A file that is not a grid is a usage error (exit 2), not a panic.
    std::fs::write(dir.join("junk.bin"), b"junk").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args(["compare", "--grid"])
        .arg(dir.join("junk.bin"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}
