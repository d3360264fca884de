//! The report's hand-written SVG writer (`eval::svg`) produces well-formed SVG: the output
//! parses as XML, names are escaped and read back unchanged, every line series is one path
//! whose vertices lie inside the drawing, a cell map has one cell per grid cell, and every
//! figure committed under `reports/paper/` parses too. (The writer is kept rather than
//! replaced by plotters: it has no dependencies and builds for wasm32; this test is what
//! makes it trustworthy.)

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::eval::svg::{CellMap, Panel, Series, panels_row};

fn parse(svg: &str) -> roxmltree::Document<'_> {
    let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}\n{svg}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(
        root.tag_name().namespace(),
        Some("http://www.w3.org/2000/svg")
    );
    doc
}

fn size(doc: &roxmltree::Document<'_>) -> (f64, f64) {
    let r = doc.root_element();
    let num = |a: &str| r.attribute(a).unwrap().parse::<f64>().unwrap();
    (num("width"), num("height"))
}

#[test]
fn panels_parse_with_escaped_names_and_paths_inside_the_drawing() {
    let wave: Vec<(f64, f64)> = (0..400)
        .map(|k| (k as f64 * 0.01, (k as f64 * 0.05).sin()))
        .collect();
    let mut gap = wave.clone();
    gap[200].1 = f64::NAN; // a gap splits the line
    let panel = |name: &str| Panel {
        title: "q1 & q2 <rad>".into(),
        xlabel: "t (s)".into(),
        ylabel: "q (rad)".into(),
        series: vec![
            Series {
                name: name.into(),
                color: "#1f77b4".into(),
                points: wave.clone(),
                markers: false,
            },
            Series {
                name: "gap".into(),
                color: "#d62728".into(),
                points: gap.clone(),
                markers: false,
            },
            Series {
                name: "pts".into(),
                color: "#2ca02c".into(),
                points: wave[..10].to_vec(),
                markers: true,
            },
        ],
    };
    let svg = panels_row(
        "a <title> & more",
        &[panel("a<b & c"), panel("plain")],
        400.0,
        300.0,
    );
    let doc = parse(&svg);
    let (w, h) = size(&doc);
    assert_eq!((w, h), (800.0, 324.0));
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(str::to_string))
        .collect();
    for want in ["a <title> & more", "a<b & c", "q1 & q2 <rad>", "t (s)"] {
        assert!(
            texts.iter().any(|t| t == want),
            "missing text {want:?} in {texts:?}"
        );
    }
    let paths: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("path"))
        .collect();
    assert_eq!(paths.len(), 4, "two line series per panel");
    for p in &paths {
        let d = p.attribute("d").unwrap();
        let mut moves = 0;
        for cmd in d.split_whitespace() {
            moves += usize::from(cmd.starts_with('M'));
            let (x, y) = cmd[1..].split_once(',').unwrap();
            let (x, y) = (x.parse::<f64>().unwrap(), y.parse::<f64>().unwrap());
            assert!(
                (0.0..=w).contains(&x) && (0.0..=h).contains(&y),
                "vertex ({x}, {y}) outside"
            );
        }
        assert!(
            moves == 1 || moves == 2,
            "a NaN splits a line once: {moves} moves"
        );
    }
    let circles = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .count();
    assert_eq!(circles, 20, "ten markers per panel");
}

#[test]
fn cell_map_has_one_cell_per_grid_cell() {
    let (nx, ny) = (12, 22);
    let values: Vec<Vec<Option<f64>>> = (0..nx)
        .map(|i| {
            (0..ny)
                .map(|j| {
                    if (i + j) % 7 == 0 {
                        None
                    } else {
                        Some((i * j) as f64 / 250.0)
                    }
                })
                .collect()
        })
        .collect();
    let map = CellMap {
        title: "success & <rate>".into(),
        xlabel: "q1".into(),
        ylabel: "q2".into(),
        x_range: (-0.3, 0.3),
        y_range: (-1.0, 1.0),
        values,
    };
    let svg = map.to_svg();
    let doc = parse(&svg);
    let (w, h) = size(&doc);
    // Cells are the rects inside the plot area that are not the colour bar or background.
    let rects: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("rect"))
        .collect();
    let num =
        |n: &roxmltree::Node<'_, '_>, a: &str| n.attribute(a).and_then(|v| v.parse::<f64>().ok());
    let cells = rects
        .iter()
        .filter(|r| {
            num(r, "x").is_some_and(|x| x < 64.0 + 360.0)
                && num(r, "width").is_some_and(|cw| cw < 40.0)
        })
        .count();
    assert_eq!(cells, nx * ny);
    for r in &rects {
        if let (Some(x), Some(y)) = (num(r, "x"), num(r, "y")) {
            assert!(x >= 0.0 && x <= w && y >= 0.0 && y <= h);
        }
    }
    assert!(
        doc.descendants()
            .any(|n| n.text() == Some("success & <rate>"))
    );
}

#[test]
fn committed_report_figures_parse() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/paper");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "svg") {
            let text = std::fs::read_to_string(&path).unwrap();
            let doc = parse(&text);
            let (w, h) = size(&doc);
            assert!(w > 0.0 && h > 0.0, "{}", path.display());
            seen += 1;
        }
    }
    assert!(
        seen >= 10,
        "expected the report's hit maps and experiment plots, found {seen}"
    );
}
