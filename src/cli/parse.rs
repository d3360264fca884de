//! Parsers for the comma-separated numbers the CLI takes.

/// Parses `n` comma-separated finite numbers.
pub fn numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {} in '{s}'",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("'{p}' is not a number (in '{s}')"))?;
        if !v.is_finite() {
            return Err(format!("'{p}' is not finite"));
        }
        *o = v;
    }
    Ok(out)
}

/// Parses a push `t:dq1,dq2`.
pub fn push(s: &str) -> Result<crate_push::Push, String> {
    let (t, rest) = s
        .split_once(':')
        .ok_or_else(|| format!("push '{s}' must look like t:dq1,dq2 (e.g. 0.3:0.5,-1)"))?;
    let t: f64 = t
        .trim()
        .parse()
        .map_err(|_| format!("push time '{t}' is not a number"))?;
    if !(t.is_finite() && t >= 0.0) {
        return Err(format!("push time {t} must be finite and non-negative"));
    }
    let ddq = numbers::<2>(rest)?;
    Ok(crate_push::Push { t, ddq })
}

mod crate_push {
    pub use gaitreach::control::Push;
}
