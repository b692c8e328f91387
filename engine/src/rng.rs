//! Seeded pseudo-random numbers: the project's one generator module.
//!
//! Everything random in ldpm is reproducible from a seed, the same bits on every machine:
//! - [`SplitMix64`] is *the* generator for new code (test data, start vectors, random paths):
//!   Steele, Lea & Flood's SplitMix64 (state += 0x9E3779B97F4A7C15, then the [`mix64`]
//!   finaliser), full period 2⁶⁴, any seed valid.
//! - [`XorShift64Star`] (Marsaglia's xorshift with Vigna's `*` multiplier) is kept by name
//!   because existing streams depend on it: the LDPM mesh generator's Delaunay walk (the
//!   generated meshes, and so every history, depend on its stream) and the generic material
//!   checks' random walks.
//! - [`mix64`] is the SplitMix64 finaliser alone: a hash of one word, for deterministic values
//!   keyed by indices (no state).
//!
//! The mesh generator's particle placement uses ChaCha8 from `rand_chacha` (its stream is
//! part of every generated mesh).

/// The SplitMix64 increment (2⁶⁴ / golden ratio).
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 finaliser (variant 13 of Stafford's mixers): a bijection of u64 whose
/// output bits each depend on every input bit.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The top 53 bits of `x` as a uniform number in [0, 1).
#[inline]
pub fn unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// SplitMix64: the seeded generator for new code.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose state starts at `seed` (every seed, 0 included, is valid).
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }
    /// Next raw value.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }
    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }
    /// Uniform in [−1, 1).
    #[inline]
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

/// xorshift64* (Vigna 2016): kept by name for the streams that depend on it (see the module
/// documentation). Its state must not be 0; [`XorShift64Star::new`] replaces a 0 seed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct XorShift64Star {
    state: u64,
}

impl XorShift64Star {
    /// A generator from `seed`; 0 (a fixed point of xorshift) is replaced by 0x9E3779B97F4A7C15.
    pub fn new(seed: u64) -> Self {
        XorShift64Star {
            state: if seed == 0 { GOLDEN_GAMMA } else { seed },
        }
    }
    /// Next raw value.
    #[inline(always)]
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.state = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }
    /// Uniform in [−1, 1).
    #[inline]
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_stream() {
        // First outputs of the reference implementation (Vigna's splitmix64.c) from state 0.
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn xorshift64star_matches_its_recurrence() {
        // From seed 1, by the definition (x ^= x >> 12; x ^= x << 25; x ^= x >> 27; x · M)
        // evaluated independently.
        let mut r = XorShift64Star::new(1);
        assert_eq!(r.next_u64(), 0x47E4_CE4B_896C_DD1D);
        assert_eq!(r.next_u64(), 0xABCF_A6A8_E079_651D);
        assert_eq!(r.next_u64(), 0xB9D1_0D8F_EB73_1F57);
        // A zero seed is not the fixed point 0.
        assert_eq!(XorShift64Star::new(0), XorShift64Star::new(GOLDEN_GAMMA));
        assert_ne!(XorShift64Star::new(0).next_u64(), 0);
    }

    #[test]
    fn generators_are_reproducible_and_uniform() {
        let (mut a, mut b) = (SplitMix64::new(7), SplitMix64::new(7));
        let (mut c, mut d) = (XorShift64Star::new(7), XorShift64Star::new(7));
        let (mut mean_a, mut mean_c) = (0.0, 0.0);
        let n = 10_000;
        for _ in 0..n {
            let (x, y) = (a.uniform(), c.uniform());
            assert_eq!(x, b.uniform());
            assert_eq!(y, d.uniform());
            assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
            mean_a += x / n as f64;
            mean_c += y / n as f64;
        }
        assert!((mean_a - 0.5).abs() < 0.02, "{mean_a}");
        assert!((mean_c - 0.5).abs() < 0.02, "{mean_c}");
        let s = SplitMix64::new(3).symmetric();
        assert!((-1.0..1.0).contains(&s));
    }

    #[test]
    fn unit_f64_spans_zero_to_one() {
        assert_eq!(unit_f64(0), 0.0);
        assert_eq!(unit_f64(u64::MAX), 1.0 - f64::EPSILON / 2.0);
        assert_eq!(mix64(0), 0);
    }
}
