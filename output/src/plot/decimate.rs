//! The figures' data in bounded memory, however long the run: rows (time first, then any
//! columns) are pushed one at a time and reduced on the fly to at most [`BUCKETS`] buckets of
//! consecutive rows.
//!
//! A bucket holds `width` rows (a power of two; the last bucket may hold fewer). When the
//! buckets are full, neighbours are merged pairwise and `width` doubles, so a run of `N` rows
//! ends with between half the capacity and the capacity of buckets (the capacity is
//! [`BUCKETS`], fewer for wide rows), and memory does not depend on `N`. What each bucket
//! keeps, per column:
//!
//! - its minimum and its maximum over the finite values, and which came first, so that a line
//!   drawn through them (see [`Decimator::finish`]) keeps every peak;
//! - whether a value was NaN or infinite, so that a line still breaks there;
//! - the bucket's first row, untouched: paths and snapshots need values of one instant.
//!
//! While a run has at most [`BUCKETS`] rows, nothing is reduced and both series are the rows.
//! Rows wider than [`MAX_CELLS`] / [`BUCKETS`] values get fewer buckets, so that a large
//! swarm's figures take at most 64 MiB.

/// At most this many buckets. Each gives a line two points, so a line has at most twice this
/// many: about 1.5 points per pixel of the widest panel.
pub const BUCKETS: usize = 1024;

/// At most this many (bucket, column) cells of 32 bytes, 64 MiB: a swarm of more than 85 UAVs
/// gets fewer buckets (their panels are small multiples, narrower anyway), never below
/// [`MIN_BUCKETS`].
pub const MAX_CELLS: usize = 1 << 21;

/// The fewest buckets, whatever the width of a row.
pub const MIN_BUCKETS: usize = 256;

/// The extremes of one column over one bucket.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Extremes {
    /// NaN while the bucket has no finite value.
    lo: f64,
    hi: f64,
    /// The minimum came before the maximum (true when they are one value).
    lo_first: bool,
    /// A value was NaN or infinite.
    gap: bool,
}

impl Extremes {
    fn of(v: f64) -> Self {
        let mut e = Self {
            lo: f64::NAN,
            hi: f64::NAN,
            lo_first: true,
            gap: false,
        };
        e.add(v);
        e
    }

    fn is_empty(&self) -> bool {
        self.lo.is_nan()
    }

    /// Takes in the next value of the column.
    fn add(&mut self, v: f64) {
        if !v.is_finite() {
            self.gap = true;
        } else if self.is_empty() {
            (self.lo, self.hi, self.lo_first) = (v, v, true);
        } else if v < self.lo {
            // The newest value is the minimum: it comes after the maximum.
            (self.lo, self.lo_first) = (v, false);
        } else if v > self.hi {
            (self.hi, self.lo_first) = (v, true);
        }
    }

    /// The extremes of `a` followed by `b`.
    fn merge(a: Self, b: Self) -> Self {
        if a.is_empty() || b.is_empty() {
            let mut e = if a.is_empty() { b } else { a };
            e.gap = a.gap || b.gap;
            return e;
        }
        // Ties keep the earlier value, as `add` does.
        let lo_in_a = a.lo <= b.lo;
        let hi_in_a = a.hi >= b.hi;
        Self {
            lo: if lo_in_a { a.lo } else { b.lo },
            hi: if hi_in_a { a.hi } else { b.hi },
            lo_first: match (lo_in_a, hi_in_a) {
                (true, true) => a.lo_first,
                (false, false) => b.lo_first,
                (true, false) => true,
                (false, true) => false,
            },
            gap: a.gap || b.gap,
        }
    }

    /// The bucket's two points of a line, in time order; NaN where the line must break.
    fn points(&self) -> (f64, f64) {
        let (first, second) = if self.lo_first {
            (self.lo, self.hi)
        } else {
            (self.hi, self.lo)
        };
        // A NaN after the extremes breaks the line after them.
        (first, if self.gap { f64::NAN } else { second })
    }
}

/// The buckets of rows of `columns` values: even (they merge in pairs), in the cell budget.
fn capacity_for(columns: usize) -> usize {
    (MAX_CELLS / columns.max(1)).clamp(MIN_BUCKETS, BUCKETS) & !1
}

/// Reduces pushed rows to at most [`BUCKETS`] buckets; see the module documentation.
#[derive(Debug)]
pub struct Decimator {
    columns: usize,
    /// Buckets before a merge: even, at most [`BUCKETS`].
    capacity: usize,
    /// Rows per full bucket.
    width: u64,
    /// Rows pushed into the last bucket (0: it is full, or there is none).
    open: u64,
    /// Rows pushed in all.
    rows: u64,
    /// `extremes[b * columns + c]`: column `c` over bucket `b`.
    extremes: Vec<Extremes>,
    /// `first[b * columns + c]`: column `c` of bucket `b`'s first row.
    first: Vec<f64>,
    /// The last row pushed.
    last: Vec<f64>,
}

/// A series as columns: `columns[c][k]` is column `c` at point `k`; column 0 is time.
pub type Columns = Vec<Vec<f64>>;

impl Decimator {
    pub fn new(columns: usize) -> Self {
        let capacity = capacity_for(columns);
        Self {
            columns,
            capacity,
            width: 1,
            open: 0,
            rows: 0,
            extremes: Vec::with_capacity(capacity * columns),
            first: Vec::with_capacity(capacity * columns),
            last: vec![f64::NAN; columns],
        }
    }

    /// Rows pushed so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Buckets at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Rows per bucket now.
    pub fn width(&self) -> u64 {
        self.width
    }

    /// Takes in the next row. Its length must be the number of columns.
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.columns);
        if self.open == 0 {
            if self.buckets() == self.capacity {
                self.merge_pairs();
            }
            self.extremes.extend(row.iter().map(|&v| Extremes::of(v)));
            self.first.extend_from_slice(row);
        } else {
            let start = self.extremes.len() - self.columns;
            for (e, &v) in self.extremes[start..].iter_mut().zip(row) {
                e.add(v);
            }
        }
        self.last.copy_from_slice(row);
        self.rows += 1;
        self.open += 1;
        if self.open == self.width {
            self.open = 0;
        }
    }

    fn buckets(&self) -> usize {
        self.first.len() / self.columns.max(1)
    }

    /// Merges neighbouring buckets, doubling the width. Only called when every bucket is full.
    fn merge_pairs(&mut self) {
        let (c, half) = (self.columns, self.buckets() / 2);
        for j in 0..half {
            for k in 0..c {
                let (a, b) = (
                    self.extremes[2 * j * c + k],
                    self.extremes[(2 * j + 1) * c + k],
                );
                self.extremes[j * c + k] = Extremes::merge(a, b);
                self.first[j * c + k] = self.first[2 * j * c + k];
            }
        }
        self.extremes.truncate(half * c);
        self.first.truncate(half * c);
        self.width *= 2;
    }

    /// The two series for the figures, each as [`Columns`]:
    ///
    /// - `lines`, for values against time: each bucket's minimum and maximum in time order,
    ///   at the time of the bucket's first and last row (one point for a bucket of one row);
    /// - `rows`: the first row of every bucket and the last row pushed, for paths and snapshots.
    pub fn finish(&self) -> (Columns, Columns) {
        let c = self.columns;
        let buckets = self.buckets();
        let mut lines: Columns = vec![Vec::with_capacity(2 * buckets); c];
        let mut rows: Columns = vec![Vec::with_capacity(buckets + 1); c];
        for b in 0..buckets {
            let size = if b + 1 == buckets && self.open > 0 {
                self.open
            } else {
                self.width
            };
            let cell = &self.extremes[b * c..(b + 1) * c];
            for (k, e) in cell.iter().enumerate() {
                let (p, q) = e.points();
                lines[k].push(p);
                if size > 1 {
                    lines[k].push(q);
                }
                rows[k].push(self.first[b * c + k]);
            }
        }
        let last_is_first = buckets == 0 || self.open == 1 || (self.open == 0 && self.width == 1);
        if !last_is_first {
            for (k, col) in rows.iter_mut().enumerate() {
                col.push(self.last[k]);
            }
        }
        (lines, rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row `[t, a, b]`: `a` a chirp with spikes, `b` with a NaN now and then.
    fn row(k: usize) -> [f64; 3] {
        let t = k as f64 * 0.01;
        let spike = if k % 997 == 13 { 50.0 } else { 0.0 };
        let b = if k % 5003 == 7 {
            f64::NAN
        } else {
            (k % 17) as f64
        };
        [t, (t * t * 0.01).sin() + spike, b]
    }

    fn push_all(n: usize) -> Decimator {
        let mut d = Decimator::new(3);
        for k in 0..n {
            d.push(&row(k));
        }
        d
    }

    #[test]
    fn few_rows_are_kept_as_they_are() {
        for n in [1, 2, 500, BUCKETS] {
            let d = push_all(n);
            let (lines, rows) = d.finish();
            for c in 0..3 {
                let want: Vec<f64> = (0..n).map(|k| row(k)[c]).collect();
                for got in [&lines[c], &rows[c]] {
                    assert_eq!(got.len(), n);
                    for (g, w) in got.iter().zip(&want) {
                        assert!(g.to_bits() == w.to_bits(), "n = {n}, column {c}");
                    }
                }
            }
        }
    }

    /// The decimator's buckets equal the extremes computed over the final buckets directly,
    /// whatever merges led there.
    #[test]
    fn buckets_hold_the_extremes_of_their_rows() {
        for n in [BUCKETS + 1, 3 * BUCKETS + 5, 20_011, 100_000] {
            let d = push_all(n);
            let w = d.width() as usize;
            assert!(
                n.div_ceil(w) <= BUCKETS && n.div_ceil(w) > BUCKETS / 2,
                "n = {n}"
            );
            let (lines, rows) = d.finish();
            let mut k = 0; // index into lines
            for (b, start) in (0..n).step_by(w).enumerate() {
                let end = (start + w).min(n);
                assert_eq!(rows[0][b], row(start)[0]);
                for (c, line) in lines.iter().enumerate() {
                    let vals: Vec<f64> = (start..end).map(|r| row(r)[c]).collect();
                    let finite: Vec<(usize, f64)> = vals
                        .iter()
                        .copied()
                        .enumerate()
                        .filter(|(_, v)| v.is_finite())
                        .collect();
                    let lo = finite.iter().fold(f64::INFINITY, |m, &(_, v)| m.min(v));
                    let hi = finite.iter().fold(f64::NEG_INFINITY, |m, &(_, v)| m.max(v));
                    let at_lo = finite.iter().find(|&&(_, v)| v == lo).map(|p| p.0);
                    let at_hi = finite.iter().find(|&&(_, v)| v == hi).map(|p| p.0);
                    let gap = vals.iter().any(|v| !v.is_finite());
                    let first = if at_lo <= at_hi { lo } else { hi };
                    let second = if at_lo <= at_hi { hi } else { lo };
                    assert_eq!(line[k], first, "n = {n}, bucket {b}, column {c}");
                    if end - start == 1 {
                        continue;
                    }
                    let q = line[k + 1];
                    if gap {
                        assert!(q.is_nan(), "n = {n}, bucket {b}, column {c}");
                    } else {
                        assert_eq!(q, second, "n = {n}, bucket {b}, column {c}");
                    }
                }
                k += if end - start > 1 { 2 } else { 1 };
            }
            assert_eq!(k, lines[0].len());
            // The last row closes the paths.
            assert_eq!(*rows[1].last().unwrap(), row(n - 1)[1]);
        }
    }

    #[test]
    fn every_spike_survives() {
        let n = 250_000;
        let d = push_all(n);
        let w = d.width() as usize;
        let (lines, _) = d.finish();
        let mut spiked: Vec<usize> = (0..n).filter(|k| k % 997 == 13).map(|k| k / w).collect();
        spiked.dedup();
        let peaks = lines[1].iter().filter(|&&v| v > 40.0).count();
        assert_eq!(peaks, spiked.len());
        assert!(lines[1].len() <= 2 * BUCKETS);
    }

    #[test]
    fn memory_does_not_grow_with_the_rows() {
        let mut d = Decimator::new(3);
        for k in 0..2_000_000 {
            d.push(&row(k));
        }
        assert!(d.extremes.len() <= BUCKETS * 3 && d.first.len() <= BUCKETS * 3);
        assert!(d.extremes.capacity() <= BUCKETS * 3);
        // A row of 256 UAVs: fewer buckets, in the budget.
        assert_eq!(capacity_for(4 + 5 * 24), BUCKETS);
        assert_eq!(capacity_for(4 + 256 * 24), 340);
        assert!(capacity_for(4 + 256 * 24) * (4 + 256 * 24) <= MAX_CELLS);
        assert_eq!(capacity_for(10_000_000), MIN_BUCKETS);
    }
}
