//! `gaitreach brt-downsample`: keeps every k-th node per axis of a grid file (small copies
//! to commit), optionally only one saved time.

use std::path::PathBuf;

use gaitreach::reach::grid::GridFile;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Grid file to read.
    #[arg(long)]
    input: PathBuf,
    /// Output grid file.
    #[arg(long)]
    out: PathBuf,
    /// Stride per axis s_q1,s_q2,s_dq1,s_dq2 (choose strides dividing n - 1).
    #[arg(long, value_delimiter = ',', default_value = "2,4,4,4")]
    stride: Vec<usize>,
    /// Write sparse: keep exact values below this level, clamp the rest to it (with
    /// stride 1,1,1,1 this is a full-resolution, exact-BRT copy).
    #[arg(long)]
    sparse_below: Option<f32>,
    /// Keep only the value at the horizon.
    #[arg(long)]
    last_only: bool,
    /// Keep only the value at this saved time, which becomes the copy's horizon.
    #[arg(long, conflicts_with = "last_only")]
    time: Option<f64>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut file = GridFile::read(&a.input)
        .map_err(|e| super::usage(format!("{}: {e}", a.input.display())))?;
    if a.last_only && file.values.len() > 1 {
        let k = file.values.len() - 1;
        file.values = vec![file.values.swap_remove(k)];
        file.header.times = vec![file.header.times[k]];
        file.header.nodes_inside = vec![file.header.nodes_inside[k]];
    }
    if let Some(t) = a.time {
        let Some(k) = file.header.times.iter().position(|s| (s - t).abs() < 1e-9) else {
            return Err(super::usage(format!(
                "time {t} is not saved in {} (saved: {:?})",
                a.input.display(),
                file.header.times
            )));
        };
        file.values = vec![file.values.swap_remove(k)];
        file.header.times = vec![t];
        file.header.nodes_inside = vec![file.header.nodes_inside[k]];
        file.header.horizon = t;
    }
    let mut small = if a.stride.iter().all(|&s| s == 1) && a.stride.len() == file.header.shape.len()
    {
        file.clone()
    } else {
        file.downsample(&a.stride)
            .map_err(|e| super::usage(e.to_string()))?
    };
    if let Some(fill) = a.sparse_below {
        if !(fill.is_finite() && fill > 0.0) {
            return Err(super::usage("--sparse-below must be positive"));
        }
        small.sparsify(fill);
    }
    small.write(&a.out)?;
    println!(
        "wrote {}: shape {:?} (from {:?}), {} nodes inside at T",
        a.out.display(),
        small.header.shape,
        file.header.shape,
        small.header.nodes_inside.last().copied().unwrap_or(0)
    );
    Ok(())
}
