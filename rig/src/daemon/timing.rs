//! Cycle timing: a run-long latency histogram and the 100 ms window behind the RigTiming frame.
//! Both are allocated once at start; recording is O(1) and allocation-free.

/// Histogram with 100 ns bins up to 100 µs, 1 µs bins up to 10 ms, and one overflow bin.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u64]>,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

const FINE: u64 = 1000; // 100 ns bins below 100 µs
const COARSE: u64 = 9900; // 1 µs bins from 100 µs to 10 ms

impl Default for Histogram {
    fn default() -> Self {
        Self { bins: vec![0; (FINE + COARSE + 1) as usize].into_boxed_slice(), count: 0, max_ns: 0, sum_ns: 0 }
    }
}

impl Histogram {
    fn bin(ns: u64) -> usize {
        let b = if ns < 100_000 {
            ns / 100
        } else if ns < 10_000_000 {
            FINE + (ns - 100_000) / 1000
        } else {
            FINE + COARSE
        };
        b as usize
    }

    fn upper_ns(bin: usize) -> u64 {
        let b = bin as u64;
        if b < FINE {
            (b + 1) * 100
        } else if b < FINE + COARSE {
            100_000 + (b - FINE + 1) * 1000
        } else {
            u64::MAX
        }
    }

    /// Adds one sample.
    pub fn record(&mut self, ns: u64) {
        if let Some(c) = self.bins.get_mut(Self::bin(ns)) {
            *c += 1;
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest sample, ns.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// Mean, ns.
    pub fn mean_ns(&self) -> f64 {
        if self.count == 0 { 0.0 } else { self.sum_ns as f64 / self.count as f64 }
    }

    /// Upper edge of the bin holding quantile `q` (0..1), ns (the maximum for the overflow bin).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let target = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (k, c) in self.bins.iter().enumerate() {
            seen += c;
            if seen >= target {
                return Self::upper_ns(k).min(self.max_ns);
            }
        }
        self.max_ns
    }
}

/// The samples of one status window (at most `capacity`; later ones only update the maximum).
#[derive(Debug, Clone)]
pub struct Window {
    samples: Box<[u64]>,
    scratch: Box<[u64]>,
    n: usize,
    max_ns: u64,
}

impl Window {
    /// A window for up to `capacity` cycles.
    pub fn new(capacity: usize) -> Self {
        let c = capacity.max(1);
        Self { samples: vec![0; c].into_boxed_slice(), scratch: vec![0; c].into_boxed_slice(), n: 0, max_ns: 0 }
    }

    /// Adds a sample.
    pub fn record(&mut self, ns: u64) {
        if let Some(s) = self.samples.get_mut(self.n) {
            *s = ns;
            self.n += 1;
        }
        self.max_ns = self.max_ns.max(ns);
    }

    /// (p50, p99, max) of the window in ns, then starts a new window. Sorts in place of a
    /// preallocated copy: no allocation.
    pub fn take(&mut self) -> (u64, u64, u64) {
        let n = self.n;
        let out = if n == 0 {
            (0, 0, 0)
        } else {
            let s = &mut self.scratch[..n];
            s.copy_from_slice(&self.samples[..n]);
            s.sort_unstable();
            let at = |q: f64| s[(((q * n as f64).ceil() as usize).max(1) - 1).min(n - 1)];
            (at(0.5), at(0.99), self.max_ns)
        };
        self.n = 0;
        self.max_ns = 0;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_known_samples() {
        let mut h = Histogram::default();
        for k in 1..=1000u64 {
            h.record(k * 1000); // 1 µs … 1 ms
        }
        assert_eq!(h.count(), 1000);
        // Upper bin edges (1 µs bins above 100 µs): conservative by at most a bin.
        assert_eq!(h.quantile_ns(0.5), 501_000);
        assert_eq!(h.quantile_ns(0.99), 991_000);
        assert_eq!(h.max_ns(), 1_000_000);
        h.record(50_000_000);
        assert_eq!(h.quantile_ns(1.0), 50_000_000);

        let mut w = Window::new(100);
        for k in (1..=100u64).rev() {
            w.record(k);
        }
        assert_eq!(w.take(), (50, 99, 100));
        assert_eq!(w.take(), (0, 0, 0));
    }
}
