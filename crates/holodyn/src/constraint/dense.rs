//! Small dense kernels for the n ≤ 6 matrices of the constraint layer, all
//! allocation-free: an LU factorisation with partial pivoting, P A = L U, in
//! place (L unit lower, U upper, both stored in A; `piv[k]` is the row swapped
//! with row k at step k), its solves, and matrix products. (nalgebra's `gemm`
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

/// Solves Aᵀ x = b in place (Aᵀ = Uᵀ Lᵀ P).
pub(crate) fn lu_solve_transpose(lu: &DMatrix<f64>, piv: &[usize], x: &mut [f64]) {
    let n = lu.nrows();
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= lu[(k, i)] * x[k];
        }
        x[i] = s / lu[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in (i + 1)..n {
            s -= lu[(k, i)] * x[k];
        }
        x[i] = s;
    }
    for k in (0..n).rev() {
        x.swap(k, piv[k]);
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
    let mut best: f64 = 0.0;
    for c in 0..a.ncols() {
        let s: f64 = a.column(c).iter().map(|v| v.abs()).sum();
        if !(s <= best) {
            best = s;
        }
    }
    best
}

/// C ← α A B + β C.
pub(crate) fn gemm(
    c: &mut DMatrix<f64>,
    alpha: f64,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    beta: f64,
) {
    debug_assert!(a.ncols() == b.nrows() && c.nrows() == a.nrows() && c.ncols() == b.ncols());
    for j in 0..b.ncols() {
        for i in 0..a.nrows() {
            let mut s = 0.0;
            for k in 0..a.ncols() {
                s += a[(i, k)] * b[(k, j)];
            }
            c[(i, j)] = alpha * s + if beta == 0.0 { 0.0 } else { beta * c[(i, j)] };
        }
    }
}

/// C ← Aᵀ B.
pub(crate) fn gemm_tn(c: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    debug_assert!(a.nrows() == b.nrows() && c.nrows() == a.ncols() && c.ncols() == b.ncols());
    for j in 0..b.ncols() {
        for i in 0..a.ncols() {
            let mut s = 0.0;
            for k in 0..a.nrows() {
                s += a[(k, i)] * b[(k, j)];
            }
            c[(i, j)] = s;
        }
    }
}
