//! The grid file: a compact, self-describing binary for value grids.
//!
//! Layout (all little-endian):
//!
//! | bytes            | content                                                       |
//! |------------------|---------------------------------------------------------------|
//! | 0..8             | magic `b"GAITGRID"`                                           |
//! | 8..12            | format version, u32 (= 1)                                     |
//! | 12..16           | header length `h` in bytes, u32 (≤ 1 MiB)                     |
//! | 16..16+h         | header, UTF-8 JSON ([`GridHeader`]), padded with spaces to a multiple of 4 |
//! | 16+h..           | `times.len()` blocks of `prod(shape)` f32 values, one block per saved time, nodes row-major (last axis fastest) |
//!
//! Sparse variant (header field `sparse` present, e.g. for small committed copies): block `k`
//! is `sparse.counts[k]` pairs `(u32 node index, f32 value)` with strictly increasing
//! indices; every node not listed has the value `sparse.fill`. [`GridFile::sparsify`] makes
//! one by clamping the values to `fill` (exact wherever `V < fill`, so the BRT is exact).
//!
//! Axes are `(q1, q2, dq1, dq2)` for the walker; node `i` of axis `d` is
//! `lo[d] + i (hi[d] - lo[d]) / (shape[d] - 1)`. The loader checks everything and returns a
//! [`GridFileError`]; it never panics on damaged input.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Magic bytes that open every grid file.
pub const MAGIC: &[u8; 8] = b"GAITGRID";
/// Grid file format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;
const MAX_HEADER: usize = 1 << 20;

/// Everything about how a grid was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridHeader {
    /// Axis names, e.g. `["q1", "q2", "dq1", "dq2"]`.
    pub axes: Vec<String>,
    /// Nodes per axis.
    pub shape: Vec<usize>,
    /// Lower end (first node) of each axis, in that axis's units (rad, rad/s).
    pub lo: Vec<f64>,
    /// Upper end (last node) of each axis, in that axis's units (rad, rad/s).
    pub hi: Vec<f64>,
    /// Gait β (rad).
    pub beta: f64,
    /// Horizon T (s).
    pub horizon: f64,
    /// DP step Δ (s).
    pub dt: f64,
    /// RK4 step inside a DP step (s).
    pub hold_s: f64,
    /// Control set (N m).
    pub controls: Vec<f64>,
    /// Control segments per DP step (the control may switch inside a step; absent: 1).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub segments: usize,
    /// Scheme name and a one-line description.
    pub scheme: String,
    /// Switching-surface handling (`characteristic-multilinear` or `off`).
    pub remap: String,
    /// Values were capped at this.
    pub cap: f64,
    /// Saved times, increasing; one value block each.
    pub times: Vec<f64>,
    /// Nodes with `V <= 0` at each saved time.
    pub nodes_inside: Vec<u64>,
    /// Command line that produced the grid.
    pub command: String,
    /// Git commit of the build that produced the grid.
    pub commit: String,
    /// Total wall time of the solve (s).
    pub wall_s: f64,
    /// Wall time spent computing the characteristics (s).
    pub setup_s: f64,
    /// Wall time spent in the DP steps (s).
    pub dp_s: f64,
    /// Peak resident memory of the solving process (MiB), when known.
    pub peak_rss_mib: Option<f64>,
    /// When this is a downsampled copy: the stride per axis and the original shape.
    #[serde(default)]
    pub downsampled: Option<Downsampled>,
    /// Sparse encoding of the value blocks (absent: dense).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sparse: Option<Sparse>,
    /// When the solve was restricted to a narrow band (absent: every node was solved).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band: Option<Band>,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

/// The sparse encoding: nodes with a value below `fill` are listed, the rest are `fill`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sparse {
    /// Value of every node not listed.
    pub fill: f32,
    /// Listed nodes per block (written by [`GridFile::to_bytes`]).
    pub counts: Vec<u64>,
}

/// A narrow-band solve: only the nodes where the target or a coarser grid's value at its
/// horizon is below `below` were solved; the others read `cap`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    /// The coarser grid file the band came from.
    pub from: String,
    /// Band threshold on the coarser grid's value.
    pub below: f64,
    /// Nodes solved.
    pub active_nodes: u64,
}

/// Provenance of a downsampled grid: which nodes of the original were kept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Downsampled {
    /// Every `stride[d]`-th node of axis `d` was kept.
    pub stride: Vec<usize>,
    /// Nodes per axis of the original grid.
    pub from_shape: Vec<usize>,
}

impl GridHeader {
    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.shape.iter().product()
    }

    fn validate(&self) -> Result<(), GridFileError> {
        let d = self.shape.len();
        let bad = |m: String| Err(GridFileError::Inconsistent(m));
        if d == 0 || d > 4 {
            return bad(format!("{d} axes (1 to 4 supported)"));
        }
        if self.lo.len() != d || self.hi.len() != d || self.axes.len() != d {
            return bad("axes, lo, hi and shape differ in length".into());
        }
        if self.shape.iter().any(|&n| n < 2) {
            return bad(format!(
                "shape {:?} has an axis with fewer than 2 nodes",
                self.shape
            ));
        }
        let nodes = self
            .shape
            .iter()
            .try_fold(1usize, |a, &n| a.checked_mul(n))
            .filter(|&n| n < u32::MAX as usize);
        if nodes.is_none() {
            return bad(format!("shape {:?} has too many nodes", self.shape));
        }
        for k in 0..d {
            if !(self.lo[k].is_finite() && self.hi[k].is_finite() && self.lo[k] < self.hi[k]) {
                return bad(format!("axis {k}: bounds [{}, {}]", self.lo[k], self.hi[k]));
            }
        }
        if self.times.is_empty() {
            return bad("no saved times".into());
        }
        if self.times.iter().any(|t| !t.is_finite()) || self.times.windows(2).any(|w| w[1] <= w[0])
        {
            return bad(format!(
                "times {:?} must be finite and increasing",
                self.times
            ));
        }
        if self.nodes_inside.len() != self.times.len() {
            return bad("nodes_inside and times differ in length".into());
        }
        if !(self.beta.is_finite() && self.horizon.is_finite() && self.cap.is_finite()) {
            return bad("beta, horizon and cap must be finite".into());
        }
        Ok(())
    }
}

/// A grid of values as read from or written to a file.
#[derive(Clone, Debug, PartialEq)]
pub struct GridFile {
    /// Shape, axes, provenance and encoding of the values.
    pub header: GridHeader,
    /// One block of `header.nodes()` values per saved time.
    pub values: Vec<Vec<f32>>,
}

/// Why a grid file was rejected.
#[derive(Debug, Error)]
pub enum GridFileError {
    /// Reading or writing the file failed.
    #[error("cannot read or write the grid file: {0}")]
    Io(#[from] std::io::Error),
    /// The first 8 bytes are not [`MAGIC`].
    #[error("not a gaitreach grid file (bad magic bytes)")]
    BadMagic,
    /// The format version is not [`FORMAT_VERSION`].
    #[error("grid file format version {0} is not supported (this build reads {FORMAT_VERSION})")]
    Version(u32),
    /// The file ends before the header or the value blocks it announces.
    #[error("grid file is truncated: {0}")]
    Truncated(String),
    /// The header is not valid JSON for a [`GridHeader`].
    #[error("grid file header is not valid JSON: {0}")]
    Header(String),
    /// Header and values disagree, or a field is out of range.
    #[error("grid file is inconsistent: {0}")]
    Inconsistent(String),
}

impl GridFile {
    /// Checks shapes and values.
    pub fn validate(&self) -> Result<(), GridFileError> {
        self.header.validate()?;
        if self.values.len() != self.header.times.len() {
            return Err(GridFileError::Inconsistent(format!(
                "{} value blocks for {} times",
                self.values.len(),
                self.header.times.len()
            )));
        }
        let n = self.header.nodes();
        for (k, block) in self.values.iter().enumerate() {
            if block.len() != n {
                return Err(GridFileError::Inconsistent(format!(
                    "block {k} has {} values, shape needs {n}",
                    block.len()
                )));
            }
            if let Some(i) = block.iter().position(|v| !v.is_finite()) {
                return Err(GridFileError::Inconsistent(format!(
                    "block {k}: value {i} is {}",
                    block[i]
                )));
            }
        }
        Ok(())
    }

    /// The bytes of the file.
    pub fn to_bytes(&self) -> Result<Vec<u8>, GridFileError> {
        self.validate()?;
        let mut head = self.header.clone();
        if let Some(sp) = head.sparse.as_mut() {
            sp.counts = self
                .values
                .iter()
                .map(|b| b.iter().filter(|&&v| v < sp.fill).count() as u64)
                .collect();
        }
        let mut header =
            serde_json::to_string(&head).map_err(|e| GridFileError::Header(e.to_string()))?;
        while header.len() % 4 != 0 {
            header.push(' ');
        }
        if header.len() > MAX_HEADER {
            return Err(GridFileError::Inconsistent("header over 1 MiB".into()));
        }
        let n: usize = self.values.iter().map(Vec::len).sum();
        let mut out = Vec::with_capacity(16 + header.len() + 4 * n);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for block in &self.values {
            match &head.sparse {
                None => {
                    for v in block {
                        out.extend_from_slice(&v.to_le_bytes());
                    }
                }
                Some(sp) => {
                    for (i, v) in block.iter().enumerate().filter(|(_, v)| **v < sp.fill) {
                        out.extend_from_slice(&(i as u32).to_le_bytes());
                        out.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
        }
        Ok(out)
    }

    /// Parses and validates file bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, GridFileError> {
        if bytes.len() < 16 {
            return Err(if bytes.len() >= 8 && &bytes[..8] != MAGIC {
                GridFileError::BadMagic
            } else {
                GridFileError::Truncated(format!("{} bytes, the preamble needs 16", bytes.len()))
            });
        }
        if &bytes[..8] != MAGIC {
            return Err(GridFileError::BadMagic);
        }
        let word =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let version = word(8);
        if version != FORMAT_VERSION {
            return Err(GridFileError::Version(version));
        }
        let h = word(12) as usize;
        if h > MAX_HEADER {
            return Err(GridFileError::Inconsistent(format!(
                "header length {h} over 1 MiB"
            )));
        }
        if bytes.len() < 16 + h {
            return Err(GridFileError::Truncated(format!(
                "header of {h} bytes, only {} present",
                bytes.len() - 16
            )));
        }
        let text = std::str::from_utf8(&bytes[16..16 + h])
            .map_err(|e| GridFileError::Header(format!("not UTF-8: {e}")))?;
        let header: GridHeader =
            serde_json::from_str(text).map_err(|e| GridFileError::Header(e.to_string()))?;
        header.validate()?;
        let n = header.nodes();
        let blocks = header.times.len();
        let data = &bytes[16 + h..];
        if let Some(sp) = &header.sparse {
            let values = Self::read_sparse(sp, n, blocks, data)?;
            let file = GridFile { header, values };
            file.validate()?;
            return Ok(file);
        }
        let need = n
            .checked_mul(blocks)
            .and_then(|v| v.checked_mul(4))
            .ok_or_else(|| GridFileError::Inconsistent("value count overflows".into()))?;
        if data.len() < need {
            return Err(GridFileError::Truncated(format!(
                "{} value bytes, the header needs {need}",
                data.len()
            )));
        }
        if data.len() > need {
            return Err(GridFileError::Inconsistent(format!(
                "{} trailing bytes after the values",
                data.len() - need
            )));
        }
        let values = data
            .chunks_exact(4 * n)
            .map(|block| {
                block
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect()
            })
            .collect();
        let file = GridFile { header, values };
        file.validate()?;
        Ok(file)
    }

    fn read_sparse(
        sp: &Sparse,
        n: usize,
        blocks: usize,
        data: &[u8],
    ) -> Result<Vec<Vec<f32>>, GridFileError> {
        if sp.counts.len() != blocks {
            return Err(GridFileError::Inconsistent(format!(
                "{} sparse counts for {blocks} blocks",
                sp.counts.len()
            )));
        }
        if !sp.fill.is_finite() {
            return Err(GridFileError::Inconsistent(
                "sparse fill is not finite".into(),
            ));
        }
        let total = sp
            .counts
            .iter()
            .try_fold(0u64, |a, &c| {
                a.checked_add(c)
                    .filter(|&t| c <= n as u64 && t <= u64::MAX / 8)
            })
            .ok_or_else(|| GridFileError::Inconsistent("sparse counts too large".into()))?;
        let need = total * 8;
        if (data.len() as u64) < need {
            return Err(GridFileError::Truncated(format!(
                "{} sparse bytes, the header needs {need}",
                data.len()
            )));
        }
        if data.len() as u64 > need {
            return Err(GridFileError::Inconsistent(format!(
                "{} trailing bytes after the values",
                data.len() as u64 - need
            )));
        }
        let mut values = Vec::with_capacity(blocks);
        let mut pairs = data.chunks_exact(8);
        for (k, &count) in sp.counts.iter().enumerate() {
            let mut block = vec![sp.fill; n];
            let mut last: Option<usize> = None;
            for _ in 0..count {
                let Some(p) = pairs.next() else {
                    return Err(GridFileError::Truncated("sparse pairs".into()));
                };
                let i = u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as usize;
                let v = f32::from_le_bytes([p[4], p[5], p[6], p[7]]);
                if i >= n || last.is_some_and(|l| i <= l) {
                    return Err(GridFileError::Inconsistent(format!(
                        "block {k}: sparse index {i} out of order or out of range"
                    )));
                }
                last = Some(i);
                block[i] = v;
            }
            values.push(block);
        }
        Ok(values)
    }

    /// Clamps the values to `fill` and marks the file sparse: nodes with `V < fill` keep
    /// their exact values (so the BRT is exact for `fill > 0`), the rest become `fill`.
    pub fn sparsify(&mut self, fill: f32) {
        for block in &mut self.values {
            for v in block.iter_mut() {
                *v = v.min(fill);
            }
        }
        self.header.sparse = Some(Sparse {
            fill,
            counts: Vec::new(),
        });
    }

    /// Reads and checks a grid file (dense or sparse).
    pub fn read(path: &Path) -> Result<Self, GridFileError> {
        Self::from_bytes(&std::fs::read(path)?)
    }

    /// Writes atomically (a temporary file renamed into place).
    pub fn write(&self, path: &Path) -> Result<(), GridFileError> {
        let bytes = self.to_bytes()?;
        let tmp = path.with_extension("tmp");
        {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
        }
        std::fs::rename(&tmp, path)?;
        Ok(())
    }

    /// Every `stride[d]`-th node per axis (the last node of an axis is kept only when the
    /// stride divides `shape - 1`; choose strides that do).
    pub fn downsample(&self, stride: &[usize]) -> Result<Self, GridFileError> {
        let h = &self.header;
        let d = h.shape.len();
        if stride.len() != d || stride.contains(&0) {
            return Err(GridFileError::Inconsistent(format!(
                "stride {stride:?} must have {d} positive entries"
            )));
        }
        let shape: Vec<usize> = (0..d).map(|k| (h.shape[k] - 1) / stride[k] + 1).collect();
        if shape.iter().any(|&n| n < 2) {
            return Err(GridFileError::Inconsistent(format!(
                "stride {stride:?} leaves fewer than 2 nodes on an axis"
            )));
        }
        let hi: Vec<f64> = (0..d)
            .map(|k| {
                let sp = (h.hi[k] - h.lo[k]) / (h.shape[k] - 1) as f64;
                h.lo[k] + ((shape[k] - 1) * stride[k]) as f64 * sp
            })
            .collect();
        let mut strides_src = vec![1usize; d];
        for k in (0..d.saturating_sub(1)).rev() {
            strides_src[k] = strides_src[k + 1] * h.shape[k + 1];
        }
        let n_new: usize = shape.iter().product();
        let values: Vec<Vec<f32>> = self
            .values
            .iter()
            .map(|block| {
                (0..n_new)
                    .map(|mut i| {
                        let mut src = 0;
                        for k in (0..d).rev() {
                            let m = i % shape[k];
                            i /= shape[k];
                            src += m * stride[k] * strides_src[k];
                        }
                        block[src]
                    })
                    .collect()
            })
            .collect();
        let mut header = h.clone();
        header.nodes_inside = values
            .iter()
            .map(|b: &Vec<f32>| b.iter().filter(|&&v| v <= 0.0).count() as u64)
            .collect();
        header.sparse = None;
        header.downsampled = Some(Downsampled {
            stride: stride.to_vec(),
            from_shape: h.shape.clone(),
        });
        header.shape = shape;
        header.hi = hi;
        let out = GridFile { header, values };
        out.validate()?;
        Ok(out)
    }
}
