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
        rand_core::utils::fill_bytes_via_next_word(dst, || Ok(self.next()))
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
    /// Per strip, what the fast path reads: [`Strip`].
    strips: [Strip; STRIPS],
    fn_: [f32; STRIPS],
}

/// One strip's fast-path entries, side by side so that one base address reaches both.
#[derive(Clone, Copy, Debug, Default)]
struct Strip {
    /// Marsaglia & Tsang's `kn` (the rectangle's half width in abscissa units) as the offset
    /// of the fast test [`Normal::fast`]: `kn − 1`, or `2³¹` where `kn = 0` (strip 1).
    offset: u32,
    /// `wn`, the abscissa unit: the sample is `hz·wn`.
    wn: f32,
}

impl Strip {
    /// [`Self::offset`] from Marsaglia & Tsang's `kn`.
    fn offset(kn: u32) -> u32 {
        if kn == 0 { 1 << 31 } else { kn - 1 }
    }

    /// `|hz| < kn`, for `hz` in `[−2²⁴, 2²⁴)`, as one addition and one comparison:
    /// `(hz + a) mod 2³² ≤ 2a mod 2³²` with `a` = [`Self::offset`]. For `kn > 0`
    /// (`a = kn − 1 < 2²⁴`, so `2a` does not wrap): `hz ≥ −a` gives `hz + a ≤ 2a ⇔ hz < kn`, and
    /// `hz < −a` wraps to at least `2³² − 2²⁵ > 2a`, so it holds exactly for `−kn < hz < kn`.
    /// For `kn = 0` (`a = 2³¹`, `2a` wraps to 0): `hz + 2³¹ > 0`, never.
    #[inline(always)]
    fn inside(self, hz: i32) -> bool {
        (hz as u32).wrapping_add(self.offset) <= self.offset.wrapping_shl(1)
    }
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
        // `kn` is kept in the strips' offsets until the end, then turned into the offset (the
        // tables are built in place: no second copy on the stack).
        let mut strips = [Strip::default(); STRIPS];
        let mut fn_ = [0f32; STRIPS];
        let mut dn = R;
        let mut tn = dn;
        let q = V / libm::exp(-0.5 * dn * dn);
        strips[0].offset = ((dn / q) * M1) as u32;
        strips[1].offset = 0;
        strips[0].wn = (q / M1) as f32;
        strips[STRIPS - 1].wn = (dn / M1) as f32;
        fn_[0] = 1.0;
        fn_[STRIPS - 1] = libm::exp(-0.5 * dn * dn) as f32;
        for i in (1..STRIPS - 1).rev() {
            dn = libm::sqrt(-2.0 * libm::log(V / dn + libm::exp(-0.5 * dn * dn)));
            strips[i + 1].offset = ((dn / tn) * M1) as u32;
            tn = dn;
            fn_[i] = libm::exp(-0.5 * dn * dn) as f32;
            strips[i].wn = (dn / M1) as f32;
        }
        for strip in &mut strips {
            strip.offset = Strip::offset(strip.offset);
        }
        Self { strips, fn_ }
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

    /// `n` pairs, `put(i, a, b)` for `i = 0..n` in order: the same draws and the same samples as
    /// `n` calls of [`Self::sample_pair`].
    ///
    /// Faster: pairs whose two samples both pass the fast test (about 94.5 %) are drawn in an
    /// inner loop without a call, so the generator's state can stay in registers across it;
    /// the loop breaks out to the slow path (the Ziggurat's rejection steps, which draw from `rng`)
    /// before the next pair is drawn, so the stream is unchanged.
    #[inline]
    pub fn sample_pairs<G: Rng + ?Sized>(
        &self,
        rng: &mut G,
        n: usize,
        mut put: impl FnMut(usize, f32, f32),
    ) {
        let mut i = 0;
        while i < n {
            // The pair that left the fast path; its first sample, if it passed, is taken again.
            let bits = loop {
                let bits = rng.next_u64();
                let Some(a) = self.fast(bits as u32) else {
                    break bits;
                };
                let Some(b) = self.fast((bits >> 32) as u32) else {
                    break bits;
                };
                put(i, a, b);
                i += 1;
                if i == n {
                    return;
                }
            };
            let a = self.sample_with(bits as u32, rng);
            let b = self.sample_with((bits >> 32) as u32, rng);
            put(i, a, b);
            i += 1;
        }
    }

    /// The fast path alone: the sample whose 32 bits are `bits` when it lies inside its strip's
    /// rectangle, else `None`.
    #[inline(always)]
    fn fast(&self, bits: u32) -> Option<f32> {
        let iz = (bits as usize) & (STRIPS - 1);
        let hz = (bits as i32) >> 7;
        let strip = self.strips[iz];
        if strip.inside(hz) {
            Some(hz as f32 * strip.wn)
        } else {
            None
        }
    }

    /// The sample whose first 32 bits are `first`: the fast path (one strip look-up, one
    /// comparison, one multiplication) inline, the rare rest ([`Self::sample_slow`]) out of line,
    /// so that a step's 160 000 samples do not pay a call each.
    #[inline(always)]
    fn sample_with<G: Rng + ?Sized>(&self, first: u32, rng: &mut G) -> f32 {
        match self.fast(first) {
            Some(x) => x,
            None => self.sample_slow(first, rng),
        }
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
            x = hz as f32 * self.strips[iz].wn;
            if self.strips[iz].inside(hz) {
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
            let u = uniform_f32(rng);
            if self.wedge(iz, x, u) {
                return x;
            }
            bits = rng.next_u32();
        }
        x
    }
}

impl Normal {
    /// Marsaglia & Tsang's wedge test of strip `iz ≥ 1` for the sample `x` and the uniform `u`:
    /// `y = f₀ + u·(f₁ − f₀) < expf(−x²/2)`, with `f₀ = fn[iz]`, `f₁ = fn[iz−1]`, the same
    /// `bool` as that expression, the exponential computed only where [`Self::squeeze`] cannot
    /// settle it (3 % of the wedge draws).
    #[inline]
    fn wedge(&self, iz: usize, x: f32, u: f32) -> bool {
        match self.squeeze(iz, libm::fabsf(x), u) {
            Some(accept) => accept,
            None => {
                let (f0, f1) = (self.fn_[iz], self.fn_[iz - 1]);
                f0 + u * (f1 - f0) < libm::expf(-0.5 * x * x)
            }
        }
    }

    /// The wedge test settled by a chord or a tangent of `f(x) = e^{−x²/2}`, or `None`.
    ///
    /// Strip `iz`'s wedge spans `|x| ∈ [a, b]`, `a = x_{iz−1}` (0 for the top strip), `b = x_iz`
    /// (each `wn·2²⁴`, exact), and `y` runs from `f(b) ≈ f₀` at `u = 0` to `f(a) ≈ f₁` at
    /// `u = 1`, so the chord through the wedge's corners is `u = w = (b − |x|)/(b − a)`. Where
    /// `f` is convex (`a > 1`) it lies below the chord (`u > w` rejects) and above its tangent
    /// at `b`, `f(b)(1 + b(b − |x|))` (`u·(f₁ − f₀) < f₀·b·(b − |x|)` accepts); where it is
    /// concave (`b < 1`) it lies above the chord (`u < w` accepts) and below its tangent at `a`
    /// (`(1 − u)(f₁ − f₀) < f₁·a·(|x| − a)` rejects); the strip with the inflection point is
    /// left to the exponential. Each test keeps `2⁻⁸` of the wedge's height (in `u`) as a
    /// margin: the tables' `f₀, f₁` are `f(a), f(b)` within `10⁻⁶` relative, `expf` and its
    /// argument within `2·10⁻⁶`, `|x|` lies at most `3·10⁻⁷·b` below `a` (the fast test's
    /// truncated `kn`) and each test's own `f32` rounding is a few `10⁻⁷` of `b`; against a
    /// wedge height of at least `1.6 %` of `f₁` (`(f₁ − f₀)/f₁ = v/(b·f₁)`, smallest near
    /// `b = 1`), those are below `10⁻³` in `u`. Tested against the exponential's verdict at
    /// every strip, on both sides of its boundary.
    #[inline]
    fn squeeze(&self, iz: usize, ax: f32, u: f32) -> Option<bool> {
        const MARGIN: f32 = 1.0 / 256.0;
        const SCALE: f32 = M1 as f32;
        let (f0, f1) = (self.fn_[iz], self.fn_[iz - 1]);
        let b = self.strips[iz].wn * SCALE;
        let a = if iz == 1 {
            0.0
        } else {
            self.strips[iz - 1].wn * SCALE
        };
        let (h, height, wh) = (b - a, f1 - f0, b - ax);
        if a > 1.001 {
            if u * h > wh + MARGIN * h {
                return Some(false);
            }
            if u * height < f0 * b * wh - MARGIN * height {
                return Some(true);
            }
        } else if b < 0.999 {
            if u * h < wh - MARGIN * h {
                return Some(true);
            }
            if (1.0 - u) * height < f1 * a * (ax - a) - MARGIN * height {
                return Some(false);
            }
        }
        None
    }
}

/// Uniform on the open interval (0, 1), 53 bits: `(⌊b/2¹¹⌋ + 0.5)·2⁻⁵³`.
pub fn uniform<G: Rng + ?Sized>(rng: &mut G) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0)
}

/// `uniform(rng) as f32`, the same bits, from integer arithmetic and one `u64 → f32`
/// conversion instead of three `f64` operations (which are software on a Cortex-M4F, about
/// 250 instructions; the Ziggurat's wedge test draws one).
///
/// With `m = ⌊b/2¹¹⌋ < 2⁵³`, [`uniform`] is `(m + ½)·2⁻⁵³` rounded to `f64`: exact for
/// `m < 2⁵²`; for `m ≥ 2⁵²` the half is a tie, rounded to even (`m` if `m` is even, `m + 1` if
/// odd). Twice that value, `T ≤ 2⁵⁴`, is an integer, and the `f32` is `T` rounded to 24 bits
/// (`as f32`, nearest even) times `2⁻⁵⁴` (exact: a power of two, far from the subnormals).
fn uniform_f32<G: Rng + ?Sized>(rng: &mut G) -> f32 {
    /// `2⁻⁵⁴`.
    const SCALE: f32 = 1.0 / 18_014_398_509_481_984.0;
    let m = rng.next_u64() >> 11;
    let t = if m < 1 << 52 {
        2 * m + 1
    } else {
        2 * (m + (m & 1))
    };
    t as f32 * SCALE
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

    /// A generator that returns the given 64-bit words, in turn.
    struct Words<'a>(&'a [u64], usize);

    impl rand_core::TryRng for Words<'_> {
        type Error = core::convert::Infallible;
        fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
            Ok(self.try_next_u64()? as u32)
        }
        fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
            let w = self.0[self.1 % self.0.len()];
            self.1 += 1;
            Ok(w)
        }
        fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
            rand_core::utils::fill_bytes_via_next_word(dst, || self.try_next_u64())
        }
    }

    /// The integer path gives `uniform(rng) as f32` (f64 arithmetic, the oracle) bit for bit:
    /// at the edges of the two rounding cases (`m` around `2⁵²`, the largest `m`, zero, ties
    /// of the `f32` rounding) and on two million random words (half of them with `m ≥ 2⁵²`).
    #[test]
    fn wedge_squeeze_agrees_with_the_exponential() {
        // Every strip with a wedge; abscissae across it (its edges among them) and uniforms at
        // random (and 1, which `uniform_f32` can round to), at the exponential's own boundary (within 8 ulps and within 2⁻¹²…2⁻⁶
        // relative) and at the chord's and the tangent's (within 1.5 margins): where the
        // squeeze settles the test, it agrees with `f₀ + u·(f₁ − f₀) < expf(−x²/2)`; and it
        // settles most random wedge draws.
        let z = Normal::new();
        let mut rng = SplitMix64::new(0x005e_ed0f_5eed);
        let (mut random, mut decided) = (0u64, 0u64);
        let exact = |iz: usize, x: f32, u: f32| {
            let (f0, f1) = (z.fn_[iz], z.fn_[iz - 1]);
            f0 + u * (f1 - f0) < libm::expf(-0.5 * x * x)
        };
        let check = |iz: usize, x: f32, u: f32| {
            if !(u > 0.0 && u <= 1.0) {
                return;
            }
            if let Some(accept) = z.squeeze(iz, libm::fabsf(x), u) {
                assert_eq!(accept, exact(iz, x, u), "strip {iz} x {x} u {u}");
            }
            assert_eq!(z.wedge(iz, x, u), exact(iz, x, u), "strip {iz} x {x} u {u}");
        };
        for iz in 1..STRIPS {
            let strip = z.strips[iz];
            let kn: i64 = if strip.offset == 1 << 31 {
                0
            } else {
                i64::from(strip.offset) + 1
            };
            let top = 1i64 << 24;
            let mut hzs = [0i64; 406];
            hzs[..6].copy_from_slice(&[kn, kn + 1, top - 1, -kn, -top, (kn + top) / 2]);
            for (i, hz) in hzs.iter_mut().enumerate().skip(6) {
                let h = kn + (rng.next_u64() % (top - kn) as u64) as i64;
                *hz = if i % 2 == 0 { h } else { -h };
            }
            for &hz in &hzs {
                let hz = hz.clamp(-top, top - 1) as i32;
                if strip.inside(hz) {
                    continue;
                }
                let x = hz as f32 * strip.wn;
                for _ in 0..20 {
                    let u = uniform_f32(&mut rng);
                    check(iz, x, u);
                    random += 1;
                    decided += u64::from(z.squeeze(iz, libm::fabsf(x), u).is_some());
                }
                let (f0, f1) = (f64::from(z.fn_[iz]), f64::from(z.fn_[iz - 1]));
                let e = f64::from(libm::expf(-0.5 * x * x));
                let star = (e - f0) / (f1 - f0);
                let near = star as f32;
                for k in -8i32..=8 {
                    check(iz, x, f32::from_bits(near.to_bits().wrapping_add_signed(k)));
                }
                for m in 6..=12 {
                    let d = star * libm::exp2(-f64::from(m));
                    check(iz, x, (star + d) as f32);
                    check(iz, x, (star - d) as f32);
                }
                let b = f64::from(strip.wn) * M1;
                let a = if iz == 1 {
                    0.0
                } else {
                    f64::from(z.strips[iz - 1].wn) * M1
                };
                let ax = f64::from(libm::fabsf(x));
                let chord = (b - ax) / (b - a);
                let tangent = if a > 1.0 {
                    f0 * b * (b - ax) / (f1 - f0)
                } else {
                    1.0 - f1 * a * (ax - a) / (f1 - f0)
                };
                for edge in [chord, tangent] {
                    for t in [-1.5, -1.0, -0.5, 0.5, 1.0, 1.5] {
                        check(iz, x, (edge + t / 256.0) as f32);
                    }
                }
                // `uniform_f32` can round up to 1.
                check(iz, x, 1.0);
            }
        }
        // Most random wedge draws are settled without the exponential.
        let share = decided as f64 / random as f64;
        assert!(
            share > 0.95,
            "the squeeze settled only {share:.3} of the wedge draws"
        );
    }

    #[test]
    fn uniform_f32_is_uniform_rounded_to_f32() {
        let mut words = [0u64; 64];
        let ms: [u64; 16] = [
            0,
            1,
            2,
            3,
            (1 << 52) - 2,
            (1 << 52) - 1,
            1 << 52,
            (1 << 52) + 1,
            (1 << 52) + 2,
            (1 << 53) - 1,
            (1 << 53) - 2,
            (1 << 53) - 3,
            // f32 ties: the bits below the 24 kept are exactly one half (before and after ½).
            (1 << 52) + (1 << 28),
            (1 << 52) + (3 << 28),
            (1 << 40) + (1 << 16),
            (1 << 40) + (1 << 16) - 1,
        ];
        for (i, w) in words.iter_mut().enumerate() {
            // Each m with the 11 dropped low bits all zero, all one, and mixed.
            let low = [0u64, 0x7ff, 0x400, 0x3ff][i / 16];
            *w = (ms[i % 16] << 11) | low;
        }
        for &w in &words {
            let want = uniform(&mut Words(&[w], 0)) as f32;
            let got = uniform_f32(&mut Words(&[w], 0));
            assert_eq!(got.to_bits(), want.to_bits(), "word {w:#x}");
        }
        let mut g = SplitMix64::new(99);
        for _ in 0..1_000_000 {
            let w = g.next_u64();
            // Half of them in the rounding case m ≥ 2⁵².
            for w in [w, w | 1 << 63] {
                let want = uniform(&mut Words(&[w], 0)) as f32;
                let got = uniform_f32(&mut Words(&[w], 0));
                assert_eq!(got.to_bits(), want.to_bits(), "word {w:#x}");
            }
        }
    }

    /// `sample_pairs` gives what `n` calls of `sample_pair` give, sample for sample, and leaves
    /// the generator where they leave it, for runs that end on the slow path and on the fast
    /// one (`n` from 0 to 300 pairs: about 17 slow pairs in the longest).
    #[test]
    fn sample_pairs_is_sample_pair_repeated() {
        let z = Normal::new();
        let mut slow_seen = 0;
        for n in 0..300 {
            let mut a = Xoshiro128PlusPlus::seed_from_u64(n as u64);
            let mut b = a.clone();
            let mut got = [(0f32, 0f32); 300];
            let mut next = 0;
            z.sample_pairs(&mut a, n, |i, x, y| {
                assert_eq!(i, next);
                next += 1;
                got[i] = (x, y);
            });
            assert_eq!(next, n);
            for (i, g) in got[..n].iter().enumerate() {
                let mut probe = b.clone();
                let first = probe.next_u64();
                let fast = z.fast(first as u32).is_some() && z.fast((first >> 32) as u32).is_some();
                slow_seen += usize::from(!fast);
                let want = z.sample_pair(&mut b);
                assert_eq!(
                    (g.0.to_bits(), g.1.to_bits()),
                    (want.0.to_bits(), want.1.to_bits()),
                    "n {n} pair {i}"
                );
            }
            assert_eq!(a, b, "the generator after {n} pairs");
        }
        // 45 150 pairs, 5.5 % of them slow: the slow path was exercised.
        assert!(slow_seen > 1_000, "{slow_seen} slow pairs");
    }

    /// Marsaglia & Tsang's `kn` for 128 strips and a 25-bit signed abscissa, written out here
    /// from their `zigset` (the paper's C code) in `f64` with `std`'s functions: the oracle
    /// for the tables `Normal::new` builds with `libm`.
    fn zigset_kn() -> [u32; STRIPS] {
        let (r, v, m1) = (
            3.442_619_855_899f64,
            9.912_563_035_262_17e-3f64,
            16_777_216.0f64,
        );
        let mut kn = [0u32; STRIPS];
        let mut dn = r;
        let mut tn = dn;
        let q = v / (-0.5 * dn * dn).exp();
        kn[0] = ((dn / q) * m1) as u32;
        for i in (1..STRIPS - 1).rev() {
            dn = (-2.0 * (v / dn + (-0.5 * dn * dn).exp()).ln()).sqrt();
            kn[i + 1] = ((dn / tn) * m1) as u32;
            tn = dn;
        }
        kn
    }

    /// The fast test `Strip::inside` is `|hz| < kn` (the oracle: Marsaglia & Tsang's test
    /// written out, with their `kn`) for every strip, at every `hz` within 2 of the edges
    /// `±kn`, of zero and of the ends of the range, and at 10 000 spread values per strip.
    #[test]
    fn strip_test_is_the_absolute_value_test() {
        let z = Normal::new();
        let kns = zigset_kn();
        assert_eq!(kns[1], 0, "strip 1 has no rectangle");
        assert!(kns.iter().all(|&k| k <= 1 << 24));
        let (lo, hi) = (-(1i32 << 24), (1i32 << 24) - 1);
        for (strip, &kn) in z.strips.iter().zip(&kns) {
            let k = kn as i32;
            let check = |hz: i32| {
                if (lo..=hi).contains(&hz) {
                    assert_eq!(strip.inside(hz), hz.unsigned_abs() < kn, "kn {kn} hz {hz}");
                }
            };
            for d in -2..=2 {
                for base in [k, -k, 0, lo, hi] {
                    check(base + d);
                }
            }
            for i in 0..10_000i64 {
                check((i64::from(lo) + i * ((1i64 << 25) / 10_000)) as i32);
            }
        }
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
