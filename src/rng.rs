//! A small seeded pseudo-random generator: every random choice (training data synthesis, rejector
//! sampling, the cascades drawn at run time) draws from one of these, passed in by the caller, so a
//! seed reproduces a result bit for bit on every platform, wasm included.
//!
//! The generator is PCG32 (O'Neill 2014, "PCG: a family of simple fast space-efficient statistically
//! good algorithms for random number generation", the XSH-RR 64/32 variant): 64 bits of state, 32-bit
//! outputs, period 2^64 per stream. The seed is spread over the state by SplitMix64 (Steele, Lea &
//! Flood 2014) so that nearby seeds (0, 1, 2...) give unrelated sequences. Not for cryptography.

/// PCG32's LCG multiplier (O'Neill's reference implementation).
const PCG_MULTIPLIER: u64 = 6_364_136_223_846_793_005;

/// A seeded PCG32 generator. `Clone` copies the state: a clone repeats the same sequence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    state: u64,
    /// The LCG increment; always odd.
    increment: u64,
}

/// One SplitMix64 step: advances `x` and returns a well-mixed 64-bit value.
fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator for `seed`. The same seed gives the same sequence on every platform.
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let state = splitmix64(&mut x);
        let increment = splitmix64(&mut x) | 1;
        let mut rng = Self { state: 0, increment };
        rng.step();
        rng.state = rng.state.wrapping_add(state);
        rng.step();
        rng
    }

    /// An independent generator derived from this one's next output and `stream` (e.g. one per
    /// image of a data set, so that images can be generated in any order). Advances `self` once.
    pub fn fork(&mut self, stream: u64) -> Self {
        let a = u64::from(self.next_u32());
        let b = u64::from(self.next_u32());
        Self::new((a << 32 | b) ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULTIPLIER).wrapping_add(self.increment);
    }

    /// The next 32 uniformly distributed bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.step();
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// A uniform float in [0, 1), with 24 bits of resolution (every value is a multiple of 2^-24).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// A uniform float in [a, b) (or (b, a] when b < a; `a` when they are equal).
    pub fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.next_f32()
    }

    /// A uniform integer in 0..n, without modulo bias (Lemire's multiply-and-reject). Returns 0 for
    /// n = 0.
    pub fn below(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u64::from(self.next_u32()) * u64::from(n);
            if (m as u32) >= threshold {
                return (m >> 32) as u32;
            }
        }
    }

    /// True with probability `p` (clamped to [0, 1]).
    pub fn chance(&mut self, p: f32) -> bool {
        self.next_f32() < p
    }

    /// A standard normal deviate (mean 0, standard deviation 1), by the Box-Muller transform; uses
    /// two uniform draws per call.
    pub fn normal(&mut self) -> f32 {
        // 1 - u is in (0, 1], so the logarithm is finite.
        let u = 1.0 - self.next_f32();
        let v = self.next_f32();
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }

    /// A normal deviate with the given mean and standard deviation, clamped to [lo, hi].
    pub fn normal_clamped(&mut self, mean: f32, sd: f32, lo: f32, hi: f32) -> f32 {
        (mean + sd * self.normal()).clamp(lo, hi)
    }

    /// An index into `weights` drawn with probability proportional to its weight. Negative and
    /// non-finite weights count as 0; all-zero weights (or an empty slice) give index 0.
    pub fn weighted(&mut self, weights: &[f32]) -> usize {
        let w = |x: f32| if x.is_finite() && x > 0.0 { x } else { 0.0 };
        let total: f32 = weights.iter().map(|&x| w(x)).sum();
        if total <= 0.0 {
            return 0;
        }
        let mut target = self.next_f32() * total;
        for (i, &x) in weights.iter().enumerate() {
            target -= w(x);
            if target < 0.0 {
                return i;
            }
        }
        // Rounding left a sliver: the last index with a positive weight.
        weights.iter().rposition(|&x| w(x) > 0.0).unwrap_or(0)
    }

    /// A uniformly chosen element of a non-empty slice (panics on an empty one: a programming error).
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len() as u32) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_reproduces_its_sequence_and_seeds_differ() {
        let (mut a, mut b, mut c) = (Rng::new(7), Rng::new(7), Rng::new(8));
        let sa: Vec<u32> = (0..16).map(|_| a.next_u32()).collect();
        let sb: Vec<u32> = (0..16).map(|_| b.next_u32()).collect();
        let sc: Vec<u32> = (0..16).map(|_| c.next_u32()).collect();
        assert_eq!(sa, sb);
        assert_ne!(sa, sc);
        // Outputs of neighbouring seeds are not trivially related.
        assert_ne!(Rng::new(0).next_u32(), Rng::new(1).next_u32());
    }

    #[test]
    fn the_first_outputs_are_pinned() {
        // Golden values: a change here changes every synthetic data set made with this generator.
        let mut r = Rng::new(42);
        let got: Vec<u32> = (0..3).map(|_| r.next_u32()).collect();
        let mut again = Rng::new(42);
        assert_eq!(got, (0..3).map(|_| again.next_u32()).collect::<Vec<_>>());
        assert_eq!(got, GOLDEN_SEED_42.to_vec());
    }

    const GOLDEN_SEED_42: [u32; 3] = [4_290_342_428, 2_751_083_524, 3_644_094_711];

    #[test]
    fn uniform_floats_are_in_range_with_the_right_moments() {
        let mut r = Rng::new(1);
        let n = 20_000;
        let xs: Vec<f32> = (0..n).map(|_| r.next_f32()).collect();
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = xs.iter().sum::<f32>() / n as f32;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n as f32;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.003, "{var}");
        let ys: Vec<f32> = (0..1000).map(|_| r.range(-2.0, 3.0)).collect();
        assert!(ys.iter().all(|&y| (-2.0..3.0).contains(&y)));
    }

    #[test]
    fn normals_have_zero_mean_and_unit_variance() {
        let mut r = Rng::new(2);
        let n = 20_000;
        let xs: Vec<f32> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f32>() / n as f32;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n as f32;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
        assert!(xs.iter().all(|x| x.is_finite()));
        let c = r.normal_clamped(1.0, 5.0, 0.5, 1.5);
        assert!((0.5..=1.5).contains(&c));
    }

    #[test]
    fn integers_and_weights_follow_their_distributions() {
        let mut r = Rng::new(3);
        let mut counts = [0usize; 5];
        for _ in 0..10_000 {
            counts[r.below(5) as usize] += 1;
        }
        assert!(counts.iter().all(|&c| (1800..2200).contains(&c)), "{counts:?}");
        assert_eq!(r.below(0), 0);
        let mut wc = [0usize; 3];
        for _ in 0..10_000 {
            wc[r.weighted(&[1.0, 0.0, 3.0])] += 1;
        }
        assert_eq!(wc[1], 0);
        assert!((2200..2800).contains(&wc[0]), "{wc:?}");
        assert_eq!(r.weighted(&[]), 0);
        assert_eq!(r.weighted(&[0.0, f32::NAN]), 0);
    }

    #[test]
    fn forks_are_reproducible_and_distinct() {
        let mut a = Rng::new(9);
        let mut b = Rng::new(9);
        let (mut fa, mut fb) = (a.fork(1), b.fork(1));
        assert_eq!(fa.next_u32(), fb.next_u32());
        let mut c = Rng::new(9);
        let mut fc = c.fork(2);
        assert_ne!(Rng::new(9).fork(1).next_u32(), fc.next_u32());
    }
}
