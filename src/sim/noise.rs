//! A small seeded noise generator: xoshiro256** seeded through splitmix64, with standard normal
//! samples by Marsaglia's polar method.
//!
//! Every operation is IEEE-754 basic arithmetic (`+ - * /`, `sqrt`) plus a logarithm written
//! here from the same operations, so a seed gives the same sequence on every run and every
//! platform (no dependence on the platform's `libm`).

/// splitmix64 step: used to spread a seed over the generator state.
#[inline]
fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Natural logarithm of a positive, finite, normal `x`, from basic arithmetic only
/// (exponent split and the atanh series), accurate to a few ulp.
fn ln_portable(x: f64) -> f64 {
    debug_assert!(x > 0.0 && x.is_finite());
    const LN2: f64 = std::f64::consts::LN_2;
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    // mantissa m in [1, 2)
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2 atanh(s), s = (m - 1)/(m + 1), |s| <= 0.1716
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut term = s;
    let mut sum = 0.0;
    let mut k = 1.0;
    // s^2 <= 0.0295: 14 terms reach below 1e-21 relative
    for _ in 0..14 {
        sum += term / k;
        term *= s2;
        k += 2.0;
    }
    2.0 * sum + e as f64 * LN2
}

/// Seeded pseudo-random generator (xoshiro256**) with uniform and standard normal samples.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseGen {
    s: [u64; 4],
    /// The second value of the last polar-method pair, if unused.
    spare: Option<f64>,
}

impl NoiseGen {
    /// A generator whose whole sequence is fixed by `seed`.
    pub fn new(seed: u64) -> NoiseGen {
        let mut x = seed;
        let s = [
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
        ];
        // splitmix64 never yields four zero words from one seed, but guard anyway
        let s = if s == [0; 4] { [1, 0, 0, 0] } else { s };
        NoiseGen { s, spare: None }
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal sample (mean 0, standard deviation 1).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * ln_portable(s) / s).sqrt();
                self.spare = Some(v * f);
                return u * f;
            }
        }
    }

    /// A normal sample with standard deviation `sigma` (exactly zero, without drawing, when
    /// `sigma` is zero, so noiseless channels do not shift the sequence of the others).
    #[inline]
    pub fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            0.0
        } else {
            sigma * self.normal()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn portable_log_matches_std() {
        for &x in &[
            1e-300, 1e-12, 0.001, 0.3, 0.5, 0.7072, 0.999_999, 1.0, 1.5, 2.0, 1e9,
        ] {
            let a = ln_portable(x);
            let b = x.ln();
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1.0),
                "{x}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn splitmix_reference_value() {
        // first output of splitmix64 seeded with 0 (reference implementation by S. Vigna)
        let mut x = 0u64;
        assert_eq!(splitmix64(&mut x), 0xE220_A839_7B1D_CDAF);
    }
}
