//! The BRT slice computation, kept off the frame path: `V(T, ·; β)` over a q1–q2 grid at
//! fixed velocities, cached by its inputs and refined coarse to fine a budget of queries
//! per frame (single-threaded, so the same code runs in the browser). Plus marching
//! squares for the level sets. No egui here.

use crate::reach::{ValueFunction, ValueQuery};

/// Default slice window: q1 and q2 ranges of the paper's evaluation grid (rad).
pub const SLICE_Q1: (f64, f64) = (-0.3, 0.3);
/// Default slice window's q2 range (rad).
pub const SLICE_Q2: (f64, f64) = (-1.0, 1.0);
/// Grid sizes of the refinement levels (cells per side).
pub const LEVELS: [usize; 4] = [12, 24, 48, 96];
/// Cells of one job handed to a helper ([`SliceCache::jobs_to_finish`]): an eighth of the
/// finest level.
pub const JOB_CELLS: usize = 1152;
/// Default queries per frame.
pub const DEFAULT_BUDGET: usize = 1536;

/// What a slice is of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliceSpec {
    /// Gait β of the value queries (rad).
    pub beta: f64,
    /// `(dq1, dq2)` held fixed over the slice (rad/s).
    pub velocities: [f64; 2],
    /// Time argument `T` (s).
    pub t: f64,
    /// `(min, max)` of q1 over the slice (rad).
    pub q1: (f64, f64),
    /// `(min, max)` of q2 over the slice (rad).
    pub q2: (f64, f64),
    /// Calibrated level `δ(β)` drawn as a second contour.
    pub delta: f64,
    /// Identifies the value model (changes when it is replaced).
    pub model_generation: u64,
}

impl SliceSpec {
    /// Whether `other` is this slice at other velocities only (a walking robot's
    /// "current velocities" slice).
    pub fn differs_only_in_velocities(&self, other: &SliceSpec) -> bool {
        let (mut a, mut b) = (self.key(), other.key());
        a[1..3].fill(0);
        b[1..3].fill(0);
        a == b
    }

    /// Cache key: the inputs rounded so that a walking robot's velocities do not restart
    /// the computation every frame (0.05 rad/s, 1e-4 rad in β).
    fn key(&self) -> [i64; 8] {
        let r = |v: f64, s: f64| (v / s).round() as i64;
        [
            r(self.beta, 1e-4),
            r(self.velocities[0], 0.05),
            r(self.velocities[1], 0.05),
            r(self.t, 1e-4),
            r(self.q1.0 + 3.0 * self.q1.1, 1e-4),
            r(self.q2.0 + 3.0 * self.q2.1, 1e-4),
            r(self.delta, 1e-4),
            self.model_generation as i64,
        ]
    }
}

/// A finished grid: `values[j * n + i]` at `q1 = q1.0 + (i + 0.5) h1`, `q2 = q2.0 +
/// (j + 0.5) h2` (cell centres).
#[derive(Clone, Debug, PartialEq)]
pub struct SliceGrid {
    /// What the grid is a slice of.
    pub spec: SliceSpec,
    /// Cells per side.
    pub n: usize,
    /// Value at each cell centre, row-major (`j * n + i`).
    pub values: Vec<f64>,
    /// Refinement level (index into [`LEVELS`]).
    pub level: usize,
}

impl SliceGrid {
    /// Centre of cell `(i, j)` in `(q1, q2)`.
    pub fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        centre(&self.spec, self.n, i, j)
    }

    /// Maps fractional grid coordinates (cell centres at integers) to `(q1, q2)`.
    pub fn to_q(&self, gi: f64, gj: f64) -> [f64; 2] {
        let (a, b) = (self.spec.q1, self.spec.q2);
        let n = self.n as f64;
        [
            a.0 + (gi + 0.5) * (a.1 - a.0) / n,
            b.0 + (gj + 0.5) * (b.1 - b.0) / n,
        ]
    }

    /// Level-set segments in `(q1, q2)`.
    pub fn contour(&self, level: f64) -> Vec<[[f64; 2]; 2]> {
        marching_squares(&self.values, self.n, self.n, level)
            .into_iter()
            .map(|[p, q]| [self.to_q(p[0], p[1]), self.to_q(q[0], q[1])])
            .collect()
    }

    /// The level-`level` contour as polylines in `(q1, q2)`: the marching-squares segments
    /// joined where they meet (a closed curve ends at its first point).
    pub fn contour_lines(&self, level: f64) -> Vec<Vec<[f64; 2]>> {
        chain_segments(&marching_squares(&self.values, self.n, self.n, level))
            .into_iter()
            .map(|line| line.into_iter().map(|p| self.to_q(p[0], p[1])).collect())
            .collect()
    }

    /// Finite minimum and maximum of the values.
    pub fn range(&self) -> Option<(f64, f64)> {
        let mut it = self.values.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }
}

fn centre(spec: &SliceSpec, n: usize, i: usize, j: usize) -> [f64; 2] {
    let (a, b) = (spec.q1, spec.q2);
    let nf = n as f64;
    [
        a.0 + (i as f64 + 0.5) * (a.1 - a.0) / nf,
        b.0 + (j as f64 + 0.5) * (b.1 - b.0) / nf,
    ]
}

/// A run of consecutive cells of one level of one slice: what [`SliceCache::next_job`]
/// hands out and [`SliceCache::accept`] takes back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliceJob {
    key: [i64; 8],
    level: usize,
    /// What the job's cells are a slice of.
    pub spec: SliceSpec,
    /// Cells per side of the level.
    pub n: usize,
    /// First cell (`j * n + i`) and the number of cells.
    pub start: usize,
    /// Number of cells in the job.
    pub count: usize,
}

impl SliceJob {
    /// The value queries of the job's cells, in order (the cell centres at the spec's
    /// velocities, β and time).
    pub fn queries(&self) -> Vec<ValueQuery> {
        slice_queries(&self.spec, self.n, self.start, self.count)
    }
}

/// The value queries of cells `start..start + count` of an `n × n` grid of `spec`.
pub fn slice_queries(spec: &SliceSpec, n: usize, start: usize, count: usize) -> Vec<ValueQuery> {
    (start..start + count)
        .map(|k| {
            let q = centre(spec, n, k % n, k / n);
            ValueQuery {
                t: spec.t,
                x: [q[0], q[1], spec.velocities[0], spec.velocities[1]],
                beta: spec.beta,
            }
        })
        .collect()
}

/// The progressive computation and its cache.
#[derive(Clone, Debug, Default)]
pub struct SliceCache {
    key: Option<[i64; 8]>,
    spec: Option<SliceSpec>,
    level: usize,
    /// The level the current computation started at (0, or the finest when it refreshes a
    /// finished grid for new velocities).
    first_level: usize,
    filled: Vec<f64>,
    shown: Option<SliceGrid>,
    finished: bool,
    /// A velocities-only request that waits for the computation in progress to finish.
    waiting: Option<SliceSpec>,
    /// Queries evaluated since the current spec was requested.
    pub queries_done: usize,
    /// Queries evaluated in all (never reset).
    pub queries_total: usize,
    /// Computations restarted before they finished (a walking robot should cause none).
    pub abandoned: usize,
}

impl SliceCache {
    /// Asks for a slice. Same inputs (after rounding): nothing changes. New inputs: the
    /// computation restarts at the coarsest level, and the last grid stays shown until the
    /// new coarse one is ready. New velocities only (the robot walks while the slice is
    /// at its current velocities): the computation in progress finishes first, then the
    /// newest velocities are computed at the finest level while the finished grid stays
    /// shown, so the slice keeps its resolution and refreshes instead of restarting.
    pub fn request(&mut self, spec: SliceSpec) {
        let key = spec.key();
        if self.key == Some(key) {
            self.waiting = None;
            return;
        }
        let velocities_only = self
            .spec
            .is_some_and(|s| s.differs_only_in_velocities(&spec));
        if velocities_only && !self.finished {
            self.waiting = Some(spec);
            return;
        }
        let refresh = velocities_only
            && self.shown.as_ref().is_some_and(|g| {
                g.level + 1 == LEVELS.len() && g.spec.differs_only_in_velocities(&spec)
            });
        if !self.finished && self.spec.is_some() {
            self.abandoned += 1;
        }
        self.key = Some(key);
        self.spec = Some(spec);
        self.level = if refresh { LEVELS.len() - 1 } else { 0 };
        self.first_level = self.level;
        self.filled.clear();
        self.finished = false;
        self.waiting = None;
        self.queries_done = 0;
    }

    /// Something is left to compute: the current inputs are not finished, or newer
    /// velocities wait for them.
    pub fn has_work(&self) -> bool {
        !self.finished || self.waiting.is_some()
    }

    /// Which grid is shown (its level and inputs): a helper that computed cells compares
    /// it before and after to know whether the panel needs repainting.
    pub fn shown_key(&self) -> Option<(usize, SliceSpec)> {
        self.shown.as_ref().map(|g| (g.level, g.spec))
    }

    /// The spec being computed (or last computed).
    pub fn spec(&self) -> Option<&SliceSpec> {
        self.spec.as_ref()
    }

    /// A velocities-only request is waiting for the computation in progress.
    pub fn has_waiting(&self) -> bool {
        self.waiting.is_some()
    }

    /// Forgets everything (e.g. the value model was removed).
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Evaluates up to `budget` queries. Returns whether anything was computed.
    pub fn refine(&mut self, vf: &dyn ValueFunction, budget: usize) -> bool {
        if self.spec.is_none() || self.finished || budget == 0 {
            return false;
        }
        let mut left = budget;
        while left > 0 {
            let Some(job) = self.next_job(left) else {
                break;
            };
            let mut v = vf.values(&job.queries());
            v.resize(job.count, f64::NAN);
            left -= job.count;
            self.accept(&job, &v);
        }
        true
    }

    /// The next `max` queries (at most) of the computation in progress, for someone else to
    /// evaluate (the web page's slice worker) and hand back with [`Self::accept`]; `None`
    /// when there is nothing to compute.
    pub fn next_job(&self, max: usize) -> Option<SliceJob> {
        let spec = self.spec?;
        if self.finished || max == 0 {
            return None;
        }
        let n = LEVELS[self.level];
        let start = self.filled.len();
        Some(SliceJob {
            key: self.key?,
            level: self.level,
            spec,
            n,
            start,
            count: max.min(n * n - start),
        })
    }

    /// Every job that finishes the computation in progress: the rest of the current level,
    /// then each finer level, in pieces of at most [`JOB_CELLS`] (empty when there is
    /// nothing to compute). A helper that takes them all at once computes ahead without
    /// waiting for each result to be taken, and each piece it hands back moves
    /// [`Self::progress`] on (the caption's live percentage).
    pub fn jobs_to_finish(&self) -> Vec<SliceJob> {
        let Some(first) = self.next_job(usize::MAX) else {
            return Vec::new();
        };
        let levels = LEVELS.iter().enumerate().skip(first.level);
        let mut out = Vec::new();
        for (level, &n) in levels {
            let from = if level == first.level { first.start } else { 0 };
            let mut start = from;
            while start < n * n {
                let count = JOB_CELLS.min(n * n - start);
                out.push(SliceJob {
                    level,
                    n,
                    start,
                    count,
                    ..first
                });
                start += count;
            }
        }
        out
    }

    /// The values of `job`'s queries, in order. Kept where the computation still is where
    /// the job started (same inputs and level), from the first cell not yet filled (a part
    /// the frame's own budget already filled is skipped); returns the count kept.
    pub fn accept(&mut self, job: &SliceJob, values: &[f64]) -> usize {
        let start = self.filled.len();
        if self.finished
            || self.key != Some(job.key)
            || self.level != job.level
            || !(job.start..job.start + values.len().min(job.count)).contains(&start)
        {
            return 0;
        }
        let Some(spec) = self.spec else {
            return 0;
        };
        let fresh = &values[start - job.start..values.len().min(job.count)];
        let total = job.n * job.n;
        self.filled.extend_from_slice(fresh);
        self.queries_done += fresh.len();
        self.queries_total += fresh.len();
        if self.filled.len() == total {
            self.shown = Some(SliceGrid {
                spec,
                n: job.n,
                values: std::mem::take(&mut self.filled),
                level: self.level,
            });
            if self.level + 1 < LEVELS.len() {
                self.level += 1;
            } else {
                self.finished = true;
                // The newest velocities waited for this one: they are next.
                if let Some(next) = self.waiting.take() {
                    self.request(next);
                }
            }
        }
        fresh.len()
    }

    /// The newest finished grid (possibly of older inputs while new ones refine).
    pub fn shown(&self) -> Option<&SliceGrid> {
        self.shown.as_ref()
    }

    /// The finest level is done for the current inputs.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Fraction of the whole refinement done for the current inputs.
    pub fn progress(&self) -> f64 {
        let levels = &LEVELS[self.first_level.min(LEVELS.len() - 1)..];
        let total: usize = levels.iter().map(|n| n * n).sum();
        if self.finished {
            return 1.0;
        }
        let done: usize = LEVELS[self.first_level..self.level.max(self.first_level)]
            .iter()
            .map(|n| n * n)
            .sum::<usize>()
            + self.filled.len();
        done as f64 / total as f64
    }

    /// The current computation refreshes a finished grid (new velocities, finest level).
    pub fn is_refreshing(&self) -> bool {
        !self.finished && self.first_level > 0
    }
}

/// Marching squares on a `nx × ny` grid (`values[j * nx + i]`): segments of the level set
/// `v = level` in fractional grid coordinates `(i, j)`. Non-finite corners skip the cell;
/// the ambiguous saddle cases are resolved by the cell-centre average.
pub fn marching_squares(values: &[f64], nx: usize, ny: usize, level: f64) -> Vec<[[f64; 2]; 2]> {
    let mut out = Vec::new();
    if nx < 2 || ny < 2 || values.len() < nx * ny {
        return out;
    }
    let at = |i: usize, j: usize| values[j * nx + i] - level;
    // Where the level crosses the edge from a (value va) to b (value vb).
    let lerp = |a: [f64; 2], b: [f64; 2], va: f64, vb: f64| {
        let w = if va != vb { va / (va - vb) } else { 0.5 };
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    };
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            // Corners counter-clockwise: (i,j), (i+1,j), (i+1,j+1), (i,j+1).
            let p = [
                [i as f64, j as f64],
                [i as f64 + 1.0, j as f64],
                [i as f64 + 1.0, j as f64 + 1.0],
                [i as f64, j as f64 + 1.0],
            ];
            let v = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            if !v.iter().all(|x| x.is_finite()) {
                continue;
            }
            let inside = |k: usize| v[k] <= 0.0;
            let case = (0..4).fold(0u8, |c, k| c | ((inside(k) as u8) << k));
            let e = |k: usize| {
                let k2 = (k + 1) % 4;
                lerp(p[k], p[k2], v[k], v[k2])
            };
            // Edge k joins corner k and corner k+1.
            let segs: &[(usize, usize)] = match case {
                0 | 15 => &[],
                1 | 14 => &[(3, 0)],
                2 | 13 => &[(0, 1)],
                3 | 12 => &[(3, 1)],
                4 | 11 => &[(1, 2)],
                6 | 9 => &[(0, 2)],
                7 | 8 => &[(2, 3)],
                5 | 10 => {
                    let centre_inside = (v.iter().sum::<f64>() / 4.0) <= 0.0;
                    // Corners 0 and 2 share a sign (case 5: inside).
                    if (case == 5) == centre_inside {
                        &[(0, 1), (2, 3)]
                    } else {
                        &[(3, 0), (1, 2)]
                    }
                }
                _ => &[],
            };
            for &(a, b) in segs {
                out.push([e(a), e(b)]);
            }
        }
    }
    out
}

/// Joins segments that share end points (to 1e-7 of a cell, in cell units) into polylines,
/// so a contour draws as a few paths instead of one shape per segment. Every segment
/// appears in exactly one polyline; where more than two segments meet (a saddle) a line
/// ends and another begins.
pub fn chain_segments(segs: &[[[f64; 2]; 2]]) -> Vec<Vec<[f64; 2]>> {
    use std::collections::HashMap;
    let key = |p: [f64; 2]| ((p[0] * 1e7).round() as i64, (p[1] * 1e7).round() as i64);
    let mut at: HashMap<(i64, i64), Vec<usize>> = HashMap::with_capacity(2 * segs.len());
    for (k, s) in segs.iter().enumerate() {
        for p in s {
            at.entry(key(*p)).or_default().push(k);
        }
    }
    let mut used = vec![false; segs.len()];
    // The unused segment other than `from` at point `p`, if any.
    let next = |p: [f64; 2], used: &[bool]| {
        at.get(&key(p))
            .and_then(|ks| ks.iter().copied().find(|&k| !used[k]))
    };
    let mut lines = Vec::new();
    for start in 0..segs.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let mut line = std::collections::VecDeque::from(vec![segs[start][0], segs[start][1]]);
        // Grow forwards from the end, then backwards from the start.
        for forward in [true, false] {
            loop {
                let end = if forward { line.back() } else { line.front() };
                let Some(&end) = end else { break };
                let Some(k) = next(end, &used) else { break };
                used[k] = true;
                let s = segs[k];
                let far = if key(s[0]) == key(end) { s[1] } else { s[0] };
                if forward {
                    line.push_back(far);
                } else {
                    line.push_front(far);
                }
            }
        }
        lines.push(line.into_iter().collect());
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chained_contours_keep_every_segment_and_close_loops() {
        // A disc: one closed contour.
        let n = 40;
        let values: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = ((k % n) as f64 - 19.5, (k / n) as f64 - 19.5);
                (i * i + j * j).sqrt() - 10.3
            })
            .collect();
        let segs = marching_squares(&values, n, n, 0.0);
        let lines = chain_segments(&segs);
        assert_eq!(lines.len(), 1, "one closed curve");
        let line = &lines[0];
        assert_eq!(line.len(), segs.len() + 1, "every segment once");
        let (a, b) = (line[0], line[line.len() - 1]);
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "closed"
        );
        // Two discs: two curves, all segments used.
        let values2: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = ((k % n) as f64, (k / n) as f64);
                let d1 = ((i - 10.0).powi(2) + (j - 10.0).powi(2)).sqrt() - 5.2;
                let d2 = ((i - 29.0).powi(2) + (j - 29.0).powi(2)).sqrt() - 6.1;
                d1.min(d2)
            })
            .collect();
        let segs2 = marching_squares(&values2, n, n, 0.0);
        let lines2 = chain_segments(&segs2);
        assert_eq!(lines2.len(), 2);
        let points: usize = lines2.iter().map(|l| l.len() - 1).sum();
        assert_eq!(points, segs2.len());
    }

    /// A value of the state alone: `V(t, x; β) = f(x)` at every time and gait.
    struct Field(fn(&[f64; 4]) -> f64);

    impl ValueFunction for Field {
        fn horizon(&self) -> f64 {
            0.5
        }
        fn beta_range(&self) -> (f64, f64) {
            (0.072, 0.145)
        }
        fn values(&self, queries: &[ValueQuery]) -> Vec<f64> {
            queries.iter().map(|q| (self.0)(&q.x)).collect()
        }
    }

    /// `V = q1 + q2` at every time and velocity.
    const PLANE: Field = Field(|x| x[0] + x[1]);

    fn spec(beta: f64, dq1: f64) -> SliceSpec {
        SliceSpec {
            beta,
            velocities: [dq1, 0.0],
            t: 0.5,
            q1: SLICE_Q1,
            q2: SLICE_Q2,
            delta: 0.0,
            model_generation: 1,
        }
    }

    #[test]
    fn new_velocities_wait_for_the_computation_then_refresh_at_full_resolution() {
        let total: usize = LEVELS.iter().map(|n| n * n).sum();
        let mut c = SliceCache::default();
        c.request(spec(0.1, -0.5));
        c.refine(&PLANE, 1000);
        // The robot moved: the computation in progress goes on.
        c.request(spec(0.1, -0.2));
        assert!(c.has_waiting());
        assert_eq!(c.spec().map(|s| s.velocities[0]), Some(-0.5));
        c.request(spec(0.1, 0.1));
        c.refine(&PLANE, total - 1000);
        // Finished, then the newest velocities start at the finest level; the 96×96 grid of
        // the old ones stays shown meanwhile.
        assert_eq!(c.spec().map(|s| s.velocities[0]), Some(0.1));
        assert!(c.is_refreshing() && !c.has_waiting());
        assert_eq!(
            c.shown().map(|g| (g.n, g.spec.velocities[0])),
            Some((96, -0.5))
        );
        c.refine(&PLANE, 96 * 96);
        assert!(c.is_finished());
        assert_eq!(
            c.shown().map(|g| (g.n, g.spec.velocities[0])),
            Some((96, 0.1))
        );
        assert_eq!(c.abandoned, 0);
        // Another gait is a new slice: it restarts at the coarsest level.
        c.request(spec(0.12, 0.1));
        c.refine(&PLANE, 100);
        c.request(spec(0.13, 0.1));
        assert_eq!(c.abandoned, 1);
        assert!(!c.is_refreshing());
        assert_eq!(c.progress(), 0.0);
    }

    /// `V = sin(3 q1) + q2² − 0.3` (values that differ from cell to cell).
    const BOWL: Field = Field(|x| (3.0 * x[0]).sin() + x[1] * x[1] - 0.3);

    #[test]
    fn jobs_computed_elsewhere_give_the_grid_the_cache_computes_itself() {
        let mut own = SliceCache::default();
        own.request(spec(0.1, -0.5));
        while !own.is_finished() {
            own.refine(&BOWL, 500);
        }
        // A helper takes every job at once while the frame refines a little meanwhile:
        // the overlap is skipped, the rest is kept, and the grid is the same.
        let mut c = SliceCache::default();
        c.request(spec(0.1, -0.5));
        let jobs = c.jobs_to_finish();
        assert!(jobs.iter().all(|j| j.count <= JOB_CELLS));
        assert_eq!(
            jobs.len(),
            LEVELS
                .iter()
                .map(|n| (n * n).div_ceil(JOB_CELLS))
                .sum::<usize>()
        );
        assert_eq!(
            jobs.iter().map(|j| j.count).sum::<usize>(),
            LEVELS.iter().map(|n| n * n).sum::<usize>()
        );
        c.refine(&BOWL, 100);
        let mut kept = 0;
        for job in &jobs {
            kept += c.accept(job, &BOWL.values(&job.queries()));
        }
        assert_eq!(kept + 100, LEVELS.iter().map(|n| n * n).sum::<usize>());
        assert!(c.is_finished());
        assert_eq!(c.shown(), own.shown());
        // A job of other inputs, or of a level already done, is not taken.
        c.request(spec(0.12, -0.5));
        let stale = jobs[1];
        assert_eq!(c.accept(&stale, &BOWL.values(&stale.queries())), 0);
        let fresh = c.jobs_to_finish();
        assert_eq!(
            c.accept(&fresh[1], &BOWL.values(&fresh[1].queries())),
            0,
            "level 1 before level 0"
        );
        assert_eq!(c.accept(&fresh[0], &BOWL.values(&fresh[0].queries())), 144);
        assert_eq!(
            c.accept(&fresh[0], &BOWL.values(&fresh[0].queries())),
            0,
            "level 0 is done"
        );
        // A short answer is taken as far as it goes.
        let part = &BOWL.values(&fresh[1].queries())[..100];
        assert_eq!(c.accept(&fresh[1], part), 100);
        assert_eq!(
            c.next_job(usize::MAX).map(|j| (j.start, j.count)),
            Some((100, 576 - 100))
        );
    }
}
