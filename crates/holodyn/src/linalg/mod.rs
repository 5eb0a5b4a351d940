//! Small dense linear algebra for the per-step paths, all allocation-free:
//! matrix–vector products on nalgebra's dynamic matrices (column-major) and
//! a Cholesky factorisation and solve for symmetric positive-definite
//! matrices (the mass matrix, the contact's Schur complement), a Gaussian
//! elimination for the m×m systems (m ≤ 6) of the force loop,
//! and the Householder reflection of the rank-revealing QR behind the base
//! parameters and least-squares identification; in [`dense`], the n × n
//! kernels of the constraint layer (LU, products, fixed-size inverses, the
//! Householder QR of the null space, row selection); in [`sym4`], the
//! smallest eigenvalue of a symmetric 4×4 (cyclic Jacobi; one matrix, or a
//! batch in lockstep).
//! (nalgebra's own dynamic products allocate packing buffers, its fixed-size
//! routines need the size at compile time.)

use nalgebra::DMatrix;

mod dense;
pub(crate) use dense::*;
mod sym4;
pub use sym4::{sym4_min_eigenvalue, sym4_min_eigenvalues, sym4_min_eigenvalues_with};

/// out = A x. Matrices of 2–7 rows (every J_a, J_c, J_c⁻¹) go through
/// [`mat_vec_fixed`]: the same sums in the same order, so the same bits.
#[inline]
pub fn mat_vec(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let r = a.nrows();
    debug_assert!(a.ncols() == x.len() && out.len() == r);
    match r {
        6 => return mat_vec_fixed::<6>(a, x, out),
        7 => return mat_vec_fixed::<7>(a, x, out),
        3 => return mat_vec_fixed::<3>(a, x, out),
        2 => return mat_vec_fixed::<2>(a, x, out),
        5 => return mat_vec_fixed::<5>(a, x, out),
        4 => return mat_vec_fixed::<4>(a, x, out),
        _ => {}
    }
    mat_vec_dyn(a, x, out)
}

/// [`mat_vec`] for any size.
fn mat_vec_dyn(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let r = a.nrows();
    out.fill(0.0);
    for (c, col) in a.as_slice().chunks_exact(r).enumerate() {
        let xc = x[c];
        for (o, v) in out.iter_mut().zip(col) {
            *o += v * xc;
        }
    }
}

/// [`mat_vec`] with columns of a fixed length N: out = Σ_c A[:, c] x_c,
/// accumulated from zero column by column as there, on a stack vector.
#[inline]
fn mat_vec_fixed<const N: usize>(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let mut acc = [0.0f64; N];
    for (col, &xc) in a.as_slice().chunks_exact(N).zip(x) {
        let col: &[f64; N] = col.try_into().expect("N rows");
        for (o, v) in acc.iter_mut().zip(col) {
            *o += v * xc;
        }
    }
    out.copy_from_slice(&acc);
}

/// out = Aᵀ x.
#[inline]
pub fn mat_t_vec(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    mat_t_vec_add(a, x, out);
}

/// out += Aᵀ x.
#[inline]
pub fn mat_t_vec_add(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let r = a.nrows();
    debug_assert!(r == x.len() && out.len() == a.ncols());
    for (o, col) in out.iter_mut().zip(a.as_slice().chunks_exact(r)) {
        let mut s = 0.0;
        for (v, xi) in col.iter().zip(x) {
            s += v * xi;
        }
        *o += s;
    }
}

/// Solves A x = b in place (x holds b on entry) by Gaussian elimination with
/// partial pivoting; A is overwritten. `Err(c)`: no usable pivot in column c.
pub fn solve_small_in_place(a: &mut DMatrix<f64>, x: &mut [f64]) -> Result<(), usize> {
    let m = x.len();
    for c in 0..m {
        let mut p = c;
        for r in c + 1..m {
            if a[(r, c)].abs() > a[(p, c)].abs() {
                p = r;
            }
        }
        if !(a[(p, c)].abs() > 1e-300) || !a[(p, c)].is_finite() {
            return Err(c);
        }
        if p != c {
            a.swap_rows(p, c);
            x.swap(p, c);
        }
        for r in c + 1..m {
            let l = a[(r, c)] / a[(c, c)];
            for k in c..m {
                a[(r, k)] -= l * a[(c, k)];
            }
            x[r] -= l * x[c];
        }
    }
    for c in (0..m).rev() {
        let mut s = x[c];
        for k in c + 1..m {
            s -= a[(c, k)] * x[k];
        }
        x[c] = s / a[(c, c)];
    }
    Ok(())
}

/// det(A) by Gaussian elimination with partial pivoting; A is overwritten
/// (left as it was for the sizes 2–7).
pub fn det_in_place(a: &mut DMatrix<f64>) -> f64 {
    match a.nrows() {
        6 => return det_fixed::<6>(a),
        7 => return det_fixed::<7>(a),
        3 => return det_fixed::<3>(a),
        2 => return det_fixed::<2>(a),
        5 => return det_fixed::<5>(a),
        4 => return det_fixed::<4>(a),
        _ => {}
    }
    det_dyn(a)
}

/// [`det_in_place`] for a fixed size: the same eliminations in the same order
/// on a stack copy (the same determinant, bit for bit; `a` is left as it was).
fn det_fixed<const N: usize>(a: &DMatrix<f64>) -> f64 {
    // m[c][r] = a[(r, c)]
    let mut m = [[0.0f64; N]; N];
    for (col, src) in m.iter_mut().zip(a.as_slice().chunks_exact(N)) {
        col.copy_from_slice(src);
    }
    let mut det = 1.0;
    for c in 0..N {
        let mut p = c;
        for r in c + 1..N {
            if m[c][r].abs() > m[c][p].abs() {
                p = r;
            }
        }
        let piv = m[c][p];
        if piv == 0.0 || !piv.is_finite() {
            return if piv == 0.0 { 0.0 } else { f64::NAN };
        }
        if p != c {
            for col in m.iter_mut() {
                col.swap(p, c);
            }
            det = -det;
        }
        det *= piv;
        for r in c + 1..N {
            let l = m[c][r] / piv;
            for col in m.iter_mut().skip(c) {
                col[r] -= l * col[c];
            }
        }
    }
    det
}

fn det_dyn(a: &mut DMatrix<f64>) -> f64 {
    let n = a.nrows();
    let mut det = 1.0;
    for c in 0..n {
        let mut p = c;
        for r in c + 1..n {
            if a[(r, c)].abs() > a[(p, c)].abs() {
                p = r;
            }
        }
        let piv = a[(p, c)];
        if piv == 0.0 || !piv.is_finite() {
            return if piv == 0.0 { 0.0 } else { f64::NAN };
        }
        if p != c {
            a.swap_rows(p, c);
            det = -det;
        }
        det *= piv;
        for r in c + 1..n {
            let l = a[(r, c)] / piv;
            for k in c..n {
                a[(r, k)] -= l * a[(c, k)];
            }
        }
    }
    det
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_match_nalgebra() {
        let a = DMatrix::from_fn(3, 4, |i, j| (i as f64 + 1.0) * 0.3 - j as f64 * 0.7 + (i * j) as f64);
        let x = [0.5, -1.0, 2.0, 0.25];
        let mut out = [0.0; 3];
        mat_vec(&a, &x, &mut out);
        let want = &a * nalgebra::DVector::from_row_slice(&x);
        for i in 0..3 {
            assert!((out[i] - want[i]).abs() < 1e-14);
        }
        let y = [1.0, -2.0, 0.5];
        let mut out = [1.0; 4];
        mat_t_vec_add(&a, &y, &mut out);
        let want = a.transpose() * nalgebra::DVector::from_row_slice(&y);
        for j in 0..4 {
            assert!((out[j] - 1.0 - want[j]).abs() < 1e-14);
        }
    }

    /// The fixed-size A x is the general loop, bit for bit (rows 2–7, any
    /// column count, with exact zeros and negative zeros in A and x).
    #[test]
    fn fixed_size_mat_vec_is_the_general_one_bitwise() {
        let mut rng = crate::prng::SplitMix64::new(11);
        for r in 2..=7 {
            for c in [1, 2, r, 7, 9] {
                let a = DMatrix::from_fn(r, c, |i, j| match (i + 2 * j) % 7 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => rng.uniform(-2.0, 2.0),
                });
                let x: Vec<f64> = (0..c)
                    .map(|j| if j == 1 { -0.0 } else { rng.uniform(-1.0, 1.0) })
                    .collect();
                let (mut got, mut want) = (vec![9.0; r], vec![9.0; r]);
                mat_vec(&a, &x, &mut got);
                mat_vec_dyn(&a, &x, &mut want);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{r} x {c}");
            }
        }
    }

    /// The fixed-size solves are the general loop, bit for bit, and solve
    /// L Lᵀ x = b (residual at rounding level).
    #[test]
    fn fixed_size_cholesky_solve_is_the_general_one_bitwise() {
        let mut rng = crate::prng::SplitMix64::new(11);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 1..=8 {
            for _ in 0..20 {
                let b = DMatrix::from_fn(n, n, |_, _| rnd());
                let a = &b * b.transpose() + DMatrix::identity(n, n) * 0.1;
                let mut l = a.clone();
                cholesky_in_place(&mut l).unwrap();
                let rhs: Vec<f64> = (0..n).map(|_| rnd()).collect();
                let (mut fast, mut general) = (rhs.clone(), rhs.clone());
                cholesky_solve_in_place(&l, &mut fast);
                cholesky_solve_dyn(&l, &mut general);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&general), "n = {n}");
                let r = &a * nalgebra::DVector::from_column_slice(&fast) - nalgebra::DVector::from_column_slice(&rhs);
                assert!(
                    r.norm() < 1e-12 * (1.0 + a.norm() * nalgebra::DVector::from_column_slice(&fast).norm()),
                    "n = {n}"
                );
            }
        }
    }

    /// The fixed-size Cholesky is the general loop, bit for bit, on
    /// positive-definite matrices and on failing ones (same pivot, same
    /// partial factor).
    #[test]
    fn fixed_size_cholesky_is_the_general_one_bitwise() {
        let mut rng = crate::prng::SplitMix64::new(7);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 2..=7 {
            for trial in 0..20 {
                let b = DMatrix::from_fn(n, n, |_, _| rnd());
                let mut a = &b * b.transpose();
                if trial % 4 == 3 {
                    // indefinite: fails at some pivot
                    a[(n - 1, n - 1)] -= 10.0;
                }
                let (mut x, mut y) = (a.clone(), a.clone());
                let (rx, ry) = (cholesky_in_place(&mut x), cholesky_dyn(&mut y));
                assert_eq!(rx, ry, "n = {n}");
                assert_eq!(x.as_slice(), y.as_slice(), "n = {n}");
                if trial % 4 != 3 {
                    assert!(rx.is_ok());
                }
            }
        }
    }

    /// The factor and the solve (reciprocal diagonals, multiplications on
    /// the chains) agree with nalgebra's Cholesky to a few ε, relative.
    #[test]
    fn cholesky_matches_nalgebra() {
        let mut rng = crate::prng::SplitMix64::new(5);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 1..=9 {
            for _ in 0..10 {
                let b = DMatrix::from_fn(n, n, |_, _| rnd());
                let a = &b * b.transpose() + DMatrix::identity(n, n) * 0.5;
                let want = nalgebra::Cholesky::new(a.clone()).unwrap();
                let mut l = a.clone();
                cholesky_in_place(&mut l).unwrap();
                let lw = want.l();
                for j in 0..n {
                    for i in j..n {
                        assert!(
                            (l[(i, j)] - lw[(i, j)]).abs() <= 8.0 * f64::EPSILON * lw.amax(),
                            "n = {n}"
                        );
                    }
                }
                let rhs = nalgebra::DVector::from_fn(n, |_, _| rnd());
                let xw = want.solve(&rhs);
                let mut x = rhs.as_slice().to_vec();
                cholesky_solve_in_place(&l, &mut x);
                for i in 0..n {
                    assert!((x[i] - xw[i]).abs() <= 64.0 * f64::EPSILON * xw.amax(), "n = {n}");
                }
            }
        }
    }

    /// A matrix that is not positive definite is refused at its first
    /// non-positive pivot with that pivot's value, for every size: with
    /// A = L₀L₀ᵀ − 2 e_j e_jᵀ (L₀ unit lower, ones below the diagonal, all
    /// exact) the factor is exact up to column j, whose pivot is exactly −1.
    #[test]
    fn cholesky_refuses_at_the_first_bad_pivot() {
        for n in 1..=9 {
            let l0 = DMatrix::from_fn(n, n, |i, j| if i >= j { 1.0 } else { 0.0 });
            for j in 0..n {
                let mut a = &l0 * l0.transpose();
                a[(j, j)] -= 2.0;
                let (mut x, mut y) = (a.clone(), a.clone());
                assert_eq!(cholesky_in_place(&mut x), Err((j, -1.0)), "n = {n}, j = {j}");
                assert_eq!(cholesky_dyn(&mut y), Err((j, -1.0)), "n = {n}, j = {j}");
                let mut z = a.clone();
                z[(j, j)] = f64::NAN;
                assert!(matches!(cholesky_in_place(&mut z), Err((jj, d)) if jj == j && d.is_nan()));
            }
        }
    }

    #[test]
    fn fixed_size_determinant_is_the_general_one_bitwise() {
        let mut rng = crate::prng::SplitMix64::new(3);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 2..=7 {
            for trial in 0..10 {
                let mut a = DMatrix::from_fn(n, n, |_, _| rnd());
                if trial == 9 {
                    // exactly singular: two equal rows
                    let r = a.row(0).into_owned();
                    a.row_mut(n - 1).copy_from(&r);
                }
                let (d, want) = (det_in_place(&mut a.clone()), det_dyn(&mut a.clone()));
                assert_eq!(d.to_bits(), want.to_bits(), "n = {n}");
                assert!((d - a.determinant()).abs() < 1e-12, "n = {n}");
            }
        }
    }

    #[test]
    fn determinant_with_pivoting() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0]);
        assert!((det_in_place(&mut a.clone()) - a.determinant()).abs() < 1e-14);
        let s = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        assert_eq!(det_in_place(&mut s.clone()), 0.0);
    }

    #[test]
    fn solve_needs_pivoting_and_reports_singular() {
        // a zero leading entry: fails without pivoting
        let a0 = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0]);
        let b = [3.0, 2.0, 5.0];
        let mut a = a0.clone();
        let mut x = b;
        solve_small_in_place(&mut a, &mut x).unwrap();
        let r = &a0 * nalgebra::DVector::from_row_slice(&x);
        for i in 0..3 {
            assert!((r[i] - b[i]).abs() < 1e-14, "{r}");
        }
        let mut s = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        assert_eq!(solve_small_in_place(&mut s, &mut [1.0, 1.0]), Err(1));
    }
}

/// One Householder reflection (Golub & Van Loan, Matrix Computations, §5.1.2):
/// reflects column k of `a` (rows k..m) onto α e_k, applies the same
/// reflection to columns `from..`, and leaves R_kk = α in a[(k, k)] with
/// zeros below it. A zero column is left as it is.
pub fn householder_step(a: &mut DMatrix<f64>, k: usize, from: usize) {
    let (m, p) = a.shape();
    let norm = (k..m).map(|i| a[(i, k)] * a[(i, k)]).sum::<f64>().sqrt();
    if norm == 0.0 {
        return;
    }
    let alpha = if a[(k, k)] > 0.0 { -norm } else { norm };
    // v = x − α e_k, stored in column k rows k..m
    a[(k, k)] -= alpha;
    let vtv: f64 = (k..m).map(|i| a[(i, k)] * a[(i, k)]).sum();
    if vtv > 0.0 {
        for j in from..p {
            let s: f64 = (k..m).map(|i| a[(i, k)] * a[(i, j)]).sum();
            let f = 2.0 * s / vtv;
            for i in k..m {
                a[(i, j)] -= f * a[(i, k)];
            }
        }
    }
    a[(k, k)] = alpha;
    for i in (k + 1)..m {
        a[(i, k)] = 0.0;
    }
}

/// In-place Cholesky factorisation A = L Lᵀ of a symmetric positive-definite
/// matrix: the lower triangle holds L on return (the upper one is not read).
/// `Err((j, d))`: pivot j is d, not positive and finite. Column j below the
/// diagonal is scaled by one reciprocal 1/L_jj, not divided entry by entry:
/// n − 1 − j independent multiplications instead of as many divisions queued
/// on the divider (which also serves the square roots of the chain).
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> Result<(), (usize, f64)> {
    let n = a.nrows();
    match n {
        6 => return cholesky_fixed::<6>(a),
        7 => return cholesky_fixed::<7>(a),
        3 => return cholesky_fixed::<3>(a),
        2 => return cholesky_fixed::<2>(a),
        5 => return cholesky_fixed::<5>(a),
        4 => return cholesky_fixed::<4>(a),
        _ => {}
    }
    cholesky_dyn(a)
}

/// [`cholesky_in_place`] for any size.
fn cholesky_dyn(a: &mut DMatrix<f64>) -> Result<(), (usize, f64)> {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > 0.0) || !d.is_finite() {
            return Err((j, d));
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        let r = 1.0 / d;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s * r;
        }
    }
    Ok(())
}

/// [`cholesky_in_place`] for a fixed size N (the sizes of the arms and task
/// spaces): the same operations in the same order, on a stack copy whose
/// indexing the compiler resolves, so the same bits; on failure the columns
/// before the failing pivot are left factored, as by the general loop.
fn cholesky_fixed<const N: usize>(a: &mut DMatrix<f64>) -> Result<(), (usize, f64)> {
    // m[c][r] = a[(r, c)] (column-major)
    let mut m = [[0.0f64; N]; N];
    for (col, src) in m.iter_mut().zip(a.as_slice().chunks_exact(N)) {
        col.copy_from_slice(src);
    }
    let mut res = Ok(());
    'outer: for j in 0..N {
        let mut d = m[j][j];
        for k in 0..j {
            d -= m[k][j] * m[k][j];
        }
        if !(d > 0.0) || !d.is_finite() {
            res = Err((j, d));
            break 'outer;
        }
        let d = d.sqrt();
        m[j][j] = d;
        let r = 1.0 / d;
        for i in (j + 1)..N {
            let mut s = m[j][i];
            for k in 0..j {
                s -= m[k][i] * m[k][j];
            }
            m[j][i] = s * r;
        }
    }
    for (dst, col) in a.as_mut_slice().chunks_exact_mut(N).zip(m.iter()) {
        dst.copy_from_slice(col);
    }
    res
}

/// Solves L Lᵀ x = b in place (x holds b on entry) with the factor from
/// [`cholesky_in_place`].
pub fn cholesky_solve_in_place(l: &DMatrix<f64>, x: &mut [f64]) {
    match l.nrows() {
        1 => return cholesky_solve_fixed::<1>(l, x),
        6 => return cholesky_solve_fixed::<6>(l, x),
        7 => return cholesky_solve_fixed::<7>(l, x),
        2 => return cholesky_solve_fixed::<2>(l, x),
        3 => return cholesky_solve_fixed::<3>(l, x),
        5 => return cholesky_solve_fixed::<5>(l, x),
        4 => return cholesky_solve_fixed::<4>(l, x),
        _ => {}
    }
    cholesky_solve_dyn(l, x)
}

/// [`cholesky_solve_in_place`] for a fixed size N: the same operations in
/// the same order as [`cholesky_solve_dyn`] (so the same bits), with indexing
/// the compiler resolves. The plant solves with the n × n factor of M and the
/// m × m one of the contact Schur complement (m = 1 for a surface) at every
/// RK4 stage. The N reciprocals 1/L_ii do not depend on x: they are formed
/// first, side by side, and each substitution step on the serial chain
/// multiplies by one instead of dividing (a division's latency is several
/// multiplications').
#[inline]
fn cholesky_solve_fixed<const N: usize>(l: &DMatrix<f64>, x: &mut [f64]) {
    let (l, x) = (&l.as_slice()[..N * N], &mut x[..N]);
    // l[(i, k)] is l[k * N + i] (column-major)
    let mut r = [0.0f64; N];
    for (i, ri) in r.iter_mut().enumerate() {
        *ri = 1.0 / l[i * N + i];
    }
    for i in 0..N {
        let mut s = x[i];
        for k in 0..i {
            s -= l[k * N + i] * x[k];
        }
        x[i] = s * r[i];
    }
    for i in (0..N).rev() {
        let mut s = x[i];
        for k in (i + 1)..N {
            s -= l[i * N + k] * x[k];
        }
        x[i] = s * r[i];
    }
}

/// [`cholesky_solve_in_place`] for any size: x_i = (b_i − Σ_k L_ik x_k) · (1/L_ii),
/// forward then backward; the reciprocal, independent of x, comes off the
/// serial chain (the fixed sizes form all N of them first, with the same bits).
fn cholesky_solve_dyn(l: &DMatrix<f64>, x: &mut [f64]) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s * (1.0 / l[(i, i)]);
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in (i + 1)..n {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s * (1.0 / l[(i, i)]);
    }
}
