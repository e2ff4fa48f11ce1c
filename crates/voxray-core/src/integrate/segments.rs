//! The sample pattern along a ray.

/// Segment `k` of a ray spans `[t0 + (j + k − 1)·Δs, t0 + (j + k)·Δs]` clipped to `[t0, t1]`,
/// with the jitter `j ∈ (0, 1]`: the first segment has length `j·Δs`, the middle ones `Δs`, the
/// last one whatever is left. Positions are computed from `k` directly (never accumulated), so
/// front-to-back and back-to-front visit identical segments.
#[derive(Debug, Clone, Copy)]
pub struct Segments {
    t0: f32,
    t1: f32,
    step: f32,
    jitter: f32,
    count: usize,
}

impl Segments {
    /// `jitter` in (0, 1]; 1 means no jitter (full first segment).
    pub fn new(t0: f32, t1: f32, step: f32, jitter: f32) -> Self {
        let len = (t1 - t0).max(0.0);
        let count = if len > 0.0 { ((len / step) - jitter + 1.0).ceil().max(1.0) as usize } else { 0 };
        Segments { t0, t1, step, jitter, count }
    }

    /// How many segments (some trailing ones may have zero length after rounding).
    #[inline]
    pub fn count(&self) -> usize {
        self.count
    }

    /// `(midpoint, length)` of segment `k`; the length is 0 for a segment rounding left empty.
    #[inline(always)]
    pub fn get(&self, k: usize) -> (f32, f32) {
        let kf = k as f32;
        let a = if k == 0 { self.t0 } else { self.t0 + (self.jitter + kf - 1.0) * self.step };
        let b = (self.t0 + (self.jitter + kf) * self.step).min(self.t1);
        let a = a.min(b);
        (0.5 * (a + b), b - a)
    }
}

impl Segments {
    /// The first segment after `k` whose midpoint lies beyond `t` (`count()` if none).
    pub fn first_after(&self, k: usize, t: f32) -> usize {
        let guess = ((t - self.t0) / self.step - self.jitter + 0.5).floor();
        let mut i =
            if guess.is_finite() && guess > k as f32 { (guess as usize).min(self.count) } else { k + 1 };
        while i > k + 1 && self.get(i - 1).0 > t {
            i -= 1;
        }
        while i < self.count && self.get(i).0 <= t {
            i += 1;
        }
        i.max(k + 1)
    }

    /// The last segment before `k` whose midpoint lies before `t`, or `None`.
    pub fn last_before(&self, k: usize, t: f32) -> Option<usize> {
        let guess = ((t - self.t0) / self.step - self.jitter + 0.5).floor();
        let mut i =
            if guess.is_finite() && guess >= 0.0 { (guess as usize).min(k.saturating_sub(1)) } else { 0 };
        while i + 1 < k && self.get(i + 1).0 < t {
            i += 1;
        }
        while i > 0 && self.get(i).0 >= t {
            i -= 1;
        }
        (i < k && self.get(i).0 < t).then_some(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_partition_the_span() {
        for &(t0, t1, step, j) in &[
            (0.0f32, 10.0f32, 1.0f32, 1.0f32),
            (0.0, 10.0, 0.37, 0.5),
            (3.0, 4.0, 1.7, 0.2),
            (1.0, 63.0, 0.1, 0.999),
            (0.0, 1e-3, 0.5, 0.01),
        ] {
            let s = Segments::new(t0, t1, step, j);
            let total: f64 = (0..s.count()).map(|k| s.get(k).1 as f64).sum();
            assert!((total - (t1 - t0) as f64).abs() < 1e-4, "{t0} {t1} {step} {j}: {total}");
            // consecutive segments touch and stay inside the span
            for k in 0..s.count() {
                let (m, l) = s.get(k);
                assert!(m - l / 2.0 >= t0 - 1e-5 && m + l / 2.0 <= t1 + 1e-5);
                assert!(l <= step * 1.0001);
            }
            assert!(s.get(s.count() - 1).1 > 0.0, "last segment is not empty");
        }
    }

    #[test]
    fn jumps_find_the_neighbouring_segments() {
        let s = Segments::new(1.0, 50.0, 0.7, 0.3);
        for (k, t) in [(0usize, 5.0f32), (3, 20.3), (10, 1.0), (0, 100.0), (60, 49.0)] {
            let f = s.first_after(k, t);
            assert!(f > k);
            assert!(f == s.count() || s.get(f).0 > t);
            assert!((k + 1..f).all(|i| s.get(i).0 <= t), "{k} {t} → {f}");
        }
        for (k, t) in [(50usize, 10.0f32), (20, 1.0), (30, 100.0), (5, 2.0)] {
            match s.last_before(k, t) {
                Some(b) => {
                    assert!(b < k && s.get(b).0 < t);
                    assert!((b + 1..k).all(|i| s.get(i).0 >= t));
                }
                None => assert!((0..k).all(|i| s.get(i).0 >= t)),
            }
        }
    }

    #[test]
    fn first_segment_is_jittered() {
        let s = Segments::new(0.0, 10.0, 1.0, 0.25);
        assert_eq!(s.get(0), (0.125, 0.25));
        assert_eq!(s.get(1), (0.75, 1.0));
        assert!(Segments::new(0.0, 0.0, 1.0, 0.5).count() == 0);
    }
}
