//! Eigenvalues of small real nonsymmetric matrices: balancing, reduction to upper Hessenberg
//! form by stabilised elementary similarity transforms, and the Francis double-shift QR
//! iteration with exceptional shifts (the EISPACK `balanc`/`elmhes`/`hqr` sequence).
//!
//! The p-method calls this once per speed on matrices of order at most
//! [`MAX_ORDER`], so everything works in place on caller-provided row-major buffers and
//! allocates nothing. Unlike a Schur decomposition that stops only on convergence, the QR
//! iteration here has an iteration limit and reports failure instead of looping.

use nalgebra::{Complex, DMatrix};
use std::fmt;

/// Largest matrix order the fixed-size helpers accept.
pub const MAX_ORDER: usize = 16;

/// Iterations allowed per eigenvalue before giving up (EISPACK uses 30).
const MAX_ITERATIONS: usize = 60;

/// The QR iteration did not converge, or the input is unusable.
#[derive(Debug, Clone, PartialEq)]
pub enum EigenError {
    /// No convergence after the iteration limit while isolating eigenvalue `index`.
    NoConvergence { index: usize },
    /// The matrix holds a NaN or an infinity.
    NotFinite,
    /// The buffers do not match the order.
    BadShape { order: usize, len: usize },
}

impl fmt::Display for EigenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EigenError::NoConvergence { index } => write!(
                f,
                "QR iteration did not converge for eigenvalue {index} within \
                 {MAX_ITERATIONS} iterations"
            ),
            EigenError::NotFinite => f.write_str("the matrix has a non-finite entry"),
            EigenError::BadShape { order, len } => write!(
                f,
                "a matrix of order {order} needs {} entries, got {len}",
                order * order
            ),
        }
    }
}

impl std::error::Error for EigenError {}

/// Balances `a` (row-major, order `n`) in place by diagonal similarity with powers of two, so
/// that rows and columns have comparable norms (EISPACK `balanc` without permutations).
pub fn balance(a: &mut [f64], n: usize) {
    const RADIX: f64 = 2.0;
    let sqrdx = RADIX * RADIX;
    let mut done = false;
    let mut sweeps = 0;
    while !done && sweeps < 100 {
        sweeps += 1;
        done = true;
        for i in 0..n {
            let (mut r, mut c) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += a[j * n + i].abs();
                    r += a[i * n + j].abs();
                }
            }
            if c != 0.0 && r != 0.0 {
                let mut g = r / RADIX;
                let mut f = 1.0;
                let s = c + r;
                while c < g {
                    f *= RADIX;
                    c *= sqrdx;
                }
                g = r * RADIX;
                while c > g {
                    f /= RADIX;
                    c /= sqrdx;
                }
                if (c + r) / f < 0.95 * s {
                    done = false;
                    let g = 1.0 / f;
                    for j in 0..n {
                        a[i * n + j] *= g;
                    }
                    for j in 0..n {
                        a[j * n + i] *= f;
                    }
                }
            }
        }
    }
}

/// Reduces `a` (row-major, order `n`) to upper Hessenberg form in place by Gaussian
/// elimination with partial pivoting (EISPACK `elmhes`); entries below the subdiagonal are
/// set to zero.
pub fn hessenberg(a: &mut [f64], n: usize) {
    for m in 1..n.saturating_sub(1) {
        let mut x = 0.0;
        let mut piv = m;
        for j in m..n {
            if a[j * n + m - 1].abs() > f64::abs(x) {
                x = a[j * n + m - 1];
                piv = j;
            }
        }
        if piv != m {
            for j in (m - 1)..n {
                a.swap(piv * n + j, m * n + j);
            }
            for j in 0..n {
                a.swap(j * n + piv, j * n + m);
            }
        }
        if x != 0.0 {
            for i in (m + 1)..n {
                let mut y = a[i * n + m - 1];
                if y != 0.0 {
                    y /= x;
                    a[i * n + m - 1] = 0.0;
                    for j in m..n {
                        a[i * n + j] -= y * a[m * n + j];
                    }
                    for j in 0..n {
                        a[j * n + m] += y * a[j * n + i];
                    }
                }
            }
        }
    }
}

/// Eigenvalues of an upper Hessenberg matrix `a` (row-major, order `n`, destroyed) by the
/// Francis double-shift QR iteration (EISPACK `hqr`). Writes them to `out[..n]`; complex
/// eigenvalues come in adjacent conjugate pairs, the one with positive imaginary part first.
pub fn hqr(a: &mut [f64], n: usize, out: &mut [Complex<f64>]) -> Result<(), EigenError> {
    let idx = |i: usize, j: usize| i * n + j;
    let eps = f64::EPSILON;
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            anorm += a[idx(i, j)].abs();
        }
    }
    let mut nn = n as isize - 1;
    let mut t = 0.0;
    while nn >= 0 {
        let mut its = 0;
        let mut l: isize;
        loop {
            // Look for a single small subdiagonal element.
            l = nn;
            while l > 0 {
                let (lu, lm) = (l as usize, l as usize - 1);
                let mut s = a[idx(lm, lm)].abs() + a[idx(lu, lu)].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[idx(lu, lm)].abs() <= eps * s {
                    a[idx(lu, lm)] = 0.0;
                    break;
                }
                l -= 1;
            }
            let nu = nn as usize;
            let mut x = a[idx(nu, nu)];
            if l == nn {
                // One root found.
                out[nu] = Complex::new(x + t, 0.0);
                nn -= 1;
            } else {
                let y = a[idx(nu - 1, nu - 1)];
                let w = a[idx(nu, nu - 1)] * a[idx(nu - 1, nu)];
                if l == nn - 1 {
                    // Two roots found.
                    let p = 0.5 * (y - x);
                    let q = p * p + w;
                    let z = q.abs().sqrt();
                    x += t;
                    if q >= 0.0 {
                        let z = p + z.copysign(p);
                        out[nu - 1] = Complex::new(x + z, 0.0);
                        out[nu] = Complex::new(if z != 0.0 { x - w / z } else { x + z }, 0.0);
                    } else {
                        out[nu - 1] = Complex::new(x + p, z);
                        out[nu] = Complex::new(x + p, -z);
                    }
                    nn -= 2;
                } else {
                    if its == MAX_ITERATIONS {
                        return Err(EigenError::NoConvergence { index: nu });
                    }
                    let (mut x, mut y, mut w) = (x, y, w);
                    if its % 10 == 0 && its > 0 {
                        // Exceptional shift.
                        t += x;
                        for i in 0..=nu {
                            a[idx(i, i)] -= x;
                        }
                        let s = a[idx(nu, nu - 1)].abs() + a[idx(nu - 1, nu - 2)].abs();
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    let lu = l as usize;
                    // Form shift and look for two consecutive small subdiagonal elements.
                    let mut m = nu - 2;
                    let (mut p, mut q, mut r);
                    loop {
                        let z = a[idx(m, m)];
                        let rr = x - z;
                        let ss = y - z;
                        p = (rr * ss - w) / a[idx(m + 1, m)] + a[idx(m, m + 1)];
                        q = a[idx(m + 1, m + 1)] - z - rr - ss;
                        r = a[idx(m + 2, m + 1)];
                        let s = p.abs() + q.abs() + r.abs();
                        p /= s;
                        q /= s;
                        r /= s;
                        if m == lu {
                            break;
                        }
                        let u = a[idx(m, m - 1)].abs() * (q.abs() + r.abs());
                        let v = p.abs()
                            * (a[idx(m - 1, m - 1)].abs() + z.abs() + a[idx(m + 1, m + 1)].abs());
                        if u <= eps * v {
                            break;
                        }
                        m -= 1;
                    }
                    for i in m..nu - 1 {
                        a[idx(i + 2, i)] = 0.0;
                        if i != m {
                            a[idx(i + 2, i - 1)] = 0.0;
                        }
                    }
                    // Double QR step on rows l..nn and columns m..nn.
                    for k in m..nu {
                        if k != m {
                            p = a[idx(k, k - 1)];
                            q = a[idx(k + 1, k - 1)];
                            r = if k + 1 != nu {
                                a[idx(k + 2, k - 1)]
                            } else {
                                0.0
                            };
                            x = p.abs() + q.abs() + r.abs();
                            if x != 0.0 {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        let s = (p * p + q * q + r * r).sqrt().copysign(p);
                        if s != 0.0 {
                            if k == m {
                                if lu != m {
                                    a[idx(k, k - 1)] = -a[idx(k, k - 1)];
                                }
                            } else {
                                a[idx(k, k - 1)] = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            let z = r / s;
                            q /= p;
                            r /= p;
                            for j in k..=nu {
                                let mut pp = a[idx(k, j)] + q * a[idx(k + 1, j)];
                                if k + 1 != nu {
                                    pp += r * a[idx(k + 2, j)];
                                    a[idx(k + 2, j)] -= pp * z;
                                }
                                a[idx(k + 1, j)] -= pp * y;
                                a[idx(k, j)] -= pp * x;
                            }
                            let mmin = if nu < k + 3 { nu } else { k + 3 };
                            for i in lu..=mmin {
                                let mut pp = x * a[idx(i, k)] + y * a[idx(i, k + 1)];
                                if k + 1 != nu {
                                    pp += z * a[idx(i, k + 2)];
                                    a[idx(i, k + 2)] -= pp * r;
                                }
                                a[idx(i, k + 1)] -= pp * q;
                                a[idx(i, k)] -= pp;
                            }
                        }
                    }
                }
            }
            if l + 1 >= nn {
                break;
            }
        }
    }
    Ok(())
}

/// Eigenvalues of the row-major matrix `a` of order `n` (destroyed), written to `out[..n]`.
/// Complex eigenvalues come in adjacent conjugate pairs, positive imaginary part first.
pub fn eigenvalues_in_place(
    a: &mut [f64],
    n: usize,
    out: &mut [Complex<f64>],
) -> Result<(), EigenError> {
    if a.len() < n * n || out.len() < n {
        return Err(EigenError::BadShape {
            order: n,
            len: a.len(),
        });
    }
    let a = &mut a[..n * n];
    if a.iter().any(|v| !v.is_finite()) {
        return Err(EigenError::NotFinite);
    }
    balance(a, n);
    hessenberg(a, n);
    hqr(a, n, out)
}

/// Eigenvalues of a square matrix (any order), in no particular order.
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, EigenError> {
    let n = m.nrows();
    if m.ncols() != n {
        return Err(EigenError::BadShape {
            order: n,
            len: m.len(),
        });
    }
    let mut a: Vec<f64> = m.transpose().as_slice().to_vec(); // row-major
    let mut out = vec![Complex::new(0.0, 0.0); n];
    eigenvalues_in_place(&mut a, n, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sorts by real part, then imaginary part, for comparison.
    fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    fn assert_close(got: &[Complex<f64>], want: &[Complex<f64>], tol: f64) {
        let (g, w) = (sorted(got.to_vec()), sorted(want.to_vec()));
        assert_eq!(g.len(), w.len());
        for (a, b) in g.iter().zip(&w) {
            assert!((a - b).norm() <= tol, "got {g:?}\nwant {w:?}");
        }
    }

    /// Companion matrix of the monic polynomial with the given roots.
    fn companion(roots: &[Complex<f64>]) -> DMatrix<f64> {
        let mut coef = vec![Complex::new(1.0, 0.0)];
        for r in roots {
            let mut next = vec![Complex::new(0.0, 0.0); coef.len() + 1];
            for (i, c) in coef.iter().enumerate() {
                next[i] += c;
                next[i + 1] -= c * r;
            }
            coef = next;
        }
        let n = roots.len();
        let mut m = DMatrix::zeros(n, n);
        for j in 0..n {
            m[(0, j)] = -coef[j + 1].re;
        }
        for i in 1..n {
            m[(i, i - 1)] = 1.0;
        }
        m
    }

    fn c(re: f64, im: f64) -> Complex<f64> {
        Complex::new(re, im)
    }

    #[test]
    fn diagonal_and_triangular() {
        let m = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 5.0, 0.0, -3.0, 4.0, 0.0, 0.0, 7.0]);
        assert_close(
            &eigenvalues(&m).unwrap(),
            &[c(2.0, 0.0), c(-3.0, 0.0), c(7.0, 0.0)],
            1e-12,
        );
        let one = DMatrix::from_row_slice(1, 1, &[4.5]);
        assert_close(&eigenvalues(&one).unwrap(), &[c(4.5, 0.0)], 0.0);
        assert!(eigenvalues(&DMatrix::zeros(0, 0)).unwrap().is_empty());
    }

    #[test]
    fn rotation_has_imaginary_pair() {
        let m = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]);
        let e = eigenvalues(&m).unwrap();
        assert_close(&e, &[c(0.0, 2.0), c(0.0, -2.0)], 1e-14);
        assert!(e[0].im > 0.0, "positive imaginary part first: {e:?}");
    }

    #[test]
    fn companion_matrices_give_their_roots() {
        let roots = [
            c(-1.0, 3.0),
            c(-1.0, -3.0),
            c(0.5, 0.0),
            c(-2.0, 0.0),
            c(0.1, 1.2),
            c(0.1, -1.2),
            c(4.0, 0.0),
        ];
        let e = eigenvalues(&companion(&roots)).unwrap();
        assert_close(&e, &roots, 1e-9);
    }

    #[test]
    fn similarity_transform_of_known_spectrum() {
        // Block-diagonal with known eigenvalues, hidden by a dense similarity S D S^-1.
        let n = 10;
        let mut d = DMatrix::zeros(n, n);
        let mut want = Vec::new();
        for k in 0..4 {
            let (re, im) = (-0.1 * k as f64, 1.0 + k as f64);
            let i = 2 * k;
            d[(i, i)] = re;
            d[(i, i + 1)] = im;
            d[(i + 1, i)] = -im;
            d[(i + 1, i + 1)] = re;
            want.push(c(re, im));
            want.push(c(re, -im));
        }
        d[(8, 8)] = -5.0;
        d[(9, 9)] = -50.0;
        want.push(c(-5.0, 0.0));
        want.push(c(-50.0, 0.0));
        let s = DMatrix::from_fn(n, n, |i, j| {
            ((i * 7 + j * 13) % 11) as f64 / 11.0 + if i == j { 2.0 } else { 0.0 }
        });
        let m = &s * &d * s.clone().try_inverse().unwrap();
        assert_close(&eigenvalues(&m).unwrap(), &want, 1e-9);
    }

    #[test]
    fn defective_jordan_block_is_handled() {
        // Double eigenvalue 1 with one eigenvector, plus an imaginary pair: rounding perturbs
        // the double root by about sqrt(eps).
        let m = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, -3.0, 0.0,
            ],
        );
        let e = eigenvalues(&m).unwrap();
        assert_close(
            &e,
            &[c(1.0, 0.0), c(1.0, 0.0), c(0.0, 3.0), c(0.0, -3.0)],
            1e-7,
        );
    }

    #[test]
    fn agrees_with_nalgebra_on_pseudorandom_matrices() {
        let mut seed: u64 = 12345;
        let mut rand = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in [2, 3, 5, 8, 12, 16] {
            let m = DMatrix::from_fn(n, n, |_, _| rand());
            let ours = eigenvalues(&m).unwrap();
            let schur = nalgebra::Schur::try_new(m.clone(), 1e-14, 10_000).expect("converges");
            let theirs: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
            assert_close(&ours, &theirs, 1e-9);
            // Trace and determinant checks.
            let tr: f64 = ours.iter().map(|z| z.re).sum();
            assert!((tr - m.trace()).abs() < 1e-10);
            let det = ours.iter().fold(c(1.0, 0.0), |acc, z| acc * z);
            assert!((det.re - m.determinant()).abs() < 1e-10 * (1.0 + det.norm()));
        }
    }

    #[test]
    fn badly_scaled_matrix_is_balanced() {
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 1e6, 0.0, 1e-6, 2.0, 1e-8, 0.0, 1e8, 3.0]);
        let e = eigenvalues(&m).unwrap();
        // Characteristic polynomial check: det(A - z I) ~ 0 relative to the scale.
        for z in e {
            let a = m.map(|v| c(v, 0.0)) - DMatrix::<Complex<f64>>::identity(3, 3) * z;
            let det = a.determinant();
            assert!(det.norm() < 1e-8, "{z}: det {det}");
        }
    }

    #[test]
    fn rejects_bad_input() {
        let mut m = DMatrix::zeros(2, 2);
        m[(0, 1)] = f64::NAN;
        assert_eq!(eigenvalues(&m), Err(EigenError::NotFinite));
        let r = DMatrix::<f64>::zeros(2, 3);
        assert!(matches!(eigenvalues(&r), Err(EigenError::BadShape { .. })));
    }
}
