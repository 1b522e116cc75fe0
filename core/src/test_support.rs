//! Helpers the unit tests of several modules share.

use crate::geom::Sym2;

/// Uniform draws in `[0, 1)` from a xorshift64 generator seeded with `seed` (the sweeps'
/// deterministic source).
pub(crate) fn uniform(mut seed: u64) -> impl FnMut() -> f32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// The covariance with eigenvalues `l1` along angle `th` and `l2` across it.
pub(crate) fn rotated(l1: f32, l2: f32, th: f32) -> Sym2 {
    let (c, s) = (libm::cosf(th), libm::sinf(th));
    Sym2::new(
        l1 * c * c + l2 * s * s,
        (l1 - l2) * c * s,
        l1 * s * s + l2 * c * c,
    )
}
