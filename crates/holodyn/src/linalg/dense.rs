//! The n × n kernels of the constraint layer (part of [`crate::linalg`]), all
//! allocation-free: an LU factorisation with partial pivoting, P A = L U, in
//! place (L unit lower, U upper, both stored in A; `piv[k]` is the row swapped
//! with row k at step k), its solves, matrix products, and a Householder QR
//! for the null space of a wide J_c. (nalgebra's `gemm`
//! on dynamic matrices goes through `matrixmultiply`, which allocates packing
//! buffers on every call.)

use nalgebra::DMatrix;

/// Factorises `a` in place. Returns `Err(k)` when pivot column k is exactly
/// zero (or not finite); the caller turns that into an error.
pub(crate) fn lu_in_place(a: &mut DMatrix<f64>, piv: &mut [usize]) -> Result<(), usize> {
    let n = a.nrows();
    for k in 0..n {
        let mut p = k;
        let mut best = a[(k, k)].abs();
        for i in (k + 1)..n {
            let v = a[(i, k)].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if !(best > 0.0) || !best.is_finite() {
            return Err(k);
        }
        if p != k {
            for c in 0..n {
                a.swap((k, c), (p, c));
            }
        }
        let d = a[(k, k)];
        for i in (k + 1)..n {
            let l = a[(i, k)] / d;
            a[(i, k)] = l;
            if l != 0.0 {
                for c in (k + 1)..n {
                    let u = a[(k, c)];
                    a[(i, c)] -= l * u;
                }
            }
        }
    }
    Ok(())
}

/// Solves A x = b in place with the factors of [`lu_in_place`].
pub(crate) fn lu_solve(lu: &DMatrix<f64>, piv: &[usize], x: &mut [f64]) {
    let n = lu.nrows();
    for k in 0..n {
        x.swap(k, piv[k]);
    }
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= lu[(i, k)] * x[k];
        }
        x[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in (i + 1)..n {
            s -= lu[(i, k)] * x[k];
        }
        x[i] = s / lu[(i, i)];
    }
}

/// Writes A⁻¹ into `inv` from the factors.
pub(crate) fn lu_inverse(lu: &DMatrix<f64>, piv: &[usize], inv: &mut DMatrix<f64>) {
    let n = lu.nrows();
    inv.fill(0.0);
    for j in 0..n {
        inv[(j, j)] = 1.0;
        let col = &mut inv.as_mut_slice()[j * n..(j + 1) * n];
        lu_solve(lu, piv, col);
    }
}

/// The 1-norm (largest absolute column sum).
pub(crate) fn norm1(a: &DMatrix<f64>) -> f64 {
    match a.nrows() {
        6 => return norm1_fixed::<6>(a),
        7 => return norm1_fixed::<7>(a),
        3 => return norm1_fixed::<3>(a),
        2 => return norm1_fixed::<2>(a),
        _ => {}
    }
    let mut best: f64 = 0.0;
    for col in a.as_slice().chunks_exact(a.nrows().max(1)) {
        let s: f64 = col.iter().map(|v| v.abs()).sum();
        if !(s <= best) {
            best = s;
        }
    }
    best
}

/// [`norm1`] with columns of a fixed length (the same sums, unrolled).
fn norm1_fixed<const N: usize>(a: &DMatrix<f64>) -> f64 {
    let mut best: f64 = 0.0;
    for col in a.as_slice().chunks_exact(N) {
        let col: &[f64; N] = col.try_into().expect("N rows");
        let s: f64 = col.iter().map(|v| v.abs()).sum();
        if !(s <= best) {
            best = s;
        }
    }
    best
}

/// C ← α A B + β C. Square A of size 2, 3 or 6 (every task space), and 4, 5,
/// 7 (the J_ext of common redundant or selected arms), goes through nalgebra's
/// fixed-size, fully unrolled products, one column of B at a time; other
/// shapes through a plain column-major loop.
pub(crate) fn gemm(c: &mut DMatrix<f64>, alpha: f64, a: &DMatrix<f64>, b: &DMatrix<f64>, beta: f64) {
    let (m, kdim, ncols) = (a.nrows(), a.ncols(), b.ncols());
    assert!(kdim == b.nrows() && c.nrows() == m && c.ncols() == ncols);
    match (m, kdim) {
        (6, 6) => fixed_columns::<6, false>(c, alpha, a, b, beta),
        (3, 3) => fixed_columns::<3, false>(c, alpha, a, b, beta),
        (2, 2) => fixed_columns::<2, false>(c, alpha, a, b, beta),
        (7, 7) => fixed_columns::<7, false>(c, alpha, a, b, beta),
        (5, 5) => fixed_columns::<5, false>(c, alpha, a, b, beta),
        (4, 4) => fixed_columns::<4, false>(c, alpha, a, b, beta),
        _ => {
            let (a, b) = (a.as_slice(), b.as_slice());
            for (j, cj) in c.as_mut_slice().chunks_exact_mut(m).enumerate() {
                if beta == 0.0 {
                    cj.fill(0.0);
                } else if beta != 1.0 {
                    cj.iter_mut().for_each(|v| *v *= beta);
                }
                for (k, ak) in a.chunks_exact(m).enumerate() {
                    let s = alpha * b[k + j * kdim];
                    for (ci, ai) in cj.iter_mut().zip(ak) {
                        *ci += s * ai;
                    }
                }
            }
        }
    }
}

/// C ← Aᵀ B.
pub(crate) fn gemm_tn(c: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    let (kdim, m, ncols) = (a.nrows(), a.ncols(), b.ncols());
    assert!(b.nrows() == kdim && c.nrows() == m && c.ncols() == ncols);
    match (m, kdim) {
        (6, 6) => fixed_columns::<6, true>(c, 1.0, a, b, 0.0),
        (3, 3) => fixed_columns::<3, true>(c, 1.0, a, b, 0.0),
        (2, 2) => fixed_columns::<2, true>(c, 1.0, a, b, 0.0),
        (7, 7) => fixed_columns::<7, true>(c, 1.0, a, b, 0.0),
        (5, 5) => fixed_columns::<5, true>(c, 1.0, a, b, 0.0),
        (4, 4) => fixed_columns::<4, true>(c, 1.0, a, b, 0.0),
        _ => {
            let (a, b) = (a.as_slice(), b.as_slice());
            for (cj, bj) in c.as_mut_slice().chunks_exact_mut(m).zip(b.chunks_exact(kdim)) {
                for (ci, ai) in cj.iter_mut().zip(a.chunks_exact(kdim)) {
                    *ci = ai.iter().zip(bj).map(|(x, y)| x * y).sum();
                }
            }
        }
    }
}

/// C ← α op(A) B + β C for a square N×N A (op = transpose when `T`), with
/// stack-allocated fixed-size matrices.
fn fixed_columns<const N: usize, const T: bool>(
    c: &mut DMatrix<f64>,
    alpha: f64,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    beta: f64,
) {
    let a = nalgebra::SMatrix::<f64, N, N>::from_column_slice(a.as_slice());
    let a = if T { a.transpose() } else { a } * alpha;
    for (cj, bj) in c.as_mut_slice().chunks_exact_mut(N).zip(b.as_slice().chunks_exact(N)) {
        let r = a * nalgebra::SVector::<f64, N>::from_column_slice(bj);
        if beta == 0.0 {
            cj.copy_from_slice(r.as_slice());
        } else {
            for (ci, ri) in cj.iter_mut().zip(r.iter()) {
                *ci = beta * *ci + ri;
            }
        }
    }
}

/// A⁻¹ into `inv` for a square A of size 2–7 by Gauss–Jordan elimination
/// with partial (row) pivoting on a stack copy (Higham, *Accuracy and
/// Stability of Numerical Algorithms*, 2nd ed., §14.4), fully unrolled for
/// the fixed size. Returns the sign of det(A) (±1: the product of the pivots'
/// signs and the row swaps' parity), `Some(0.0)` when a pivot is exactly zero
/// (A singular; `inv` is then garbage), `None` for other sizes. At 6×6 about
/// 900 instructions (a third) fewer than nalgebra's `try_inverse`, whose
/// generic LU is not unrolled (callgrind); the result differs from it by
/// rounding only.
pub(crate) fn inverse_fixed(a: &DMatrix<f64>, inv: &mut DMatrix<f64>) -> Option<f64> {
    match a.nrows() {
        6 => Some(gauss_jordan::<6>(a, inv)),
        3 => Some(gauss_jordan::<3>(a, inv)),
        2 => Some(gauss_jordan::<2>(a, inv)),
        7 => Some(gauss_jordan::<7>(a, inv)),
        5 => Some(gauss_jordan::<5>(a, inv)),
        4 => Some(gauss_jordan::<4>(a, inv)),
        _ => None,
    }
}

fn gauss_jordan<const N: usize>(a: &DMatrix<f64>, inv: &mut DMatrix<f64>) -> f64 {
    // m[c][r] = a[(r, c)], overwritten by (P A)⁻¹, P = P_{N−1} ⋯ P₀ the row swaps
    let mut m = [[0.0f64; N]; N];
    for (col, src) in m.iter_mut().zip(a.as_slice().chunks_exact(N)) {
        col.copy_from_slice(src);
    }
    let mut perm = [0usize; N];
    let mut sign = 1.0;
    for k in 0..N {
        let mut p = k;
        for r in k + 1..N {
            if m[k][r].abs() > m[k][p].abs() {
                p = r;
            }
        }
        perm[k] = p;
        if p != k {
            for col in m.iter_mut() {
                col.swap(p, k);
            }
            sign = -sign;
        }
        let piv = m[k][k];
        if piv == 0.0 {
            return 0.0;
        }
        if piv < 0.0 {
            sign = -sign;
        }
        let inv_p = 1.0 / piv;
        // the multipliers; column k becomes e_k, then takes the same update as
        // every other column: row k scaled by 1/piv, the others minus f_r × it
        let mut f = m[k];
        f[k] = 0.0;
        m[k] = [0.0; N];
        m[k][k] = 1.0;
        for col in m.iter_mut() {
            let mk = col[k] * inv_p;
            for (x, fr) in col.iter_mut().zip(f.iter()) {
                *x -= fr * mk;
            }
            col[k] = mk;
        }
    }
    // A⁻¹ = (P A)⁻¹ P_{N−1} ⋯ P₀: undo the row swaps as column swaps, last first
    for k in (0..N).rev() {
        if perm[k] != k {
            m.swap(k, perm[k]);
        }
    }
    for (dst, col) in inv.as_mut_slice().chunks_exact_mut(N).zip(m.iter()) {
        dst.copy_from_slice(col);
    }
    sign
}

/// Householder QR of the n×k matrix `a` (n ≥ k) in place, a = Q [R; 0] with
/// Q = H₀ H₁ ⋯ H_{k−1}, H_j = I − β_j v_j v_jᵀ (Golub & Van Loan, *Matrix
/// Computations*, 4th ed., Alg. 5.1.1 and 5.2.1). On return column j of `a`
/// holds v_j in rows j.. (rows below the diagonal of R are overwritten), `beta[j]`
/// = β_j and `rdiag[j]` = R_jj. Returns the sign of det(Q)·det(R) = det([aᵀ; Q₂ᵀ])
/// (every reflector has determinant −1), or 0 when some R_jj is exactly zero
/// (rank < k). Allocation-free.
pub(crate) fn householder_qr(a: &mut DMatrix<f64>, beta: &mut [f64], rdiag: &mut [f64]) -> f64 {
    assert!(a.nrows() >= a.ncols() && beta.len() == a.ncols() && rdiag.len() == a.ncols());
    match a.nrows() {
        7 => qr_fixed::<7>(a, beta, rdiag),
        5 => qr_fixed::<5>(a, beta, rdiag),
        4 => qr_fixed::<4>(a, beta, rdiag),
        _ => qr_dyn(a, beta, rdiag),
    }
}

fn qr_dyn(a: &mut DMatrix<f64>, beta: &mut [f64], rdiag: &mut [f64]) -> f64 {
    let (n, k) = (a.nrows(), a.ncols());
    let s = a.as_mut_slice();
    let mut sign = 1.0;
    for j in 0..k {
        let (head, tail) = s.split_at_mut((j + 1) * n);
        let v = &mut head[j * n + j..];
        let sigma = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(sigma > 0.0) {
            beta[j] = 0.0;
            rdiag[j] = 0.0;
            sign = 0.0;
            continue;
        }
        let x0 = v[0];
        let alpha = if x0 >= 0.0 { -sigma } else { sigma };
        // v = x − α e₁, vᵀv = 2σ(σ + |x₀|)
        v[0] = x0 - alpha;
        let b = 1.0 / (sigma * (sigma + x0.abs()));
        beta[j] = b;
        rdiag[j] = alpha;
        sign = -sign * alpha.signum();
        for col in tail.chunks_exact_mut(n) {
            let c = &mut col[j..];
            let w = b * v.iter().zip(c.iter()).map(|(p, q)| p * q).sum::<f64>();
            for (ci, vi) in c.iter_mut().zip(v.iter()) {
                *ci -= w * vi;
            }
        }
    }
    sign
}

/// The explicit n × n Q = H₀ ⋯ H_{k−1} of [`householder_qr`] into `q`, by
/// backward accumulation (H_j touches only rows and columns j..n of the
/// partial product). Q₁ = its first k columns spans range(a), Q₂ = the other
/// n − k its orthogonal complement. Allocation-free.
pub(crate) fn householder_q(qr: &DMatrix<f64>, beta: &[f64], q: &mut DMatrix<f64>) {
    let (n, k) = (qr.nrows(), qr.ncols());
    assert!(q.nrows() == n && q.ncols() == n && beta.len() >= k);
    match n {
        7 => q_fixed::<7>(qr, beta, q),
        5 => q_fixed::<5>(qr, beta, q),
        4 => q_fixed::<4>(qr, beta, q),
        _ => q_dyn(qr, beta, q),
    }
}

/// The Householder QR of a small n × k matrix with n fixed: the reflectors
/// are kept as full-length stack vectors (zero above their diagonal entry), so
/// every dot product and update runs over N entries without loop bookkeeping.
/// Same results as [`qr_dyn`] (the padding adds exact zeros).
fn qr_fixed<const N: usize>(a: &mut DMatrix<f64>, beta: &mut [f64], rdiag: &mut [f64]) -> f64 {
    let k = a.ncols();
    let s = a.as_mut_slice();
    let mut cols = [[0.0f64; N]; N];
    for (j, col) in cols.iter_mut().enumerate().take(k) {
        col.copy_from_slice(&s[j * N..(j + 1) * N]);
    }
    let mut sign = 1.0;
    for j in 0..k {
        let mut v = cols[j];
        v[..j].fill(0.0);
        let sigma = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(sigma > 0.0) {
            beta[j] = 0.0;
            rdiag[j] = 0.0;
            sign = 0.0;
            continue;
        }
        let x0 = v[j];
        let alpha = if x0 >= 0.0 { -sigma } else { sigma };
        v[j] = x0 - alpha;
        let b = 1.0 / (sigma * (sigma + x0.abs()));
        beta[j] = b;
        rdiag[j] = alpha;
        sign = -sign * alpha.signum();
        for col in cols.iter_mut().take(k).skip(j + 1) {
            let w = b * v.iter().zip(col.iter()).map(|(p, q)| p * q).sum::<f64>();
            for (ci, vi) in col.iter_mut().zip(v.iter()) {
                *ci -= w * vi;
            }
        }
        cols[j][j..].copy_from_slice(&v[j..]);
    }
    for (j, col) in cols.iter().enumerate().take(k) {
        s[j * N..(j + 1) * N].copy_from_slice(col);
    }
    sign
}

/// [`householder_q`] for a fixed n (see [`qr_fixed`]).
fn q_fixed<const N: usize>(qr: &DMatrix<f64>, beta: &[f64], q: &mut DMatrix<f64>) {
    let k = qr.ncols();
    let src = qr.as_slice();
    let mut vs = [[0.0f64; N]; N];
    for (j, v) in vs.iter_mut().enumerate().take(k) {
        v[j..].copy_from_slice(&src[j * N + j..(j + 1) * N]);
    }
    let mut cols = [[0.0f64; N]; N];
    for (c, col) in cols.iter_mut().enumerate() {
        col[c] = 1.0;
    }
    for j in (0..k).rev() {
        let b = beta[j];
        if b == 0.0 {
            continue;
        }
        let v = &vs[j];
        for col in cols.iter_mut().skip(j) {
            let w = b * v.iter().zip(col.iter()).map(|(p, q)| p * q).sum::<f64>();
            for (ci, vi) in col.iter_mut().zip(v.iter()) {
                *ci -= w * vi;
            }
        }
    }
    for (c, col) in cols.iter().enumerate() {
        q.as_mut_slice()[c * N..(c + 1) * N].copy_from_slice(col);
    }
}

fn q_dyn(qr: &DMatrix<f64>, beta: &[f64], q: &mut DMatrix<f64>) {
    let (n, k) = (qr.nrows(), qr.ncols());
    q.fill(0.0);
    q.fill_diagonal(1.0);
    let v = qr.as_slice();
    let qs = q.as_mut_slice();
    for j in (0..k).rev() {
        let b = beta[j];
        if b == 0.0 {
            continue;
        }
        let vj = &v[j * n..(j + 1) * n];
        for c in j..n {
            let col = &mut qs[c * n..(c + 1) * n];
            let mut w = 0.0;
            for i in j..n {
                w += vj[i] * col[i];
            }
            w *= b;
            for i in j..n {
                col[i] -= w * vj[i];
            }
        }
    }
}

/// dst[r, :] ← src[rows[r], :] for r in 0..rows.len() (the other rows of dst untouched).
pub(crate) fn select_rows(dst: &mut DMatrix<f64>, src: &DMatrix<f64>, rows: &[usize]) {
    let (nd, ns) = (dst.nrows(), src.nrows());
    assert!(dst.ncols() == src.ncols() && rows.len() <= nd);
    for (dc, sc) in dst
        .as_mut_slice()
        .chunks_exact_mut(nd)
        .zip(src.as_slice().chunks_exact(ns))
    {
        for (d, &row) in dc.iter_mut().zip(rows) {
            *d = sc[row];
        }
    }
}

/// The pseudo-inverse A⁺ = Q₁ R⁻ᵀ of the k × n matrix A whose transpose was
/// factorised by [`householder_qr`] (Aᵀ = Q₁ R, `q` = the explicit Q of
/// [`householder_q`]) into the first k columns of `out` (n × ≥k): the columns
/// of Q₁ = X Rᵀ are solved from the last one, X[:, j] = (Q₁[:, j] −
/// Σ_{i>j} R[j, i] X[:, i]) / R[j, j]. Allocation-free.
pub(crate) fn pinv_from_qr(q: &DMatrix<f64>, qr: &DMatrix<f64>, rdiag: &[f64], out: &mut DMatrix<f64>) {
    let (n, k) = (qr.nrows(), qr.ncols());
    assert!(q.nrows() == n && out.nrows() == n && out.ncols() >= k);
    match n {
        7 => pinv_fixed::<7>(q, qr, rdiag, out),
        5 => pinv_fixed::<5>(q, qr, rdiag, out),
        4 => pinv_fixed::<4>(q, qr, rdiag, out),
        _ => {
            let (qs, rs) = (q.as_slice(), qr.as_slice());
            let inv = out.as_mut_slice();
            for j in (0..k).rev() {
                let (left, right) = inv.split_at_mut((j + 1) * n);
                let xj = &mut left[j * n..];
                xj.copy_from_slice(&qs[j * n..(j + 1) * n]);
                for i in (j + 1)..k {
                    let rji = rs[i * n + j];
                    let xi = &right[(i - j - 1) * n..(i - j) * n];
                    for (a, b) in xj.iter_mut().zip(xi) {
                        *a -= rji * b;
                    }
                }
                let d = 1.0 / rdiag[j];
                xj.iter_mut().for_each(|v| *v *= d);
            }
        }
    }
}

fn pinv_fixed<const N: usize>(q: &DMatrix<f64>, qr: &DMatrix<f64>, rdiag: &[f64], out: &mut DMatrix<f64>) {
    let k = qr.ncols();
    let (qs, rs) = (q.as_slice(), qr.as_slice());
    let mut x = [[0.0f64; N]; N];
    for j in (0..k).rev() {
        let mut xj = [0.0f64; N];
        xj.copy_from_slice(&qs[j * N..(j + 1) * N]);
        for (i, xi) in x.iter().enumerate().take(k).skip(j + 1) {
            let rji = rs[i * N + j];
            for (a, b) in xj.iter_mut().zip(xi) {
                *a -= rji * b;
            }
        }
        let d = 1.0 / rdiag[j];
        for v in xj.iter_mut() {
            *v *= d;
        }
        x[j] = xj;
    }
    let o = out.as_mut_slice();
    for (j, xj) in x.iter().enumerate().take(k) {
        o[j * N..(j + 1) * N].copy_from_slice(xj);
    }
}

/// dst[0..d, :] ← A B (+ A2 B2) for square d × d A (A2) and d × n B (B2)
/// with d = 6, 3 or 2, writing straight into the first d rows of the n × n
/// `dst` (the controlled rows of J_ext when every coordinate is controlled).
/// `None` for other d (the caller then goes through a d × n buffer).
pub(crate) fn gemm_into_rows(
    dst: &mut DMatrix<f64>,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    second: Option<(&DMatrix<f64>, &DMatrix<f64>)>,
) -> Option<()> {
    fn go<const D: usize>(
        dst: &mut DMatrix<f64>,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        second: Option<(&DMatrix<f64>, &DMatrix<f64>)>,
    ) {
        let n = dst.nrows();
        let a = nalgebra::SMatrix::<f64, D, D>::from_column_slice(a.as_slice());
        let second = second.map(|(a2, b2)| (nalgebra::SMatrix::<f64, D, D>::from_column_slice(a2.as_slice()), b2));
        for (c, dc) in dst.as_mut_slice().chunks_exact_mut(n).enumerate() {
            let mut r = a * nalgebra::SVector::<f64, D>::from_column_slice(&b.as_slice()[c * D..(c + 1) * D]);
            if let Some((a2, b2)) = &second {
                r += a2 * nalgebra::SVector::<f64, D>::from_column_slice(&b2.as_slice()[c * D..(c + 1) * D]);
            }
            dc[..D].copy_from_slice(r.as_slice());
        }
    }
    let d = a.nrows();
    assert!(a.ncols() == d && b.nrows() == d && b.ncols() == dst.ncols() && dst.nrows() >= d);
    match d {
        6 => go::<6>(dst, a, b, second),
        3 => go::<3>(dst, a, b, second),
        2 => go::<2>(dst, a, b, second),
        _ => return None,
    }
    Some(())
}

/// The product with a d × d A = diag(A₁₁, I) whose last d − b rows and
/// columns are the identity's (A₁₁ b × b, zero off the diagonal blocks):
/// `out` ← A X = [A₁₁ X₁; X₂] for a d × n X split after row b, or with `rate`
/// = (Ȧ, Ẋ), Ȧ = diag(Ȧ₁₁, 0), `out` ← Ȧ X + A Ẋ = [Ȧ₁₁ X₁ + A₁₁ Ẋ₁; Ẋ₂].
/// Only A₁₁ and Ȧ₁₁ are read. The leading rows are the same nalgebra
/// column products as [`gemm`]'s over the first b terms, so they equal the
/// full product's up to the sign of an exact zero (the full one adds the
/// zero blocks' ±0 terms), and so do the copied rows. `out` may have more
/// rows than d (J_ext of a redundant arm: its first d rows are written, the
/// others left as they are). Fixed sizes (d, b) = (6, 3) and (3, 2); `None`
/// for others.
pub(crate) fn block_identity_product(
    out: &mut DMatrix<f64>,
    b: usize,
    a: &DMatrix<f64>,
    x: &DMatrix<f64>,
    rate: Option<(&DMatrix<f64>, &DMatrix<f64>)>,
) -> Option<()> {
    fn go<const D: usize, const B: usize>(
        out: &mut DMatrix<f64>,
        a: &DMatrix<f64>,
        x: &DMatrix<f64>,
        rate: Option<(&DMatrix<f64>, &DMatrix<f64>)>,
    ) {
        let lead = |m: &DMatrix<f64>| nalgebra::SMatrix::<f64, B, B>::from_fn(|i, j| m[(i, j)]);
        let head = |v: &[f64]| nalgebra::SVector::<f64, B>::from_column_slice(&v[..B]);
        let a11 = lead(a);
        let rate = rate.map(|(a_dot, x_dot)| (lead(a_dot), x_dot));
        let rows = out.nrows();
        for (c, (oc, xc)) in out
            .as_mut_slice()
            .chunks_exact_mut(rows)
            .zip(x.as_slice().chunks_exact(D))
            .enumerate()
        {
            let oc = &mut oc[..D];
            match &rate {
                None => {
                    oc[..B].copy_from_slice((a11 * head(xc)).as_slice());
                    oc[B..].copy_from_slice(&xc[B..]);
                }
                Some((a11_dot, x_dot)) => {
                    let xdc = &x_dot.as_slice()[c * D..(c + 1) * D];
                    let r = a11_dot * head(xc) + a11 * head(xdc);
                    oc[..B].copy_from_slice(r.as_slice());
                    oc[B..].copy_from_slice(&xdc[B..]);
                }
            }
        }
    }
    let d = a.nrows();
    assert!(a.ncols() == d && x.nrows() == d && out.nrows() >= d && out.ncols() == x.ncols());
    if let Some((a_dot, x_dot)) = rate {
        assert!(a_dot.shape() == a.shape() && x_dot.shape() == x.shape());
    }
    match (d, b) {
        (6, 3) => go::<6, 3>(out, a, x, rate),
        (3, 2) => go::<3, 2>(out, a, x, rate),
        _ => return None,
    }
    Some(())
}

/// out ← Lᵀ X for a lower-triangular L (the strict upper triangle is not
/// read), square, out of place. Allocation-free.
pub(crate) fn lower_t_mul(out: &mut DMatrix<f64>, l: &DMatrix<f64>, x: &DMatrix<f64>) {
    let n = l.nrows();
    assert!(l.ncols() == n && x.nrows() == n && out.nrows() == n && out.ncols() == x.ncols());
    match n {
        6 => return lower_t_mul_fixed::<6>(out, l, x),
        7 => return lower_t_mul_fixed::<7>(out, l, x),
        3 => return lower_t_mul_fixed::<3>(out, l, x),
        2 => return lower_t_mul_fixed::<2>(out, l, x),
        5 => return lower_t_mul_fixed::<5>(out, l, x),
        4 => return lower_t_mul_fixed::<4>(out, l, x),
        _ => {}
    }
    lower_t_mul_dyn(out, l, x)
}

fn lower_t_mul_dyn(out: &mut DMatrix<f64>, l: &DMatrix<f64>, x: &DMatrix<f64>) {
    let n = l.nrows();
    for j in 0..x.ncols() {
        for i in 0..n {
            let mut s = 0.0;
            for r in i..n {
                s += l[(r, i)] * x[(r, j)];
            }
            out[(i, j)] = s;
        }
    }
}

/// [`lower_t_mul`] for a fixed n: the same sums in the same order (the same
/// bits), on columns the compiler indexes without checks.
fn lower_t_mul_fixed<const N: usize>(out: &mut DMatrix<f64>, l: &DMatrix<f64>, x: &DMatrix<f64>) {
    let mut lc = [[0.0f64; N]; N];
    for (col, src) in lc.iter_mut().zip(l.as_slice().chunks_exact(N)) {
        col.copy_from_slice(src);
    }
    for (oj, xj) in out.as_mut_slice().chunks_exact_mut(N).zip(x.as_slice().chunks_exact(N)) {
        let xj: &[f64; N] = xj.try_into().expect("N rows");
        for (i, o) in oj.iter_mut().enumerate() {
            let mut s = 0.0;
            for r in i..N {
                s += lc[i][r] * xj[r];
            }
            *o = s;
        }
    }
}

/// (‖L‖_F, ‖L⁻¹‖_F) of a lower-triangular L (the strict upper triangle is
/// not read), L⁻¹ by forward substitution with the diagonal's reciprocals
/// (multiplications on the substitution chains, column sums of squares
/// added at the end: a bound's input, rounding is immaterial); ‖L⁻¹‖_F = ∞
/// when a diagonal entry is zero or anything is not finite. Allocation-free.
pub(crate) fn lower_frobenius_and_inverse(l: &DMatrix<f64>) -> (f64, f64) {
    match l.nrows() {
        6 => lower_fro_fixed::<6>(l),
        7 => lower_fro_fixed::<7>(l),
        3 => lower_fro_fixed::<3>(l),
        2 => lower_fro_fixed::<2>(l),
        5 => lower_fro_fixed::<5>(l),
        4 => lower_fro_fixed::<4>(l),
        n => {
            let mut fro = 0.0;
            for c in 0..n {
                for r in c..n {
                    fro += l[(r, c)] * l[(r, c)];
                }
            }
            let mut inv = 0.0;
            let mut x = vec![0.0; n];
            for j in 0..n {
                x.fill(0.0);
                let mut sum = 0.0;
                for i in j..n {
                    let mut s = if i == j { 1.0 } else { 0.0 };
                    for k in j..i {
                        s -= l[(i, k)] * x[k];
                    }
                    x[i] = s * (1.0 / l[(i, i)]);
                    sum += x[i] * x[i];
                }
                inv += sum;
            }
            finite_pair(fro, inv)
        }
    }
}

fn finite_pair(fro: f64, inv: f64) -> (f64, f64) {
    let inv = if inv.is_finite() { inv.sqrt() } else { f64::INFINITY };
    (fro.sqrt(), inv)
}

fn lower_fro_fixed<const N: usize>(l: &DMatrix<f64>) -> (f64, f64) {
    // m[c][r] = l[(r, c)]
    let mut m = [[0.0f64; N]; N];
    for (col, src) in m.iter_mut().zip(l.as_slice().chunks_exact(N)) {
        col.copy_from_slice(src);
    }
    let fro: f64 = m
        .iter()
        .enumerate()
        .map(|(c, col)| col[c..].iter().map(|v| v * v).sum::<f64>())
        .sum();
    // the reciprocals of the diagonal first (N independent divisions), then
    // multiplications on the substitution chains, each column's sum of
    // squares of its own (the columns are independent chains); a zero
    // diagonal entry gives ±∞ or NaN, reported as ∞ below
    let rd: [f64; N] = std::array::from_fn(|i| 1.0 / m[i][i]);
    let mut col_sums = [0.0f64; N];
    for (j, sum) in col_sums.iter_mut().enumerate() {
        let mut x = [0.0f64; N];
        for i in j..N {
            let mut s = if i == j { 1.0 } else { 0.0 };
            for k in j..i {
                s -= m[k][i] * x[k];
            }
            x[i] = s * rd[i];
            *sum += x[i] * x[i];
        }
    }
    let inv: f64 = col_sums.iter().sum();
    finite_pair(fro, inv)
}

/// A ← (A + Aᵀ)/2 for a square A, entry by entry as s = 0.5 (a_ik + a_ki).
pub(crate) fn symmetrize(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    assert!(a.ncols() == n);
    match n {
        6 => return symmetrize_fixed::<6>(a),
        7 => return symmetrize_fixed::<7>(a),
        3 => return symmetrize_fixed::<3>(a),
        2 => return symmetrize_fixed::<2>(a),
        _ => {}
    }
    let s = a.as_mut_slice();
    for i in 0..n {
        for k in (i + 1)..n {
            let v = 0.5 * (s[i + k * n] + s[k + i * n]);
            s[i + k * n] = v;
            s[k + i * n] = v;
        }
    }
}

/// [`symmetrize`] for a fixed n (the same averages, on a stack copy).
fn symmetrize_fixed<const N: usize>(a: &mut DMatrix<f64>) {
    let mut m = [[0.0f64; N]; N];
    for (col, src) in m.iter_mut().zip(a.as_slice().chunks_exact(N)) {
        col.copy_from_slice(src);
    }
    for i in 0..N {
        for k in (i + 1)..N {
            // a[(i, k)] = m[k][i], a[(k, i)] = m[i][k]
            let v = 0.5 * (m[k][i] + m[i][k]);
            m[k][i] = v;
            m[i][k] = v;
        }
    }
    for (dst, col) in a.as_mut_slice().chunks_exact_mut(N).zip(m.iter()) {
        dst.copy_from_slice(col);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gauss–Jordan against nalgebra's LU inverse and `determinant` for
    /// n = 2–7: random matrices and ones of condition ~1e10 (U Σ Vᵀ with
    /// random orthogonal U, V):
    /// residual ‖A X − I‖₁ and relative difference from nalgebra's LU inverse
    /// both within 1e-13·cond_1 (seen: ≤ 4e-15 and ≤ 1e-16; not compared with
    /// its `try_inverse`, whose cofactor formula at n = 4 is off by up to
    /// ~1e-10·cond_1), the same sign of det, exactly singular ones refused.
    #[test]
    fn gauss_jordan_inverse_is_nalgebras() {
        let mut rng = crate::prng::SplitMix64::new(23);
        for n in 2..=7 {
            let mut inv = DMatrix::zeros(n, n);
            for trial in 0..200 {
                let mut a = DMatrix::from_fn(n, n, |_, _| rng.normal());
                // det(A)'s sign: nalgebra's determinant for the random A; for
                // the ill-conditioned one (whose tiny determinant that cannot
                // resolve) det U · det V, U and V well conditioned
                let mut det_sign = a.determinant().signum();
                if trial % 2 == 1 {
                    let u = DMatrix::from_fn(n, n, |_, _| rng.normal()).qr().q();
                    let v = DMatrix::from_fn(n, n, |_, _| rng.normal()).qr().q();
                    let s = DMatrix::from_fn(n, n, |i, j| {
                        if i == j {
                            10f64.powf(-10.0 * i as f64 / (n - 1) as f64)
                        } else {
                            0.0
                        }
                    });
                    det_sign = (u.determinant() * v.determinant()).signum();
                    a = u * s * v.transpose();
                }
                let sign = inverse_fixed(&a, &mut inv).unwrap();
                let want = a.clone().lu().try_inverse().unwrap();
                let cond = norm1(&a) * norm1(&want);
                let resid = norm1(&(&a * &inv - DMatrix::identity(n, n)));
                assert!(
                    resid <= 1e-13 * cond,
                    "n = {n}, trial {trial}: |A X - I|_1 = {resid:e}, cond {cond:e}"
                );
                let diff = norm1(&(&inv - &want)) / norm1(&want);
                assert!(
                    diff <= 1e-13 * cond,
                    "n = {n}, trial {trial}: |X - X_nalgebra| = {diff:e}, cond {cond:e}"
                );
                assert_eq!(sign, det_sign, "n = {n}, trial {trial}");
            }
            // a zero column, a zero row: a pivot exactly zero
            let a = DMatrix::from_fn(n, n, |_, _| rng.normal());
            for case in 0..2 {
                let mut s = a.clone();
                match case {
                    0 => s.column_mut(n / 2).fill(0.0),
                    _ => s.row_mut(n / 2).fill(0.0),
                };
                assert_eq!(inverse_fixed(&s, &mut inv), Some(0.0), "n = {n}, case {case}");
            }
            // a repeated column is singular only to rounding (piv·(1/piv) ≠ 1):
            // refused by the condition number, as with nalgebra's LU
            let mut s = a.clone();
            let c = s.column(0).clone_owned();
            s.column_mut(n - 1).copy_from(&c);
            let sign = inverse_fixed(&s, &mut inv).unwrap();
            let cond = norm1(&s) * norm1(&inv);
            assert!(sign == 0.0 || !(cond <= 1e14), "n = {n}: cond {cond:e}");
        }
        assert_eq!(inverse_fixed(&DMatrix::identity(8, 8), &mut DMatrix::zeros(8, 8)), None);
    }

    #[test]
    fn fixed_size_norm1_and_symmetrize_are_the_general_ones_bitwise() {
        let mut rng = crate::prng::SplitMix64::new(13);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 2..=7 {
            let a = DMatrix::from_fn(n, n, |_, _| rnd());
            let want = (0..n)
                .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
                .fold(0.0, f64::max);
            assert_eq!(norm1(&a).to_bits(), want.to_bits(), "n = {n}");
            let mut s = a.clone();
            symmetrize(&mut s);
            for i in 0..n {
                for k in 0..n {
                    let v = if i == k {
                        a[(i, i)]
                    } else {
                        0.5 * (a[(i, k)] + a[(k, i)])
                    };
                    assert_eq!(s[(i, k)].to_bits(), v.to_bits(), "n = {n}");
                }
            }
        }
    }

    /// The block product is the full product [`gemm`] of the block-diagonal
    /// A (and Ȧ B + A Ḃ): equal entries (`==`, so ±0 alike), bit for bit
    /// wherever they are not zero; the sizes it does not handle say so.
    #[test]
    fn block_identity_product_is_the_full_one() {
        let mut rng = crate::prng::SplitMix64::new(23);
        let mut rnd = || rng.uniform(-1.0, 1.0);
        for (d, b) in [(6, 3), (3, 2)] {
            let block = |v: f64, i: usize, j: usize, tail: f64| {
                if i < b && j < b {
                    v
                } else if i == j {
                    tail
                } else {
                    0.0
                }
            };
            for trial in 0..20 {
                let a = DMatrix::from_fn(d, d, |i, j| block(rnd(), i, j, 1.0));
                let a_dot = DMatrix::from_fn(d, d, |i, j| block(rnd(), i, j, 0.0));
                // some exact zeros in X, as in the rows of J_a a joint does not move
                let x = DMatrix::from_fn(d, d, |i, j| if (i + j + trial) % 5 == 0 { 0.0 } else { rnd() });
                let x_dot = DMatrix::from_fn(d, d, |_, _| rnd());
                let (mut full, mut got) = (DMatrix::zeros(d, d), DMatrix::zeros(d, d));
                gemm(&mut full, 1.0, &a, &x, 0.0);
                block_identity_product(&mut got, b, &a, &x, None).unwrap();
                let same_bits = |p: &DMatrix<f64>, q: &DMatrix<f64>| {
                    p.iter()
                        .zip(q.iter())
                        .all(|(u, v)| u == v && (*u == 0.0 || u.to_bits() == v.to_bits()))
                };
                assert!(same_bits(&full, &got), "d = {d}:\n{full}{got}");
                gemm(&mut full, 1.0, &a_dot, &x, 0.0);
                gemm(&mut full, 1.0, &a, &x_dot, 1.0);
                block_identity_product(&mut got, b, &a, &x, Some((&a_dot, &x_dot))).unwrap();
                assert!(same_bits(&full, &got), "rate, d = {d}:\n{full}{got}");
            }
        }
        let a = DMatrix::identity(6, 6);
        assert!(block_identity_product(&mut a.clone(), 6, &a, &a, None).is_none());
        assert!(block_identity_product(&mut a.clone(), 2, &a, &a, None).is_none());
    }

    #[test]
    fn lower_frobenius_norms() {
        let mut rng = crate::prng::SplitMix64::new(19);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 1..=8 {
            let mut l = DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 + rnd() } else { rnd() });
            let lower = l.lower_triangle();
            let inv = lower.clone().try_inverse().unwrap();
            let (f, fi) = lower_frobenius_and_inverse(&l);
            assert!((f - lower.norm()).abs() < 1e-14 * f, "n = {n}");
            assert!((fi - inv.norm()).abs() < 1e-10 * fi, "n = {n}: {fi} vs {}", inv.norm());
            l[(n - 1, n - 1)] = 0.0;
            assert_eq!(lower_frobenius_and_inverse(&l).1, f64::INFINITY, "n = {n}");
        }
    }

    #[test]
    fn fixed_size_lower_t_mul_is_the_general_one_bitwise() {
        let mut rng = crate::prng::SplitMix64::new(11);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        for n in 2..=7 {
            let l = DMatrix::from_fn(n, n, |_, _| rnd());
            let x = DMatrix::from_fn(n, n, |_, _| rnd());
            let (mut a, mut b) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
            lower_t_mul(&mut a, &l, &x);
            lower_t_mul_dyn(&mut b, &l, &x);
            assert_eq!(a.as_slice(), b.as_slice(), "n = {n}");
            let want = l.lower_triangle().transpose() * &x;
            assert!((&a - want).norm() < 1e-14, "n = {n}");
        }
    }
}
