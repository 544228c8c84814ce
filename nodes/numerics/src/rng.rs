//! Small, fixed random number generators, so a seed names the same world in every version.
//!
//! SplitMix64 (Steele, Lea and Flood, 2014) turns seeds into well-mixed states;
//! xoshiro256++ (Blackman and Vigna, 2019) draws. Both implement `rand_core`'s [`TryRng`] (so
//! [`rand_core::Rng`]) and [`SeedableRng`], and a test checks that every stream equals
//! `rand_xoshiro`'s, the maintained implementation with a value-stability promise. They are
//! written out here rather than taken from it because a checkpoint stores a generator's raw state
//! and continues it on resume: `rand_xoshiro` 0.8 exposes that state only through serde (its
//! `state()` is an open pull request, rust-random/rngs#110). `rand`'s `SmallRng` is no
//! alternative: it may change algorithm between releases.

use core::convert::Infallible;
use rand_core::{SeedableRng, TryRng};

/// SplitMix64: a 64-bit generator used to expand seeds.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator starting from `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.state)
    }
}

impl TryRng for SplitMix64 {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        // The reference's 32-bit output (dsiutils' SplitMix64 nextInt, as rand_xoshiro's): the
        // same step, David Stafford's "Mix4" finaliser, the high half.
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 33)).wrapping_mul(0x62A9_D9ED_7997_05F5);
        z = (z ^ (z >> 28)).wrapping_mul(0xCB24_D0A5_C88C_35B3);
        Ok((z >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(SplitMix64::next_u64(self))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        fill_le(dst, || SplitMix64::next_u64(self));
        Ok(())
    }
}

impl SeedableRng for SplitMix64 {
    type Seed = [u8; 8];

    fn from_seed(seed: [u8; 8]) -> Self {
        SplitMix64::new(u64::from_le_bytes(seed))
    }

    fn seed_from_u64(seed: u64) -> Self {
        SplitMix64::new(seed)
    }
}

/// Fills `dst` with little-endian 64-bit words, the last one cut short.
fn fill_le(dst: &mut [u8], mut next: impl FnMut() -> u64) {
    for chunk in dst.chunks_mut(8) {
        let bytes = next().to_le_bytes();
        chunk.copy_from_slice(&bytes[..chunk.len()]);
    }
}

/// SplitMix64's output function: a bijective mix of 64 bits.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256++: the generator every node uses for its own random choices.
#[derive(Debug, Clone)]
pub struct Xoshiro256PlusPlus {
    s: [u64; 4],
}

impl Xoshiro256PlusPlus {
    /// A generator with the given raw state (not all zero).
    pub fn from_state(s: [u64; 4]) -> Self {
        assert!(s != [0; 4], "xoshiro256++ state must not be all zero");
        Xoshiro256PlusPlus { s }
    }

    /// The raw state (for checkpoints: `from_state(g.state())` continues the same stream).
    pub fn state(&self) -> [u64; 4] {
        self.s
    }

    /// A generator whose state is four SplitMix64 outputs of `seed` (the authors' advice).
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        // SplitMix64 never yields four zeros in a row, so the state is valid.
        Xoshiro256PlusPlus {
            s: [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()],
        }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform float in [0, 1) with 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform float in [low, high).
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_f64()
    }

    /// A uniform integer in [0, n) without modulo bias (Lemire's method). `n` must be > 0.
    #[inline]
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "below(0) has no value");
        loop {
            let m = (self.next_u64() as u128) * (n as u128);
            let low = m as u64;
            if low >= n.wrapping_neg() % n {
                return (m >> 64) as u64;
            }
        }
    }
}

impl TryRng for Xoshiro256PlusPlus {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        // The high half: xoshiro's low bits are its weakest (the authors' advice).
        Ok((Xoshiro256PlusPlus::next_u64(self) >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(Xoshiro256PlusPlus::next_u64(self))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        fill_le(dst, || Xoshiro256PlusPlus::next_u64(self));
        Ok(())
    }
}

impl SeedableRng for Xoshiro256PlusPlus {
    type Seed = [u8; 32];

    /// The state as four little-endian words; all zeros (which xoshiro cannot leave) is taken as
    /// `seed_from_u64(0)`, as rand_xoshiro takes it.
    fn from_seed(seed: [u8; 32]) -> Self {
        if seed == [0; 32] {
            return Xoshiro256PlusPlus::seed_from_u64(0);
        }
        let word = |i: usize| {
            let mut w = [0; 8];
            w.copy_from_slice(&seed[8 * i..8 * i + 8]);
            u64::from_le_bytes(w)
        };
        Xoshiro256PlusPlus {
            s: [word(0), word(1), word(2), word(3)],
        }
    }

    fn seed_from_u64(seed: u64) -> Self {
        Xoshiro256PlusPlus::seed_from_u64(seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every seeded stream, and a stream continued from a raw state (as a resume continues it),
    /// equals rand_xoshiro's: a seed names the same world as in the maintained implementation.
    #[test]
    fn streams_equal_rand_xoshiros() {
        use rand_core::Rng;
        for seed in (0..200).chain([u64::MAX, 1 << 63, 0x9E37_79B9_7F4A_7C15]) {
            let mut ours = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut theirs = <rand_xoshiro::Xoshiro256PlusPlus as SeedableRng>::seed_from_u64(seed);
            for _ in 0..64 {
                assert_eq!(ours.next_u64(), theirs.next_u64(), "seed {seed}");
            }
            // After 64 draws: continue from the raw state, as a checkpoint does.
            let state = ours.state();
            let mut bytes = [0; 32];
            for (i, w) in state.iter().enumerate() {
                bytes[8 * i..8 * i + 8].copy_from_slice(&w.to_le_bytes());
            }
            let mut resumed = Xoshiro256PlusPlus::from_state(state);
            let mut seeded = <Xoshiro256PlusPlus as SeedableRng>::from_seed(bytes);
            let mut their_resumed = rand_xoshiro::Xoshiro256PlusPlus::from_seed(bytes);
            for _ in 0..16 {
                let t = theirs.next_u64();
                assert_eq!(resumed.next_u64(), t);
                assert_eq!(seeded.next_u64(), t);
                assert_eq!(their_resumed.next_u64(), t);
            }
            // fill_bytes and next_u32 as rand_xoshiro's.
            let mut a = Xoshiro256PlusPlus::from_state(state);
            let mut b = rand_xoshiro::Xoshiro256PlusPlus::from_seed(bytes);
            let (mut fa, mut fb) = ([0u8; 13], [0u8; 13]);
            Rng::fill_bytes(&mut a, &mut fa);
            Rng::fill_bytes(&mut b, &mut fb);
            assert_eq!(fa, fb, "fill_bytes, seed {seed}");
            assert_eq!(
                Rng::next_u32(&mut a),
                Rng::next_u32(&mut b),
                "u32, seed {seed}"
            );
            let mut sm = SplitMix64::new(seed);
            let mut their_sm = <rand_xoshiro::SplitMix64 as SeedableRng>::seed_from_u64(seed);
            for _ in 0..16 {
                assert_eq!(sm.next_u64(), their_sm.next_u64(), "splitmix seed {seed}");
            }
            assert_eq!(
                Rng::next_u32(&mut sm),
                Rng::next_u32(&mut their_sm),
                "splitmix u32"
            );
        }
    }

    #[test]
    fn splitmix64_reference_values() {
        // First outputs for seed 0, as published with the algorithm (and in Java's SplittableRandom).
        let mut sm = SplitMix64::new(0);
        assert_eq!(sm.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(sm.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn xoshiro_first_outputs_by_hand() {
        // State [1, 2, 3, 4]: out1 = rotl(1 + 4, 23) + 1. Then s = [7, 0, 262146, 6 << 45]
        // and out2 = rotl(7 + (6 << 45), 23) + 7 = (7 << 23) + (6 << 4) + 7.
        let mut x = Xoshiro256PlusPlus::from_state([1, 2, 3, 4]);
        assert_eq!(x.next_u64(), (5 << 23) + 1);
        assert_eq!(x.next_u64(), (7 << 23) + (6 << 4) + 7);
    }

    #[test]
    fn below_is_in_range_and_roughly_uniform() {
        let mut x = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut counts = [0u32; 3];
        for _ in 0..30_000 {
            counts[x.below(3) as usize] += 1;
        }
        // Each count is Binomial(30000, 1/3): sd about 82; allow 5 sd.
        for c in counts {
            assert!((c as i64 - 10_000).abs() < 410, "{counts:?}");
        }
    }
}
