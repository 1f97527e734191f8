//! Scalar maths without `std`: `exp`, `ln`, `sqrt` from `micromath`, uniform and Gaussian
//! sampling from any generator behind `rand`'s [`Rng`] trait (the learner's is `rand_xoshiro`'s
//! xoshiro128++).
//!
//! # Guarantees
//! - Nothing here panics or allocates. Every function is total on `f32` (NaN in gives NaN out,
//!   never a panic).
//! - The functions are called through the `micromath::F32Ext` trait path explicitly. A plain
//!   `x.exp()` would silently pick `std`'s inherent method in host test builds and micromath's
//!   on the PLC target, so tests would measure different arithmetic than the target runs.
//!
//! # Accuracy (measured by `tests::accuracy_of_micromath_is_as_stated`)
//! - [`exp`]: micromath's `2^n · P₄(r)` approximation, relative error ≤ 2.5·10⁻³ on [-30, 30].
//!   Used only for RBF activations and softmax probabilities. The normalized features still
//!   sum to 1 to rounding and stay within 0.5 % (relative) of eq. 21 evaluated exactly
//!   (`rbf::tests::product_grid_equals_direct_eq21`); for a learner that only needs a fixed,
//!   smooth, positive basis this is adequate.
//! - [`ln`]: micromath's Remez polynomial, absolute error ≤ 2·10⁻⁴ on [10⁻⁶, 10⁶]. Below 1,
//!   micromath computes `ln(1/x)` with a bit-trick reciprocal that is only good to ~8 %; we
//!   take the reciprocal by an exact division instead. Used only in the Gaussian sampler and
//!   in `log π` (diagnostics and tests).
//! - [`sqrt`]: micromath's bit-trick alone is only good to ~5 %, which would visibly distort
//!   the exploration noise. We refine it with two Newton steps (`y ← (y + x/y)/2`), giving a
//!   relative error ≤ 2·10⁻⁶. Here and in `ln` below 1 we do not take micromath as is.
//! - [`standard_normal_pair`]: Marsaglia's polar method; exact in distribution up to the
//!   error of `ln`/`sqrt` above.

use rand::{Rng, RngExt};

/// `e^x` (micromath).
#[inline]
pub(crate) fn exp(x: f32) -> f32 {
    micromath::F32Ext::exp(x)
}

/// Natural logarithm: micromath's polynomial on `x ≥ 1`, and `ln x = −ln(1/x)` with an exact
/// division below 1 (micromath itself uses an ~8 %-accurate bit-trick reciprocal there, which
/// would make `ln` of a probability wrong by up to 0.08).
#[inline]
pub(crate) fn ln(x: f32) -> f32 {
    if x >= 1.0 {
        micromath::F32Ext::ln(x)
    } else if x > 0.0 {
        -micromath::F32Ext::ln(1.0 / x)
    } else if x == 0.0 {
        f32::NEG_INFINITY
    } else {
        f32::NAN
    }
}

/// Square root: micromath's estimate refined by two Newton steps; `sqrt(0) = 0`.
#[inline]
pub(crate) fn sqrt(x: f32) -> f32 {
    if x <= 0.0 {
        // 0 → 0; negative → NaN, like the real square root.
        return if x == 0.0 { 0.0 } else { f32::NAN };
    }
    let mut y = micromath::F32Ext::sqrt(x);
    y = 0.5 * (y + x / y);
    0.5 * (y + x / y)
}

/// `|x|` without `std`.
#[inline]
pub(crate) fn abs(x: f32) -> f32 {
    f32::from_bits(x.to_bits() & 0x7fff_ffff)
}

/// Uniform in `[0, 1)` with 24 random bits, `rand`'s standard `f32`: the top 24 bits of one
/// `next_u32`, times 2⁻²⁴ (every value is an exact `f32`; pinned by
/// `tests::uniform_is_the_top_24_bits_of_next_u32`, so the learner's numbers do not depend on
/// `rand`'s version).
#[inline]
pub(crate) fn uniform<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    rng.random::<f32>()
}

/// Upper bound on the rejection loop of the polar method. The probability of a rejection is
/// 1 − π/4 ≈ 0.215, so 64 rejections in a row happen with probability < 10⁻⁴²; if they ever
/// did, the pair (0, 0) is returned (the mean action) instead of looping on.
const POLAR_MAX_TRIES: u32 = 64;

/// Two independent standard normal samples (Marsaglia's polar method).
pub(crate) fn standard_normal_pair<R: Rng + ?Sized>(rng: &mut R) -> (f32, f32) {
    for _ in 0..POLAR_MAX_TRIES {
        let u = 2.0 * uniform(rng) - 1.0;
        let v = 2.0 * uniform(rng) - 1.0;
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            let m = sqrt(-2.0 * ln(s) / s);
            return (u * m, v * m);
        }
    }
    (0.0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro128PlusPlus;

    /// `uniform` is bit for bit `(next_u32() >> 8) · 2⁻²⁴`, the conversion the learner's
    /// figures were made with.
    #[test]
    fn uniform_is_the_top_24_bits_of_next_u32() {
        let mut a = Xoshiro128PlusPlus::seed_from_u64(3);
        let mut b = a.clone();
        for _ in 0..100_000 {
            let want = (b.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0);
            assert_eq!(uniform(&mut a).to_bits(), want.to_bits());
        }
    }

    /// The accuracy figures stated in the module header, measured on dense grids.
    #[test]
    fn accuracy_of_micromath_is_as_stated() {
        let mut max_exp = 0.0f64;
        let mut x = -30.0f32;
        while x <= 30.0 {
            let rel = ((exp(x) as f64) - (x as f64).exp()).abs() / (x as f64).exp();
            max_exp = max_exp.max(rel);
            x += 0.001;
        }
        assert!(max_exp <= 2.5e-3, "exp max rel error {max_exp}");

        let mut max_ln = 0.0f64;
        let mut x = 1e-6f32;
        while x <= 1e6 {
            max_ln = max_ln.max(((ln(x) as f64) - (x as f64).ln()).abs());
            x *= 1.0001;
        }
        assert!(max_ln <= 2e-4, "ln max abs error {max_ln}");

        let mut max_sqrt = 0.0f64;
        let mut x = 1e-6f32;
        while x <= 1e6 {
            let t = (x as f64).sqrt();
            max_sqrt = max_sqrt.max(((sqrt(x) as f64) - t).abs() / t);
            x *= 1.0001;
        }
        assert!(max_sqrt <= 2e-6, "sqrt max rel error {max_sqrt}");
        assert_eq!(sqrt(0.0), 0.0);
        assert!(sqrt(-1.0).is_nan());
    }

    /// Mean, variance and tail mass of 200 000 samples against N(0, 1), with tolerances of
    /// about five standard errors.
    #[test]
    fn polar_samples_are_standard_normal() {
        let mut rng = Xoshiro128PlusPlus::seed_from_u64(7);
        let n = 100_000;
        let (mut sum, mut sum2, mut beyond_2) = (0.0f64, 0.0f64, 0u32);
        for _ in 0..n {
            let (a, b) = standard_normal_pair(&mut rng);
            for z in [a as f64, b as f64] {
                sum += z;
                sum2 += z * z;
                if z.abs() > 2.0 {
                    beyond_2 += 1;
                }
            }
        }
        let m = sum / (2 * n) as f64;
        let var = sum2 / (2 * n) as f64 - m * m;
        let tail = beyond_2 as f64 / (2 * n) as f64;
        assert!(m.abs() < 0.012, "mean {m}");
        assert!((var - 1.0).abs() < 0.016, "variance {var}");
        // P(|Z| > 2) = 0.0455
        assert!((tail - 0.0455).abs() < 0.0025, "tail {tail}");
    }
}
