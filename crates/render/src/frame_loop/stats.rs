//! Per-frame statistics in constant memory: a run of any length (`--frames` up to 2^64 - 1)
//! keeps the same few kilobytes, allocated before its first frame.

/// The counter that holds the value of rank `round((n - 1) q)` in sorted order (`n` > 0: the
/// sum of `counts`).
fn bin_of_rank(counts: &[u64], n: u64, q: f64) -> usize {
    let rank = ((n - 1) as f64 * q.clamp(0.0, 1.0)).round() as u64;
    let mut seen = 0u64;
    counts
        .iter()
        .position(|&c| {
            seen += c;
            seen > rank
        })
        .unwrap_or(counts.len() - 1)
}

/// Quantiles of positive values (frame times in ms) from a histogram of log-spaced bins, each
/// 1 % wide, from 1 µs to 10^7 ms: a quantile is exact to within half a bin (0.5 %); the
/// minimum and maximum are exact.
pub struct LogHistogram {
    counts: Box<[u64]>,
    n: u64,
    min: f64,
    max: f64,
}

const LOWEST: f64 = 1e-3;
const RATIO: f64 = 1.01;
const BINS: usize = 2316; // ln(1e10) / ln(1.01) = 2314.1, plus the bins below and above

impl Default for LogHistogram {
    fn default() -> Self {
        LogHistogram { counts: vec![0; BINS].into_boxed_slice(), n: 0, min: f64::INFINITY, max: f64::NEG_INFINITY }
    }
}

impl LogHistogram {
    fn bin(x: f64) -> usize {
        if x.is_nan() || x <= LOWEST {
            return 0; // NaN too: counted, never a panic
        }
        (((x / LOWEST).ln() / RATIO.ln()).floor() as usize + 1).min(BINS - 1)
    }

    pub fn push(&mut self, x: f64) {
        self.counts[Self::bin(x)] += 1;
        self.n += 1;
        if x.is_finite() {
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
    }

    pub fn count(&self) -> u64 {
        self.n
    }

    /// The value of rank `round((n - 1) q)` in sorted order (0 when empty): the bin's geometric
    /// centre, kept within the exact minimum and maximum.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        match bin_of_rank(&self.counts, self.n, q) {
            0 => self.min,
            b => (LOWEST * RATIO.powf(b as f64 - 0.5)).clamp(self.min, self.max),
        }
    }

    pub fn max(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.max
        }
    }
}

/// Exact quantiles of small counts (estimate latency in frames): one counter per value up to
/// 4094, larger values counted in the last (reported as the exact maximum).
pub struct SmallCounts {
    counts: Box<[u64]>,
    n: u64,
    max: u64,
}

const SMALL: usize = 4096;

impl Default for SmallCounts {
    fn default() -> Self {
        SmallCounts { counts: vec![0; SMALL].into_boxed_slice(), n: 0, max: 0 }
    }
}

impl SmallCounts {
    pub fn push(&mut self, v: u64) {
        self.counts[(v as usize).min(SMALL - 1)] += 1;
        self.n += 1;
        self.max = self.max.max(v);
    }

    /// The value of rank `round((n - 1) q)` in sorted order (0 when empty).
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        match bin_of_rank(&self.counts, self.n, q) {
            // The last counter holds every larger value: the maximum is its honest value.
            v if v == SMALL - 1 => self.max,
            v => v as u64,
        }
    }

    pub fn max(&self) -> u64 {
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact(v: &mut [f64], q: f64) -> f64 {
        v.sort_by(|a, b| a.total_cmp(b));
        v[(((v.len() - 1) as f64) * q).round() as usize]
    }

    #[test]
    fn quantiles_are_within_half_a_bin_of_the_exact_ones() {
        let mut h = LogHistogram::default();
        let mut v = vec![];
        let mut x = 12345u64;
        for _ in 0..20_000 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let ms = 5.0 + 95.0 * ((x >> 11) as f64 / (1u64 << 53) as f64).powi(3);
            h.push(ms);
            v.push(ms);
        }
        for q in [0.0, 0.5, 0.95, 0.99, 1.0] {
            let (got, want) = (h.quantile(q), exact(&mut v, q));
            assert!((got / want - 1.0).abs() <= 0.0051, "q {q}: {got} vs exact {want}");
        }
        assert_eq!(h.max(), exact(&mut v, 1.0));
        h.push(f64::NAN);
        h.push(1e300);
        assert_eq!(h.count(), 20_002);
        assert_eq!(LogHistogram::default().quantile(0.5), 0.0);
    }

    #[test]
    fn small_counts_are_exact() {
        let mut c = SmallCounts::default();
        for v in [3, 1, 4, 1, 5, 9, 2, 6, 10_000] {
            c.push(v);
        }
        assert_eq!(c.quantile(0.5), 4);
        assert_eq!(c.max(), 10_000);
        assert_eq!(c.quantile(1.0), 10_000);
        assert_eq!(c.quantile(0.0), 1);
    }
}
