//! The project's one seeded generator (SplitMix64, Steele–Lea–Flood 2014). Written out here
//! rather than taken from a crate so that samples stay byte-identical for a seed across
//! dependency updates. Two seedings and two index draws exist because two historical streams
//! are kept bit-for-bit: the ensemble's (mixed seed and stream, rejection sampling) and the
//! learner's (raw seed, multiply-shift); see [`SplitMix64::new`] and [`SplitMix64::unmixed`].

/// SplitMix64: 64 bits of state, passes BigCrush, more than enough for sampling designs.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator for `seed`; `stream` separates independent uses of the same seed.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut g = SplitMix64 { state: seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03) };
        g.next_u64();
        g
    }

    /// A generator whose state is `seed` itself, without stream mixing or warm-up: the
    /// learner's and the traversability trainer's streams.
    pub fn unmixed(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        #[expect(clippy::cast_precision_loss, reason = "53-bit values are exact in f64")]
        let v = (self.next_u64() >> 11) as f64;
        v * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `0..n` (`n > 0`; 0 when `n == 0`), by rejection so there is no modulo bias.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let v = self.next_u64();
            if v < zone {
                return v % n;
            }
        }
    }

    /// Shuffle in place (Fisher–Yates).
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            #[expect(clippy::cast_possible_truncation, reason = "below(i + 1) ≤ i fits usize")]
            let j = self.below(i as u64 + 1) as usize;
            v.swap(i, j);
        }
    }

    /// Uniform index in `0..n` by multiply-shift (Lemire), 0 for `n = 0`: one draw, a bias of
    /// at most n / 2^64. The learner's splits use it.
    pub fn index_below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// Fisher–Yates shuffle drawing with [`SplitMix64::index_below`] (the learner's stream).
    pub fn shuffle_by_index<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.index_below(i + 1);
            v.swap(i, j);
        }
    }
}
