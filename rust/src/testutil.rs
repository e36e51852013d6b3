//! Test helpers: a tiny seeded generator (SplitMix64), so the unit tests need no `rand` and
//! `cargo test` builds the dependencies with the same features as the Python extension.

/// SplitMix64 (Steele, Lea & Flood 2014): deterministic, seedable, uniform doubles.
pub struct TestRng(u64);

impl TestRng {
    pub fn seed_from_u64(seed: u64) -> Self {
        Self(seed)
    }

    /// A uniform double in [0, 1) (53 random bits); `T` is always f64 (rand-like call sites).
    pub fn uniform<T: From<f64>>(&mut self) -> T {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        T::from((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}
