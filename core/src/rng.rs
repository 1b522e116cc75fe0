//! Standard normal samples from a caller-supplied `rand_core` generator.
//!
//! The Ziggurat method of Marsaglia & Tsang (2000, "The Ziggurat Method for Generating Random
//! Variables", `RNOR` with 128 strips): almost every sample costs one table look-up, one
//! comparison and one multiplication, which matters because one control step draws
//! `N·I·K·2` normals (160 000 for the paper's configuration). The tables are computed once, in
//! `f64` with `libm`, so they are bit-identical on every target.
//!
//! Each sample uses 32 random bits: the low 7 select the strip and the high 25 are the signed
//! abscissa (an `f32` carries 24 bits, so nothing is lost), so one 64-bit draw gives two
//! samples. (The original shares the low 7 bits between strip and value.)
//!
//! Also [`SplitMix64`], a tiny deterministic generator for fixed scenarios and fuzzing, and its
//! output function [`splitmix64_mix`], a bijective 64-bit mix for deriving seeds; and
//! [`Xoshiro128PlusPlus`], the generator for 32-bit MCUs (the firmware's and the C API's).

use core::convert::Infallible;

use rand_core::{Rng, TryRng};

/// The golden-ratio increment `⌊2⁶⁴/φ⌋` of SplitMix64.
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 output function (Steele, Lea & Flood 2014, "Fast Splittable Pseudorandom
/// Number Generators"; Vigna's constants, `splitmix64.c`): adds the golden-ratio increment, then
/// applies the variant-13 finalizer (two xor-shift-multiply rounds and a final xor-shift), all
/// wrapping. A bijection of `u64`, so distinct inputs give distinct outputs.
///
/// `splitmix64_mix(x)` is the first output of [`SplitMix64::new(x)`](SplitMix64::new).
pub const fn splitmix64_mix(z: u64) -> u64 {
    let mut z = z.wrapping_add(GOLDEN_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64 (Steele, Lea & Flood 2014; Vigna's `splitmix64.c`): a tiny deterministic
/// generator with 64 bits of state, identical on every target (integer arithmetic only). Not
/// for cryptography; its period is `2⁶⁴`.
///
/// `TryRng<Error = Infallible>` gives [`rand_core::Rng`] through its blanket impl.
/// [`next_u64`](rand_core::Rng::next_u64) returns [`splitmix64_mix`] of the state, then advances
/// the state by the golden-ratio increment; [`next_u32`](rand_core::Rng::next_u32) is the upper
/// half of one 64-bit output; [`fill_bytes`](rand_core::Rng::fill_bytes) writes one 64-bit
/// output per 8 bytes, little-endian (the last one truncated).
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed` (any value, zero included).
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    fn next(&mut self) -> u64 {
        let out = splitmix64_mix(self.state);
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        out
    }
}

impl TryRng for SplitMix64 {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok((self.next() >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.next())
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(8) {
            let bytes = self.next().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
        Ok(())
    }
}

/// xoshiro128++ (Blackman & Vigna, "Scrambled Linear Pseudorandom Number Generators", ACM
/// TOMS 47(4), 2021; Vigna's `xoshiro128plusplus.c`), from the `rand_xoshiro` crate: 128 bits
/// of state and a period of `2¹²⁸ − 1`; each 32-bit output is
/// `rotl(s₀ + s₃, 7) + s₀`, then the state is stepped by shifts, rotations and xors. It has no
/// multiplication, so a 32-bit MCU draws a 32-bit word in about ten instructions, where
/// [`SplitMix64`]'s two 64-bit multiplications per 64-bit word (one pair of normals) take about
/// 45 on a Cortex-M4F (docs/embedded.md). The generator of the firmware scenario and of the C
/// API (`drcc_seed`).
///
/// Seed it with [`SeedableRng::seed_from_u64`](rand_core::SeedableRng::seed_from_u64): the
/// state is the first two outputs of [`SplitMix64::new(seed)`](SplitMix64::new), each split
/// into its low and high words, in that order. [`next_u64`](rand_core::Rng::next_u64) is two
/// outputs, the first in the low half.
pub use rand_xoshiro::Xoshiro128PlusPlus;

const STRIPS: usize = 128;
/// Right edge of the base strip, `r` (Marsaglia & Tsang, 128 strips).
const R: f64 = 3.442_619_855_899;
/// Area of each strip, `v`.
const V: f64 = 9.912_563_035_262_17e-3;
/// Scale of the signed 25-bit abscissa, `2²⁴`.
const M1: f64 = 16_777_216.0;
/// Rejection attempts before giving up on a sample (only a broken generator reaches this; the
/// chance for a good one is far below 1e-100).
const MAX_TRIES: usize = 64;

/// Precomputed Ziggurat tables (1.5 KiB).
#[derive(Clone, Debug)]
pub struct Normal {
    kn: [u32; STRIPS],
    wn: [f32; STRIPS],
    fn_: [f32; STRIPS],
}

impl Default for Normal {
    fn default() -> Self {
        Self::new()
    }
}

impl Normal {
    /// Computes the tables (Marsaglia & Tsang's `zigset`, in `f64`, for a 25-bit signed
    /// abscissa).
    pub fn new() -> Self {
        let mut kn = [0u32; STRIPS];
        let mut wn = [0f32; STRIPS];
        let mut fn_ = [0f32; STRIPS];
        let mut dn = R;
        let mut tn = dn;
        let q = V / libm::exp(-0.5 * dn * dn);
        kn[0] = ((dn / q) * M1) as u32;
        kn[1] = 0;
        wn[0] = (q / M1) as f32;
        wn[STRIPS - 1] = (dn / M1) as f32;
        fn_[0] = 1.0;
        fn_[STRIPS - 1] = libm::exp(-0.5 * dn * dn) as f32;
        for i in (1..STRIPS - 1).rev() {
            dn = libm::sqrt(-2.0 * libm::log(V / dn + libm::exp(-0.5 * dn * dn)));
            kn[i + 1] = ((dn / tn) * M1) as u32;
            tn = dn;
            fn_[i] = libm::exp(-0.5 * dn * dn) as f32;
            wn[i] = (dn / M1) as f32;
        }
        Self { kn, wn, fn_ }
    }

    /// One sample of `N(0, 1)`.
    pub fn sample<G: Rng + ?Sized>(&self, rng: &mut G) -> f32 {
        let bits = rng.next_u32();
        self.sample_with(bits, rng)
    }

    /// Two independent samples of `N(0, 1)` from one 64-bit draw (more draws only on the rare
    /// rejection path).
    #[inline]
    pub fn sample_pair<G: Rng + ?Sized>(&self, rng: &mut G) -> (f32, f32) {
        let bits = rng.next_u64();
        let a = self.sample_with(bits as u32, rng);
        let b = self.sample_with((bits >> 32) as u32, rng);
        (a, b)
    }

    /// The sample whose first 32 bits are `first`: the fast path (one strip look-up, one
    /// comparison, one multiplication) inline, the rare rest ([`Self::sample_slow`]) out of line,
    /// so that a step's 160 000 samples do not pay a call each.
    #[inline(always)]
    fn sample_with<G: Rng + ?Sized>(&self, first: u32, rng: &mut G) -> f32 {
        let iz = (first as usize) & (STRIPS - 1);
        let hz = (first as i32) >> 7;
        if hz.unsigned_abs() < self.kn[iz] {
            return hz as f32 * self.wn[iz];
        }
        self.sample_slow(first, rng)
    }

    /// Marsaglia & Tsang's `RNOR` from the 32 bits `first` on: the fast test (again: it
    /// rejected), then the tail or wedge test and fresh bits until a sample is accepted.
    #[cold]
    #[inline(never)]
    fn sample_slow<G: Rng + ?Sized>(&self, first: u32, rng: &mut G) -> f32 {
        let mut bits = first;
        let mut x = 0.0f32;
        for _ in 0..MAX_TRIES {
            let iz = (bits as usize) & (STRIPS - 1);
            let hz = (bits as i32) >> 7;
            x = hz as f32 * self.wn[iz];
            if hz.unsigned_abs() < self.kn[iz] {
                return x;
            }
            if iz == 0 {
                // Tail beyond r: Marsaglia's exponential rejection.
                for _ in 0..MAX_TRIES {
                    let xt = -libm::log(uniform(rng)) / R;
                    let yt = -libm::log(uniform(rng));
                    if yt + yt >= xt * xt {
                        let t = (R + xt) as f32;
                        return if hz > 0 { t } else { -t };
                    }
                }
                return if hz > 0 { R as f32 } else { -(R as f32) };
            }
            let f0 = self.fn_[iz];
            let f1 = self.fn_[iz - 1];
            let u = uniform(rng) as f32;
            if f0 + u * (f1 - f0) < libm::expf(-0.5 * x * x) {
                return x;
            }
            bits = rng.next_u32();
        }
        x
    }
}

/// Uniform on the open interval (0, 1), 53 bits: `(⌊b/2¹¹⌋ + 0.5)·2⁻⁵³`.
pub fn uniform<G: Rng + ?Sized>(rng: &mut G) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    /// Standard normal CDF in f64 from `libm::erfc` (independent of the Ziggurat tables).
    fn phi(x: f64) -> f64 {
        0.5 * libm::erfc(-x / core::f64::consts::SQRT_2)
    }

    #[test]
    fn normal_moments_and_kolmogorov_smirnov() {
        let z = Normal::new();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        const N: usize = 200_000;
        let mut xs = [0f32; N];
        for (i, x) in xs.chunks_mut(2).enumerate() {
            if i % 3 == 0 {
                x[0] = z.sample(&mut rng);
                x[1] = z.sample(&mut rng);
            } else {
                (x[0], x[1]) = z.sample_pair(&mut rng);
            }
        }
        let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / N as f64;
        let var = xs
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / (N - 1) as f64;
        let kurt = xs
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(4))
            .sum::<f64>()
            / N as f64
            / (var * var);
        // Standard errors: mean 1/√N ≈ 0.0022, var √(2/N) ≈ 0.0032, kurtosis √(24/N) ≈ 0.011.
        assert!(mean.abs() < 0.011, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "var {var}");
        assert!((kurt - 3.0).abs() < 0.06, "kurtosis {kurt}");
        xs.sort_by(|a, b| a.total_cmp(b));
        let mut dmax = 0.0f64;
        for (i, &x) in xs.iter().enumerate() {
            let f = phi(f64::from(x));
            dmax = dmax
                .max((f - i as f64 / N as f64).abs())
                .max((f - (i + 1) as f64 / N as f64).abs());
        }
        // KS critical value at α = 0.001 is 1.95/√N ≈ 0.0044.
        assert!(dmax < 1.95 / (N as f64).sqrt(), "KS distance {dmax}");
        // The tails are reached: P(|Z| > 3.44) ≈ 5.8e-4 → about 116 samples beyond the base strip.
        let tail = xs.iter().filter(|x| x.abs() > 3.442_62).count();
        assert!((60..200).contains(&tail), "tail count {tail}");
    }

    /// The published outputs of Vigna's `splitmix64.c` for `x = 1234567` (recomputed here in
    /// Python with explicit 64-bit masking).
    const REFERENCE_1234567: [u64; 5] = [
        6_457_827_717_110_365_317,
        3_203_168_211_198_807_973,
        9_817_491_932_198_370_423,
        4_593_380_528_125_082_431,
        16_408_922_859_458_223_821,
    ];

    #[test]
    fn splitmix64_matches_the_reference_outputs() {
        let mut g = SplitMix64::new(1_234_567);
        for want in REFERENCE_1234567 {
            assert_eq!(g.next_u64(), want);
        }
        // Seed 0's first output, the well-known 0xE220A8397B1DCDAF.
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64_mix(0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64_mix(1_234_567), REFERENCE_1234567[0]);
    }

    /// The `n`-th output is the mix of `seed + n·γ`: the generator is the output function on
    /// the Weyl sequence of the state.
    #[test]
    fn splitmix64_is_the_mix_of_the_weyl_sequence() {
        let seed = 1_234_567u64;
        let mut g = SplitMix64::new(seed);
        for (n, want) in REFERENCE_1234567.iter().enumerate() {
            let state = seed.wrapping_add((n as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            assert_eq!(splitmix64_mix(state), *want);
            assert_eq!(g.next_u64(), *want);
        }
    }

    #[test]
    fn splitmix64_u32_and_bytes_come_from_the_u64_outputs() {
        let mut a = SplitMix64::new(1_234_567);
        let mut b = a.clone();
        for want in REFERENCE_1234567 {
            assert_eq!(u64::from(a.next_u32()), want >> 32);
        }
        let mut bytes = [0u8; 37];
        b.fill_bytes(&mut bytes);
        for (chunk, want) in bytes.chunks(8).zip(REFERENCE_1234567) {
            assert_eq!(chunk, &want.to_le_bytes()[..chunk.len()]);
        }
        // 37 bytes took all five outputs; the sixth comes next.
        let mut c = SplitMix64::new(1_234_567);
        for _ in 0..5 {
            c.next_u64();
        }
        assert_eq!(b.next_u64(), c.next_u64());
    }

    /// Undoes `x ^= x >> s` (for `s ≥ 1`): each pass fixes `s` more of the top bits.
    fn unxorshift(y: u64, s: u32) -> u64 {
        let mut x = y;
        for _ in 0..64 / s + 1 {
            x = y ^ (x >> s);
        }
        x
    }

    /// The inverse of `splitmix64_mix`, from the multipliers' inverses modulo 2⁶⁴.
    fn unmix(z: u64) -> u64 {
        const INV_94D0: u64 = 0x3196_42B2_D24D_8EC3;
        const INV_BF58: u64 = 0x96DE_1B17_3F11_9089;
        let mut z = unxorshift(z, 31);
        z = z.wrapping_mul(INV_94D0);
        z = unxorshift(z, 27);
        z = z.wrapping_mul(INV_BF58);
        z = unxorshift(z, 30);
        z.wrapping_sub(0x9E37_79B9_7F4A_7C15)
    }

    #[test]
    fn splitmix64_mix_is_a_bijection() {
        assert_eq!(
            0x94D0_49BB_1331_11EBu64.wrapping_mul(0x3196_42B2_D24D_8EC3),
            1
        );
        assert_eq!(
            0xBF58_476D_1CE4_E5B9u64.wrapping_mul(0x96DE_1B17_3F11_9089),
            1
        );
        let values = [
            0,
            1,
            2,
            42,
            1_234_567,
            0x9E37_79B9_7F4A_7C15,
            0x8000_0000_0000_0000,
            u64::MAX - 1,
            u64::MAX,
        ];
        for &v in &values {
            assert_eq!(unmix(splitmix64_mix(v)), v, "{v:#x}");
            assert_eq!(splitmix64_mix(unmix(v)), v, "{v:#x}");
        }
        // Distinct inputs, distinct outputs (neighbours included).
        let mut outs = [0u64; 9];
        for (o, &v) in outs.iter_mut().zip(&values) {
            *o = splitmix64_mix(v);
        }
        outs.sort_unstable();
        assert!(outs.windows(2).all(|w| w[0] != w[1]));
    }

    /// Vigna's `xoshiro128plusplus.c` from the state (1, 2, 3, 4), and from `seed_from_u64`
    /// (the state from SplitMix64, as documented), both recomputed here in Python with explicit
    /// 32- and 64-bit masking.
    #[test]
    fn xoshiro128plusplus_matches_the_reference_outputs() {
        let mut state = [0u8; 16];
        for (i, w) in state.chunks_mut(4).enumerate() {
            w.copy_from_slice(&(i as u32 + 1).to_le_bytes());
        }
        let mut g = Xoshiro128PlusPlus::from_seed(state);
        for want in [641u32, 1_573_767, 3_222_811_527, 3_517_856_514, 836_907_274] {
            assert_eq!(g.next_u32(), want);
        }
        let mut g = Xoshiro128PlusPlus::seed_from_u64(1_234_567);
        let mut h = g.clone();
        for want in [
            3_112_141_080u32,
            2_216_804_113,
            2_436_364_983,
            2_063_402_737,
        ] {
            assert_eq!(g.next_u32(), want);
        }
        // The seed's state is SplitMix64's first two outputs, low words first.
        let mut sm = SplitMix64::new(1_234_567);
        let (a, b) = (sm.next_u64(), sm.next_u64());
        let mut words = [0u8; 16];
        words[..8].copy_from_slice(&a.to_le_bytes());
        words[8..].copy_from_slice(&b.to_le_bytes());
        assert_eq!(Xoshiro128PlusPlus::from_seed(words), h.clone());
        // A 64-bit draw is two outputs, the first in the low half.
        assert_eq!(
            h.next_u64(),
            u64::from(3_112_141_080u32) | u64::from(2_216_804_113u32) << 32
        );
    }

    /// A generator stuck at one value must not hang the sampler.
    #[test]
    fn broken_generator_terminates() {
        struct Stuck;
        impl rand_core::TryRng for Stuck {
            type Error = core::convert::Infallible;
            fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
                Ok(u32::MAX)
            }
            fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
                Ok(u64::MAX)
            }
            fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
                dst.fill(0xff);
                Ok(())
            }
        }
        let x = Normal::new().sample(&mut Stuck);
        assert!(x.is_finite());
    }
}
