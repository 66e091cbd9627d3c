//! Deterministic uniform numbers: the codes' rounding draws (`response::rounding`) and the unit
//! tests' synthetic photos.

/// Uniform numbers in [0, 1) from a 64-bit LCG.
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    pub(crate) fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
