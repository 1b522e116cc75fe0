//! Two-dimensional vectors and symmetric 2×2 matrices.
//!
//! The whole problem is planar, so the core carries its own small, `Copy`, `f32` types instead of
//! a general linear-algebra crate: every formula is a closed form on 2-vectors and 2×2 symmetric
//! matrices, and writing them out keeps the order of floating-point operations fixed (which is
//! what makes results bit-identical across targets).

use core::ops::{Add, AddAssign, Mul, Neg, Sub};

/// The correctly rounded square root `√x` in `f32` (IEEE 754), the one every square root of
/// the core goes through:
///
/// - with the feature `std`, the standard library's `f32::sqrt` (the compiler's intrinsic,
///   which it vectorises across the lanes of a block of candidates);
/// - on ARM with a hardware floating-point unit (`target_abi = "eabihf"`, e.g. the Cortex-M4F),
///   the instruction `vsqrt.f32` (`vsqrt`; `libm::sqrtf` is software there, about 50
///   instructions a call);
/// - elsewhere `libm::sqrtf` (on x86-64 the scalar `sqrtss`).
///
/// All are correctly rounded square roots, so they give the same bits
/// (`tests/tests/determinism.rs` compares std's with `libm`'s; the Cortex-M4F firmware compares
/// `vsqrt.f32` with `libm`'s on every run, `scripts/check-nostd.sh`).
#[inline]
pub fn sqrtf(x: f32) -> f32 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(all(not(feature = "std"), target_arch = "arm", target_abi = "eabihf"))]
    {
        vsqrt(x)
    }
    #[cfg(all(
        not(feature = "std"),
        not(all(target_arch = "arm", target_abi = "eabihf"))
    ))]
    {
        libm::sqrtf(x)
    }
}

/// `vsqrt.f32`, the FPU's square root (correctly rounded, IEEE 754; 14 cycles on a Cortex-M4F).
///
/// The core's only `unsafe` block, and the only way to it: stable Rust without `std` offers no
/// square root but `libm`'s software one (the intrinsic behind `f32::sqrt` is unstable in
/// `core`), and on the Cortex-M4F the square roots of the input projection and of the risk
/// evaluations are a large part of a step's instructions (`docs/performance.md`). The
/// instruction reads and writes one single-precision register and nothing else: no memory, no
/// stack, no condition flags (it may set the FPSCR's sticky exception bits, as every
/// floating-point instruction of the core does). With the FPSCR in its reset state
/// (round to nearest, no flush-to-zero, as cortex-m-rt leaves it) its result equals
/// `libm::sqrtf`'s for every input, which the firmware checks on each run.
#[cfg(all(not(feature = "std"), target_arch = "arm", target_abi = "eabihf"))]
#[allow(unsafe_code)]
#[inline]
pub fn vsqrt(x: f32) -> f32 {
    let out: u32;
    // SAFETY: `vsqrt.f32` and `vmov` between core and single-precision registers are part of
    // every VFP unit an `eabihf` ARM target has. The block goes through `s0` (rustc offers the
    // single-precision register class only with its `vfp2` feature, which these targets do not
    // declare), saving and restoring it in a general register, so no register but the two
    // declared ones changes; it touches no memory, no stack and no condition flags (`nomem`,
    // `nostack`, `preserves_flags`), and has no other effect than the FPSCR's sticky flags.
    unsafe {
        core::arch::asm!(
            "vmov {saved}, s0",
            "vmov s0, {x}",
            "vsqrt.f32 s0, s0",
            "vmov {x}, s0",
            "vmov s0, {saved}",
            x = inout(reg) x.to_bits() => out,
            saved = out(reg) _,
            options(pure, nomem, nostack, preserves_flags)
        );
    }
    f32::from_bits(out)
}

/// A point or vector in the plane, in metres (positions) or metres per second (inputs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2 {
    /// First coordinate.
    pub x: f32,
    /// Second coordinate.
    pub y: f32,
}

impl Vec2 {
    /// The zero vector.
    pub const ZERO: Self = Self { x: 0.0, y: 0.0 };

    /// Builds a vector from its coordinates.
    pub const fn new(x: f32, y: f32) -> Self {
        Self { x, y }
    }

    /// Dot product `a·b = a_x b_x + a_y b_y`.
    pub fn dot(self, other: Self) -> f32 {
        self.x * other.x + self.y * other.y
    }

    /// Squared Euclidean norm `|a|²`.
    pub fn norm_squared(self) -> f32 {
        self.dot(self)
    }

    /// Euclidean norm `|a|` (correctly rounded, [`sqrtf`]).
    pub fn norm(self) -> f32 {
        sqrtf(self.norm_squared())
    }

    /// The vector rotated by +90°: `(−a_y, a_x)`.
    pub fn perp(self) -> Self {
        Self::new(-self.y, self.x)
    }

    /// `true` when both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// Largest absolute coordinate, `max(|a_x|, |a_y|)`.
    pub fn max_abs(self) -> f32 {
        libm::fmaxf(libm::fabsf(self.x), libm::fabsf(self.y))
    }
}

impl Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl AddAssign for Vec2 {
    fn add_assign(&mut self, o: Self) {
        self.x += o.x;
        self.y += o.y;
    }
}

impl Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

impl Neg for Vec2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

impl Mul<f32> for Vec2 {
    type Output = Self;
    fn mul(self, s: f32) -> Self {
        Self::new(self.x * s, self.y * s)
    }
}

/// A symmetric 2×2 matrix `[[xx, xy], [xy, yy]]`, used for covariances (m²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sym2 {
    /// Entry (1, 1).
    pub xx: f32,
    /// Entries (1, 2) and (2, 1).
    pub xy: f32,
    /// Entry (2, 2).
    pub yy: f32,
}

impl Sym2 {
    /// The zero matrix.
    pub const ZERO: Self = Self {
        xx: 0.0,
        xy: 0.0,
        yy: 0.0,
    };

    /// Builds the matrix `[[xx, xy], [xy, yy]]`.
    pub const fn new(xx: f32, xy: f32, yy: f32) -> Self {
        Self { xx, xy, yy }
    }

    /// `σ² I`.
    pub const fn isotropic(variance: f32) -> Self {
        Self::new(variance, 0.0, variance)
    }

    /// Quadratic form `aᵀ S a = S₁₁a_x² + 2S₁₂a_x a_y + S₂₂a_y²`.
    pub fn quad(self, a: Vec2) -> f32 {
        self.xx * a.x * a.x + 2.0 * self.xy * a.x * a.y + self.yy * a.y * a.y
    }

    /// Trace `S₁₁ + S₂₂`.
    pub fn trace(self) -> f32 {
        self.xx + self.yy
    }

    /// Determinant `S₁₁S₂₂ − S₁₂²`.
    pub fn det(self) -> f32 {
        self.xx * self.yy - self.xy * self.xy
    }

    /// Largest eigenvalue `λ_max = (S₁₁+S₂₂)/2 + sqrt(((S₁₁−S₂₂)/2)² + S₁₂²)`.
    pub fn max_eigenvalue(self) -> f32 {
        let h = 0.5 * (self.xx - self.yy);
        0.5 * (self.xx + self.yy) + sqrtf(h * h + self.xy * self.xy)
    }

    /// Convex combination `(1 − w)·a + w·b`, entry by entry (PSD is preserved for `w ∈ [0,1]`).
    pub fn lerp(a: Self, b: Self, w: f32) -> Self {
        Self::new(
            a.xx + w * (b.xx - a.xx),
            a.xy + w * (b.xy - a.xy),
            a.yy + w * (b.yy - a.yy),
        )
    }

    /// `true` when all entries are finite.
    pub fn is_finite(self) -> bool {
        self.xx.is_finite() && self.xy.is_finite() && self.yy.is_finite()
    }
}

impl Vec2 {
    /// Linear interpolation `(1 − w)·a + w·b`.
    pub fn lerp(a: Self, b: Self, w: f32) -> Self {
        Self::new(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_forms() {
        let s = Sym2::new(2.0, 1.0, 3.0);
        assert_eq!(s.quad(Vec2::new(1.0, -2.0)), 2.0 - 4.0 + 12.0);
        assert_eq!(s.det(), 5.0);
        // Eigenvalues of [[2,1],[1,3]]: (5 ± √5)/2.
        let want = (5.0 + 5f64.sqrt()) / 2.0;
        assert!((f64::from(s.max_eigenvalue()) - want).abs() < 1e-6);
        assert_eq!(Vec2::new(3.0, 4.0).norm(), 5.0);
        assert_eq!(Vec2::new(1.0, 2.0).perp(), Vec2::new(-2.0, 1.0));
        assert_eq!(Sym2::lerp(Sym2::ZERO, s, 0.5), Sym2::new(1.0, 0.5, 1.5));
    }
}
