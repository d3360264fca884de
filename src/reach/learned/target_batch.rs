//! Batch evaluation of the exact target `l(x; β)` and `∇l` with the blended orbits cached
//! per `(bracket, length)`: the same samples, the same arithmetic and the same result as
//! [`TargetFamily`](crate::reach::TargetFamily), without re-blending a sample per access.
//! Far from the orbit the sorted-q1 bound prunes little, so the cost is a brute-force pass
//! over a few hundred cached samples, which is what makes it fast.

use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};

use crate::gait::{Library, LibraryError};
use crate::reach::TargetIndex;

/// Gaits whose [`TargetIndex`] a [`TargetCache`] keeps (the cache starts over beyond it).
const MAX_INDICES: usize = 256;

/// Structure-of-arrays orbit pair: blended sample `k` is `a[r][k] + w (b[r][k] - a[r][k])`.
#[derive(Debug)]
struct Blend {
    a: [Vec<f64>; 4],
    d: [Vec<f64>; 4],
}

/// Each thread's memo of the indices it used last ([`TargetCache::value`]) has
/// `2^MEMO_BITS` slots.
const MEMO_BITS: u32 = 6;
const MEMO_SLOTS: usize = 1 << MEMO_BITS;

/// A fresh [`TargetCache::id`] (never reused, so a memo entry cannot outlive its meaning;
/// a dropped cache's entries only hold their indices alive until evicted).
static NEXT_CACHE_ID: AtomicU64 = AtomicU64::new(0);

/// A memo entry: the cache's id, β's bits and that gait's index.
type MemoEntry = (u64, u64, Arc<TargetIndex>);

thread_local! {
    /// Per thread, direct-mapped by (cache, β): the index of a gait this thread asked for.
    /// A hit takes no lock and touches no shared counter: in the evaluation's threads the
    /// shared lock's and `Arc`'s counters otherwise moved between the cores at every `l`.
    static INDEX_MEMO: RefCell<[Option<MemoEntry>; MEMO_SLOTS]> =
        const { RefCell::new([const { None }; MEMO_SLOTS]) };
}

/// Cached target evaluator (thread-safe; the cache fills lazily).
#[derive(Debug)]
pub struct TargetCache {
    /// This cache's identity in the threads' index memos.
    id: u64,
    lib: Library,
    weights: [f64; 4],
    radius: f64,
    /// Whether every library orbit has strictly decreasing `q1` (enables the pruned walk).
    sorted: bool,
    cache: RwLock<HashMap<(usize, usize, usize), Arc<Blend>>>,
    /// Per gait (β's bits): the exact index over the same blended samples, for `l` alone.
    indices: RwLock<HashMap<u64, Arc<TargetIndex>>>,
}

impl Clone for TargetCache {
    fn clone(&self) -> Self {
        Self::new(self.lib.clone(), self.weights, self.radius)
    }
}

impl TargetCache {
    /// An empty cache of the targets of `lib` with weights `W` and tube radius `r`.
    pub fn new(lib: Library, weights: [f64; 4], radius: f64) -> Self {
        let sorted = lib.orbits_decrease_in_q1();
        Self {
            id: NEXT_CACHE_ID.fetch_add(1, Ordering::Relaxed),
            lib,
            weights,
            radius,
            sorted,
            cache: RwLock::new(HashMap::new()),
            indices: RwLock::new(HashMap::new()),
        }
    }

    /// The gait library the targets are built from.
    pub fn library(&self) -> &Library {
        &self.lib
    }

    fn blend(&self, i: usize, j: usize, n: usize) -> Arc<Blend> {
        if let Ok(c) = self.cache.read()
            && let Some(b) = c.get(&(i, j, n))
        {
            return b.clone();
        }
        let mut a: [Vec<f64>; 4] = Default::default();
        let mut d: [Vec<f64>; 4] = Default::default();
        for k in 0..n {
            // w = 0 and w = 1 give the two gaits' samples at the same phase.
            let pa = self.lib.orbit_sample(i, j, 0.0, n, k);
            let pb = self.lib.orbit_sample(i, j, 1.0, n, k);
            for r in 0..4 {
                a[r].push(pa[r]);
                d[r].push(pb[r] - pa[r]);
            }
        }
        let b = Arc::new(Blend { a, d });
        if let Ok(mut c) = self.cache.write() {
            c.insert((i, j, n), b.clone());
        }
        b
    }

    /// `l(x; β)`, `∇ₓl` (the gradient is zero exactly at a sample).
    pub fn value_grad(&self, x: &[f64; 4], beta: f64) -> Result<(f64, [f64; 4]), LibraryError> {
        let (i, j, w) = self.lib.bracket(beta)?;
        let n = self.lib.orbit_len(i, j, w);
        let bl = self.blend(i, j, n);
        let wt = &self.weights;
        let sample =
            |k: usize| -> [f64; 4] { std::array::from_fn(|r| bl.a[r][k] + w * bl.d[r][k]) };
        let dist2 = |s: &[f64; 4]| -> f64 { (0..4).map(|r| (wt[r] * (x[r] - s[r])).powi(2)).sum() };
        // q1 decreases along the orbit: start at the first sample with q1 <= x[0] and walk
        // outwards while the q1 gap alone cannot beat the best distance.
        let (mut lo, mut hi) = (0usize, n);
        if !self.sorted {
            let best = (0..n)
                .map(|k| (k, dist2(&sample(k))))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            return Ok(self.finish(x, best, &sample(best.0)));
        }
        while lo < hi {
            let mid = (lo + hi) / 2;
            if bl.a[0][mid] + w * bl.d[0][mid] > x[0] {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let start = lo.min(n - 1);
        let mut best = (start, dist2(&sample(start)));
        let w1 = wt[0];
        let mut k = start;
        while k > 0 {
            k -= 1;
            let q1 = bl.a[0][k] + w * bl.d[0][k];
            let gap = w1 * (q1 - x[0]);
            if gap > 0.0 && gap * gap >= best.1 {
                break;
            }
            let dd = dist2(&sample(k));
            if dd < best.1 {
                best = (k, dd);
            }
        }
        for k in start + 1..n {
            let q1 = bl.a[0][k] + w * bl.d[0][k];
            let gap = w1 * (x[0] - q1);
            if gap > 0.0 && gap * gap >= best.1 {
                break;
            }
            let dd = dist2(&sample(k));
            if dd < best.1 {
                best = (k, dd);
            }
        }
        Ok(self.finish(x, best, &sample(best.0)))
    }

    fn finish(&self, x: &[f64; 4], best: (usize, f64), s: &[f64; 4]) -> (f64, [f64; 4]) {
        let wt = &self.weights;
        let d = best.1.sqrt();
        let g = if d > 0.0 {
            std::array::from_fn(|r| wt[r] * wt[r] * (x[r] - s[r]) / d)
        } else {
            [0.0; 4]
        };
        (d - self.radius, g)
    }

    /// `l(x; β)` through the gait's [`TargetIndex`] (built on first use): the same samples
    /// and the exact minimum over them, without the gradient's walk, which prunes little
    /// far from the orbit. Equal to [`value_grad`](Self::value_grad)'s value up to the
    /// rounding of the weighting (tested to 1e-12).
    pub fn value(&self, x: &[f64; 4], beta: f64) -> Result<f64, LibraryError> {
        let key = beta.to_bits();
        let slot = memo_slot(key);
        let hit = INDEX_MEMO.with(|m| match &m.borrow()[slot] {
            Some((id, k, ix)) if *id == self.id && *k == key => Some(ix.value(x)),
            _ => None,
        });
        if let Some(v) = hit {
            return Ok(v);
        }
        let ix = self.index(beta)?;
        let v = ix.value(x);
        INDEX_MEMO.with(|m| m.borrow_mut()[slot] = Some((self.id, key, ix)));
        Ok(v)
    }

    /// The gait's index, from the shared map (built there on first use).
    fn index(&self, beta: f64) -> Result<Arc<TargetIndex>, LibraryError> {
        let key = beta.to_bits();
        if let Ok(c) = self.indices.read()
            && let Some(ix) = c.get(&key)
        {
            return Ok(ix.clone());
        }
        let (i, j, w) = self.lib.bracket(beta)?;
        let n = self.lib.orbit_len(i, j, w);
        let bl = self.blend(i, j, n);
        let orbit = (0..n).map(|k| std::array::from_fn(|r| bl.a[r][k] + w * bl.d[r][k]));
        let ix = Arc::new(TargetIndex::from_samples(orbit, self.weights, self.radius));
        if let Ok(mut c) = self.indices.write() {
            if c.len() >= MAX_INDICES {
                c.clear();
            }
            c.insert(key, ix.clone());
        }
        Ok(ix)
    }
}

/// The memo slot of β: the top `MEMO_BITS` bits of a multiplicative hash of its bits, so
/// always below `MEMO_SLOTS` (two caches asking for the same β share the slot, and the
/// entry's cache id tells them apart).
fn memo_slot(beta_bits: u64) -> usize {
    (beta_bits.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - MEMO_BITS)) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reach::{TARGET_RADIUS, TARGET_WEIGHTS};

    /// The threads' memo answers what the shared map's index answers, bit for bit, with
    /// two caches of different radii interleaved at the same β (one memo, two meanings),
    /// more gaits than memo slots (evictions and collisions) and a β out of range.
    #[test]
    fn memoised_target_values_are_the_shared_indices_values() {
        let lib = Library::embedded().expect("embedded library");
        let (lo, hi) = lib.range();
        let a = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
        let b = TargetCache::new(lib.clone(), TARGET_WEIGHTS, 2.0 * TARGET_RADIUS);
        let betas: Vec<f64> = (0..150)
            .map(|k| lo + (hi - lo) * k as f64 / 149.0)
            .collect();
        let mut differ = 0;
        for round in 0..3 {
            for (k, &beta) in betas.iter().enumerate() {
                let x = [
                    0.1 - 0.002 * k as f64,
                    -0.2 + 0.001 * round as f64,
                    -0.7 + 0.01 * k as f64,
                    0.4,
                ];
                for c in [&a, &b, &a] {
                    let want = c.index(beta).expect("in range").value(&x);
                    let got = c.value(&x, beta).expect("in range");
                    assert_eq!(got.to_bits(), want.to_bits(), "β = {beta}, x = {x:?}");
                }
                let (va, vb) = (a.value(&x, beta).ok(), b.value(&x, beta).ok());
                differ += usize::from(va != vb);
            }
        }
        assert!(
            differ > 400,
            "the two caches answered alike ({differ} of 450 differ)"
        );
        assert!(a.value(&[0.0; 4], hi + 0.01).is_err());
    }
}
