//! `gaitreach compare`: scores a value function against a grid file — IoU of the two BRTs
//! over the grid nodes and on q1–q2 slices, false-inside and false-outside rates — and
//! writes grid | other | disagreement slice pictures. Without `--value` it only draws the
//! grid's slices.

use std::path::{Path, PathBuf};

use gaitreach::eval::{Grid, GridSpec};
use gaitreach::reach::grid::{
    CompareOptions, Comparison, Confusion, GridFile, GridHeader, GridValue, compare as score,
    comparison_picture,
};
use gaitreach::reach::{ValueFunction, ValueQuery};
use serde_json::json;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The reference grid file.
    #[arg(long)]
    grid: PathBuf,
    /// The value function to score: a grid file or a learned value.json (default: the
    /// embedded asset; `none` only draws the grid's slices).
    #[arg(long)]
    value: Option<PathBuf>,
    /// Time at which both are read (default: the grid's horizon).
    #[arg(long)]
    time: Option<f64>,
    /// Score every k-th grid node per axis.
    #[arg(long, default_value_t = 1)]
    stride: usize,
    /// q1–q2 slice at "dq1,dq2" or "gait"; repeatable. Default: "gait" and "0,0".
    #[arg(long, allow_hyphen_values = true)]
    slice: Vec<String>,
    /// Folder for the pictures and compare.json (default: beside the grid file).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Gait library file for the "gait" slice (default: the walker's).
    #[arg(long)]
    gaits: Option<PathBuf>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
}

/// Loads the value function to score. Grid files are recognised by their magic bytes.
/// Anything else is read as a learned value asset (`value.json`, `value.bin` beside it).
/// A value asset is read with the gait library `lib` (its walker's) as target.
pub fn load_value(
    path: &Path,
    lib: &gaitreach::gait::Library,
) -> anyhow::Result<Box<dyn ValueFunction + Send + Sync>> {
    let bytes = std::fs::read(path)
        .map_err(|e| super::usage(format!("cannot read {}: {e}", path.display())))?;
    if bytes.starts_with(gaitreach::reach::grid::MAGIC) {
        let file = GridFile::from_bytes(&bytes)
            .map_err(|e| super::usage(format!("{}: {e}", path.display())))?;
        return Ok(Box::new(GridValue::new(file)?));
    }
    let lv = gaitreach::reach::learned::LearnedValue::from_path_with_library(path, lib.clone())
        .map_err(|e| {
            super::usage(format!(
                "{}: neither a grid file nor a value asset: {e}",
                path.display()
            ))
        })?;
    Ok(Box::new(lv))
}

fn confusion_json(c: &Confusion) -> serde_json::Value {
    json!({
        "iou": c.iou(),
        "false_inside_rate": c.false_inside_rate(),
        "false_outside_rate": c.false_outside_rate(),
        "both": c.both,
        "grid_only": c.grid_only,
        "other_only": c.other_only,
        "neither": c.neither,
    })
}

fn print_line(name: &str, c: &Confusion) {
    println!(
        "{name:>16}: IoU {:.4}  false-inside {:.4}  false-outside {:.4}  (grid {}, other {}, both {}, of {})",
        c.iou(),
        c.false_inside_rate(),
        c.false_outside_rate(),
        c.both + c.grid_only,
        c.both + c.other_only,
        c.both,
        c.total()
    );
}

/// The comparison as JSON.
pub fn comparison_json(c: &Comparison) -> serde_json::Value {
    json!({
        "t": c.t,
        "beta": c.beta,
        "stride": c.stride,
        "whole": confusion_json(&c.whole),
        "slices": c.slices.iter().map(|s| json!({
            "label": s.label,
            "dq1": s.velocity[0],
            "dq2": s.velocity[1],
            "raster": [s.width, s.height],
            "scores": confusion_json(&s.confusion),
        })).collect::<Vec<_>>(),
    })
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let setup = Setup::load(&a)?;
    print_grid(&a, &setup.header);
    let Some(other) = load_other(&a, &setup)? else {
        return Ok(());
    };
    let h = &setup.header;
    let (b0, b1) = other.beta_range();
    if !(h.beta >= b0 - 1e-12 && h.beta <= b1 + 1e-12) {
        return Err(super::usage(format!(
            "the value function covers β in [{b0}, {b1}], the grid is for β {}",
            h.beta
        )));
    }
    let opts = CompareOptions {
        t: setup.t,
        stride: a.stride,
        slices: setup.slices.clone(),
        ..CompareOptions::default()
    };
    let c = score(&setup.grid, other.as_ref(), &opts);
    println!(
        "scored at t = {} s, every {} node(s) per axis",
        setup.t, c.stride
    );
    print_line("whole grid", &c.whole);
    let test_grid = score_test_grid(&setup, other.as_ref());
    print_line("test-grid states", &test_grid);
    write_slice_pictures(&setup, &c)?;
    write_json(&a, &setup, &c, &test_grid)
}

/// The grid, its header, the library, the slices, the output folder and the time read.
struct Setup {
    grid: GridValue,
    header: GridHeader,
    lib: gaitreach::gait::Library,
    slices: Vec<(String, [f64; 2])>,
    out_dir: PathBuf,
    t: f64,
}

impl Setup {
    /// Reads the grid and the library, resolves the slices, creates the output folder and
    /// checks `--time` and `--stride`.
    fn load(a: &Args) -> anyhow::Result<Self> {
        let file = GridFile::read(&a.grid)
            .map_err(|e| super::usage(format!("{}: {e}", a.grid.display())))?;
        let grid = GridValue::new(file)?;
        let header = grid.file.header.clone();
        let walker = a.walker.open()?;
        let lib = walker.library(a.gaits.as_ref())?;
        let gait_velocity = lib
            .gait(header.beta)
            .map(|g| [g.fixed_point[2], g.fixed_point[3]])
            .map_err(|e| super::usage(format!("gait of the grid's β {}: {e}", header.beta)))?;
        let slices = super::grid::slice_specs(&a.slice, gait_velocity)?;
        let out_dir = a
            .out_dir
            .clone()
            .unwrap_or_else(|| a.grid.parent().unwrap_or(Path::new(".")).to_path_buf());
        std::fs::create_dir_all(&out_dir)?;
        let t = a.time.unwrap_or(header.horizon);
        if !t.is_finite() || t < 0.0 {
            return Err(super::usage("--time must be finite and non-negative"));
        }
        if a.stride == 0 {
            return Err(super::usage("--stride must be at least 1"));
        }
        Ok(Self {
            grid,
            header,
            lib,
            slices,
            out_dir,
            t,
        })
    }
}

/// The grid file's one-line description.
fn print_grid(a: &Args, h: &GridHeader) {
    println!(
        "grid {} : shape {:?}, β {}, T {} s, remap {}, {} nodes inside at T",
        a.grid.display(),
        h.shape,
        h.beta,
        h.horizon,
        h.remap,
        h.nodes_inside.last().copied().unwrap_or(0)
    );
}

/// The value function to score (default: the embedded asset); with `--value none`, writes
/// the grid's slice pictures instead and returns `None`.
fn load_other(a: &Args, setup: &Setup) -> anyhow::Result<Option<Box<dyn ValueFunction>>> {
    match a.value.as_ref() {
        Some(p) if p.as_os_str() == "none" => {
            let stem_path = setup.out_dir.join(
                a.grid
                    .file_name()
                    .map_or_else(|| PathBuf::from("grid"), PathBuf::from),
            );
            for p in super::grid::write_slices(&setup.grid, setup.t, &stem_path, &setup.slices)? {
                println!("wrote {}", p.display());
            }
            Ok(None)
        }
        Some(p) => Ok(Some(load_value(p, &setup.lib)?)),
        None => Ok(Some(Box::new((*a.walker.open()?.value(None)?.0).clone()))),
    }
}

/// Membership of the paper's test-grid states (the states the evaluation starts from).
fn score_test_grid(setup: &Setup, other: &dyn ValueFunction) -> Confusion {
    let test = Grid::new(
        GridSpec::over(&setup.lib.test_domain()),
        &setup.lib.params(),
    );
    let queries: Vec<ValueQuery> = test
        .states
        .iter()
        .map(|x| ValueQuery {
            t: setup.t,
            x: *x,
            beta: setup.header.beta,
        })
        .collect();
    let mut test_grid = Confusion::default();
    for (g, o) in setup
        .grid
        .values(&queries)
        .iter()
        .zip(other.values(&queries))
    {
        test_grid.add(*g <= 0.0, o <= 0.0);
    }
    test_grid
}

/// Each slice's scores and its grid | other | disagreement picture.
fn write_slice_pictures(setup: &Setup, c: &Comparison) -> anyhow::Result<()> {
    for s in &c.slices {
        print_line(&format!("slice {}", s.label), &s.confusion);
        let path = setup.out_dir.join(format!("compare_{}.png", s.label));
        comparison_picture(s, setup.header.cap).write_png(&path)?;
        println!(
            "{:>16}  wrote {} (grid | other | disagreement)",
            "",
            path.display()
        );
    }
    Ok(())
}

/// compare.json: the comparison, the test-grid scores and where they came from.
fn write_json(
    a: &Args,
    setup: &Setup,
    c: &Comparison,
    test_grid: &Confusion,
) -> anyhow::Result<()> {
    let mut j = comparison_json(c);
    j["test_grid"] = confusion_json(test_grid);
    j["grid"] = json!(a.grid.display().to_string());
    j["value"] = json!(
        a.value
            .as_ref()
            .map_or("assets/value.json (embedded)".to_string(), |p| p
                .display()
                .to_string())
    );
    j["command"] = json!(super::command_line());
    let path = setup.out_dir.join("compare.json");
    std::fs::write(&path, serde_json::to_string_pretty(&j)?)?;
    println!("wrote {}", path.display());
    Ok(())
}
