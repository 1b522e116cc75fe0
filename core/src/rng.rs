//! Standard normal samples from a caller-supplied `rand_core` generator.
//!
//! The Ziggurat method of Marsaglia & Tsang (2000, "The Ziggurat Method for Generating Random
//! Variables", `RNOR` with 128 strips): almost every sample costs one table look-up, one
//! comparison and one multiplication, which matters because one control step draws
//! `N·I·K·2` normals (160 000 for the paper's configuration). The tables are computed once, in
//! `f64` with `libm`, so they are bit-identical on every target. The index and the value use
//! separate bits of one 64-bit draw (the original shares the low 7 bits between them).

use rand_core::Rng;

const STRIPS: usize = 128;
/// Right edge of the base strip, `r` (Marsaglia & Tsang, 128 strips).
const R: f64 = 3.442_619_855_899;
/// Area of each strip, `v`.
const V: f64 = 9.912_563_035_262_17e-3;
const M1: f64 = 2_147_483_648.0;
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
    /// Computes the tables (Marsaglia & Tsang's `zigset`, in `f64`).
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
        let mut x = 0.0f32;
        for _ in 0..MAX_TRIES {
            let bits = rng.next_u64();
            let hz = bits as u32 as i32;
            let iz = ((bits >> 32) as usize) & (STRIPS - 1);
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
        }
        x
    }
}

/// Uniform on the open interval (0, 1), 53 bits: `(⌊b/2¹¹⌋ + 0.5)·2⁻⁵³`.
fn uniform<G: Rng + ?Sized>(rng: &mut G) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0)
}
