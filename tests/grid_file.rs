//! The grid file: round trip, downsampling, and rejection of damaged bytes without panics.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::reach::grid::{GridFile, GridFileError, GridHeader, MAGIC};

fn header(shape: Vec<usize>, times: Vec<f64>) -> GridHeader {
    GridHeader {
        axes: ["q1", "q2", "dq1", "dq2"][..shape.len()]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        lo: vec![-1.0; shape.len()],
        hi: vec![1.0; shape.len()],
        nodes_inside: vec![0; times.len()],
        shape,
        beta: 0.13,
        horizon: *times.last().unwrap(),
        dt: 0.05,
        hold_s: 0.001,
        controls: vec![-4.0, 0.0, 4.0],
        segments: 1,
        scheme: "test".into(),
        remap: "off".into(),
        cap: 1.0,
        times,
        command: "test".into(),
        commit: "none".into(),
        wall_s: 0.0,
        setup_s: 0.0,
        dp_s: 0.0,
        peak_rss_mib: None,
        downsampled: None,
        sparse: None,
        band: None,
    }
}

fn sample() -> GridFile {
    let h = header(vec![3, 5, 4, 3], vec![0.25, 0.5]);
    let n = h.nodes();
    let values = (0..2)
        .map(|k| {
            (0..n)
                .map(|i| (i as f32 * 0.01 - 0.3) - k as f32 * 0.1)
                .collect()
        })
        .collect();
    GridFile { header: h, values }
}

#[test]
fn round_trip_is_exact() {
    let f = sample();
    let bytes = f.to_bytes().unwrap();
    assert_eq!(&bytes[..8], MAGIC);
    let g = GridFile::from_bytes(&bytes).unwrap();
    assert_eq!(f, g);
    let dir = std::env::temp_dir().join(format!("gaitreach-grid-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("a.grid");
    f.write(&path).unwrap();
    assert_eq!(GridFile::read(&path).unwrap(), f);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn downsampling_keeps_every_kth_node() {
    let f = sample();
    let d = f.downsample(&[2, 2, 3, 2]).unwrap();
    assert_eq!(d.header.shape, vec![2, 3, 2, 2]);
    assert_eq!(d.header.hi, vec![1.0, 1.0, 1.0, 1.0]);
    // Node (1, 2, 1, 1) of the copy is node (2, 4, 3, 2) of the original.
    let src = ((2 * 5 + 4) * 4 + 3) * 3 + 2;
    let dst = ((3 + 2) * 2 + 1) * 2 + 1; // ((1 * 3 + 2) * 2 + 1) * 2 + 1
    assert_eq!(d.values[1][dst], f.values[1][src]);
    assert!(f.downsample(&[5, 1, 1, 1]).is_err());
    assert!(f.downsample(&[1, 1]).is_err());
}

#[test]
fn damaged_bytes_are_rejected_with_errors_not_panics() {
    let bytes = sample().to_bytes().unwrap();
    // Every truncation.
    for len in 0..bytes.len() {
        assert!(
            GridFile::from_bytes(&bytes[..len]).is_err(),
            "truncated to {len}"
        );
    }
    // Trailing garbage.
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0, 0, 0, 0]);
    assert!(matches!(
        GridFile::from_bytes(&longer),
        Err(GridFileError::Inconsistent(_))
    ));
    // Magic and version.
    let mut b = bytes.clone();
    b[0] = b'X';
    assert!(matches!(
        GridFile::from_bytes(&b),
        Err(GridFileError::BadMagic)
    ));
    let mut b = bytes.clone();
    b[8] = 9;
    assert!(matches!(
        GridFile::from_bytes(&b),
        Err(GridFileError::Version(9))
    ));
    // A huge header length.
    let mut b = bytes.clone();
    b[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(GridFile::from_bytes(&b).is_err());
    // Every single-byte corruption: either an error or a file that still validates.
    for pos in 0..bytes.len() {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut b = bytes.clone();
            b[pos] ^= flip;
            if let Ok(f) = GridFile::from_bytes(&b) {
                f.validate().unwrap();
            }
        }
    }
    // A NaN value.
    let mut b = bytes.clone();
    let end = b.len();
    b[end - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(matches!(
        GridFile::from_bytes(&b),
        Err(GridFileError::Inconsistent(_))
    ));
    // Header that disagrees with the data: shape too big.
    let mut f = sample();
    f.header.shape = vec![3, 5, 4, 4];
    assert!(f.to_bytes().is_err());
}

#[test]
fn sparse_copies_round_trip_and_reject_damage() {
    let mut f = sample();
    f.sparsify(0.0);
    let bytes = f.to_bytes().unwrap();
    let g = GridFile::from_bytes(&bytes).unwrap();
    assert_eq!(f.values, g.values);
    let listed: u64 = g.header.sparse.as_ref().unwrap().counts.iter().sum();
    assert!(listed > 0 && (listed as usize) < 2 * g.header.nodes());
    assert!(g.values[0].iter().all(|&v| v <= 0.0));
    for len in 0..bytes.len() {
        assert!(
            GridFile::from_bytes(&bytes[..len]).is_err(),
            "truncated to {len}"
        );
    }
    for pos in 0..bytes.len() {
        let mut b = bytes.clone();
        b[pos] ^= 0x5a;
        if let Ok(f) = GridFile::from_bytes(&b) {
            f.validate().unwrap();
        }
    }
}
