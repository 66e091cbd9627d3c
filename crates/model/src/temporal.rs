//! A temporal filter for a stream of estimates (the real-time loop): one Kalman filter per term
//! and channel (La r, g, b, Ld r, g, b), weighted by each estimate's reported standard error,
//! with a constant-velocity process model (value and rate of change). Real light changes come in
//! two kinds: drift (the day cycle: the sun's colour changes by a percent a frame), which the
//! velocity follows without lag, and steps (a cloud, a light switched), which
//! an innovation gate detects: a measurement more than `gate` combined standard deviations from
//! the prediction resets that component to the measurement, so a step costs about one frame of
//! lag instead of the many a heavily smoothing filter would need.

/// One measurement: value and standard error per component (NaN or `None`: missing).
#[derive(Clone, Copy, Debug)]
pub struct Measurement {
    pub value: [f64; 6],
    pub stderr: [Option<f64>; 6],
}

#[derive(Clone, Copy, Debug)]
pub struct FilterSettings {
    /// Process noise: change of the rate of change per frame, relative to the value (how fast
    /// the drift itself may change).
    pub drift: f64,
    /// Floor of the measurement standard error, relative to the value: the reported stderr of a
    /// near-exact fit is tiny, but frame-to-frame jitter (shadow-map aliasing as the sun moves)
    /// is not in it.
    pub stderr_floor: f64,
    /// Innovation gate (in combined standard deviations) above which a component resets.
    pub gate: f64,
}

impl Default for FilterSettings {
    fn default() -> Self {
        FilterSettings { drift: 0.0004, stderr_floor: 0.01, gate: 4.0 }
    }
}

#[derive(Clone, Debug)]
pub struct TemporalFilter {
    s: FilterSettings,
    /// Per component: value, rate per frame.
    x: [[f64; 2]; 6],
    /// Per component: covariance [[xx, xv], [xv, vv]].
    p: [[f64; 3]; 6],
    started: [bool; 6],
    /// Resets by the gate (steps detected), per component.
    pub resets: [u64; 6],
}

impl TemporalFilter {
    pub fn new(s: FilterSettings) -> Self {
        TemporalFilter { s, x: [[0.0; 2]; 6], p: [[0.0; 3]; 6], started: [false; 6], resets: [0; 6] }
    }

    /// Takes one measurement; returns the filtered value (NaN where nothing was measured yet).
    pub fn update(&mut self, m: &Measurement) -> [f64; 6] {
        for k in 0..6 {
            let z = m.value[k];
            let [x, v] = self.x[k];
            let [pxx, pxv, pvv] = self.p[k];
            if !z.is_finite() {
                if self.started[k] {
                    self.x[k] = [x + v, v]; // missing: coast on the prediction
                }
                continue;
            }
            let scale = z.abs().max(1e-6);
            let r_sd = m.stderr[k].filter(|e| e.is_finite()).unwrap_or(0.0).max(self.s.stderr_floor * scale);
            let r = r_sd * r_sd;
            // A fresh start: the value from the measurement, the rate unknown (a tenth of the value per frame).
            let fresh = [r, 0.0, (0.1 * scale).powi(2)];
            if !self.started[k] {
                (self.x[k], self.p[k], self.started[k]) = ([z, 0.0], fresh, true);
                continue;
            }
            // Predict: x += v; P = F P F^T + Q (white change of rate, q per frame).
            let q = (self.s.drift * scale).powi(2);
            let (xp, vp) = (x + v, v);
            let (pxx, pxv, pvv) = (pxx + 2.0 * pxv + pvv + 0.25 * q, pxv + pvv + 0.5 * q, pvv + q);
            let innovation = z - xp;
            let sd = (pxx + r).sqrt();
            if innovation.abs() > self.s.gate * sd {
                // A step, not noise: start again from the measurement.
                (self.x[k], self.p[k]) = ([z, 0.0], fresh);
                self.resets[k] += 1;
                continue;
            }
            let s = pxx + r;
            let (kx, kv) = (pxx / s, pxv / s);
            self.x[k] = [xp + kx * innovation, vp + kv * innovation];
            self.p[k] = [(1.0 - kx) * pxx, (1.0 - kx) * pxv, pvv - kv * pxv];
        }
        std::array::from_fn(|k| if self.started[k] { self.x[k][0] } else { f64::NAN })
    }
}

/// Frame-to-frame jitter of a sequence: RMS of the second difference x[t-1] - 2 x[t] + x[t+1]
/// (a trend, even a fast one, contributes nothing to first order), relative to the mean |x|.
pub fn jitter(x: &[f64]) -> f64 {
    jitter_within(x, &[0..x.len()])
}

/// `jitter` pooled over the stretches `segments` of `x` (second differences never straddle two
/// stretches): the jitter between steps of a sequence that has some.
pub fn jitter_within(x: &[f64], segments: &[std::ops::Range<usize>]) -> f64 {
    let seg = |r: &std::ops::Range<usize>| x.get(r.start..r.end.min(x.len())).unwrap_or(&[]);
    let d: Vec<f64> = segments
        .iter()
        .flat_map(|r| seg(r).windows(3))
        .filter(|w| w.iter().all(|v| v.is_finite()))
        .map(|w| w[0] - 2.0 * w[1] + w[2])
        .collect();
    let values: Vec<f64> = segments.iter().flat_map(seg).copied().filter(|v| v.is_finite()).collect();
    if d.is_empty() {
        return f64::NAN;
    }
    let mean = values.iter().map(|v| v.abs()).sum::<f64>() / values.len() as f64;
    (d.iter().map(|d| d * d).sum::<f64>() / d.len() as f64).sqrt() / mean.max(1e-12)
}

/// Frames after a step at `at` (the first frame with the new value) until `x` stays within
/// `within` (relative) of `target` for the rest of the sequence; None if it never settles.
pub fn lag_after_step(x: &[f64], at: usize, target: f64, within: f64) -> Option<usize> {
    let ok = |v: f64| (v - target).abs() <= within * target.abs();
    (at..x.len()).find(|&t| x[t..].iter().all(|&v| ok(v))).map(|t| t - at)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic noise source (LCG + Box-Muller) so the test is repeatable.
    fn gaussian(seed: &mut u64) -> f64 {
        let mut u = || {
            *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }

    #[test]
    fn filter_halves_jitter_and_follows_a_step_within_five_frames() {
        // Ld red: a slow drift (day cycle), then a step from 1.0 to 0.6 (sun-colour settings 1 -> 3).
        let (n, at) = (120usize, 80usize);
        let truth: Vec<f64> = (0..n).map(|t| if t < at { 0.8 + 0.002 * t as f64 } else { 0.6 }).collect();
        let mut seed = 7u64;
        let sd = 0.02;
        let meas: Vec<f64> = truth.iter().map(|&v| v * (1.0 + sd * gaussian(&mut seed))).collect();
        let mut f = TemporalFilter::new(FilterSettings::default());
        let out: Vec<f64> = meas
            .iter()
            .map(|&z| {
                let m = Measurement { value: [z; 6], stderr: [Some(sd * z); 6] };
                f.update(&m)[0]
            })
            .collect();
        let (j_raw, j_f) = (jitter(&meas[..at]), jitter(&out[..at]));
        assert!(j_f * 2.0 <= j_raw, "jitter {j_raw:.4} -> {j_f:.4}");
        let lag = lag_after_step(&out, at, 0.6, 0.05).expect("settles");
        assert!(lag <= 5, "lag {lag} frames");
        assert!(f.resets[0] >= 1, "the step was detected");
        // Missing values coast on the prediction (the settled value, a near-zero rate).
        let before = f.update(&Measurement { value: [0.6; 6], stderr: [None; 6] })[0];
        let kept = f.update(&Measurement { value: [f64::NAN; 6], stderr: [None; 6] })[0];
        assert!((before - kept).abs() < 0.01 * before, "{before} -> {kept}");
    }
}
