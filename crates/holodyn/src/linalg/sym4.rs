//! The smallest eigenvalue of a symmetric 4×4 matrix (part of
//! [`crate::linalg`]): the logged consistency margin of each body's
//! pseudo-inertia, computed on every logged row.
//!
//! **Method**: the cyclic Jacobi eigenvalue algorithm (G. H. Golub,
//! C. F. Van Loan, *Matrix Computations*, 4th ed., §8.5.2–8.5.3: the 2×2
//! symmetric Schur decomposition, Algorithm 8.5.1, applied to the pairs
//! (0,1), (0,2), (0,3), (1,2), (1,3), (2,3) in row-cyclic order), without
//! the eigenvectors, on a stack copy of one triangle (10 numbers). A
//! rotation is skipped when |a_pq| ≤ u·s (u = ε/2 the unit roundoff,
//! s = max |a_ij| of the input). The sweeps stop after the first one that
//! skips all six, or earlier, after a sweep at whose end the smallest
//! diagonal entry is provably within u·s of the smallest eigenvalue
//! (the Kato–Temple bound, [`min_isolated`]), and after at most
//! [`MAX_SWEEPS`] in any case. Cyclic Jacobi with the inner rotation angle
//! (|θ| ≤ π/4, as here) converges, ultimately quadratically (§8.5.3); on the
//! matrices of the tests it stops within 8 sweeps, so the cap is never
//! reached on them.
//!
//! **Cost**: at most 6 rotations per sweep, each two square roots, three
//! divisions and ~20 multiplications and additions, ~50 instructions; the
//! Kato–Temple test (~40) only after a sweep whose rotations were all small
//! ([`KT_GATE`]). On the pseudo-inertias of the PUMA 560 closed-loop
//! benchmark: 1–5 sweeps, ~16 rotations, ~1,170 instructions per call,
//! against ~2,650 for nalgebra's `symmetric_eigenvalues` (benches/README.md);
//! a diagonal matrix costs one sweep of comparisons and is returned bit for
//! bit.
//!
//! **Accuracy**: every rotation is an orthogonal similarity computed with a
//! backward error of a few u‖A‖_F (Wilkinson; §8.5.4), so the final matrix
//! is an exact orthogonal similarity of A + E with ‖E‖_F ≤ k·u‖A‖_F (k
//! growing mildly with the number of rotations, at most 6·[`MAX_SWEEPS`]).
//! At the stop, either all off-diagonal entries are ≤ u·s, and by Weyl's
//! inequality the smallest diagonal entry is within √12·u·s ≤ 3.5·u‖A‖_F of
//! the smallest eigenvalue of A + E, or the Kato–Temple bound puts it within
//! u·s. Altogether |λ̂_min − λ_min| ≤ c·ε‖A‖_F with a small c; the tests
//! check c = 4 on thousands of dense matrices with exactly known spectra
//! (repeated, equal, clustered, zero and indefinite; scales 1e-12…1e12,
//! power-of-two scales down to subnormal and up to near `f64::MAX`) and
//! c = 12 against nalgebra's `SymmetricEigen` (whose own error is up to
//! 8 ε‖A‖_F on the same matrices).
//!
//! **Range**: an input with max |a_ij| outside [2⁻⁴⁰⁰, 2⁴⁰⁰] is first
//! scaled by 2^∓500 (exact), so the differences of diagonal entries cannot
//! overflow and the rounding of tiny entries stays relative to s; the
//! result is the scaled-back value (for every finite input, subnormal or
//! near `f64::MAX`). A non-finite entry (NaN, ±∞) gives NaN: a rotation
//! test on NaN would otherwise skip silently and leave a finite diagonal.

/// The most sweeps [`sym4_min_eigenvalue`] runs (a bound on the work, never
/// reached on the tests' matrices).
pub const MAX_SWEEPS: usize = 16;

/// The Kato–Temple test runs only after a sweep whose rotations were all
/// ≤ `KT_GATE`·s. A cost rule, not an accuracy one: the test can only pass
/// once the smallest entry's row is ≤ 2√ε·s (‖r‖² ≤ tol·g with g ≤ 8s),
/// which takes small rotations in the sweep before; skipping it earlier
/// only spares its ~40 instructions (1e-3 measured best of 1e-1…1e-7 on the
/// benchmark's matrices).
const KT_GATE: f64 = 1e-3;

/// The smallest eigenvalue of the symmetric 4×4 matrix `a` (only the
/// entries `a[i][j]` with i ≤ j are read); NaN when one of them is not
/// finite. Allocation-free; module docs for the method and its accuracy.
/// (Kept out of line so that profiles show it by name; it runs once per
/// body per logged row, the call costs a few instructions.)
#[inline(never)]
pub fn sym4_min_eigenvalue(a: &[[f64; 4]; 4]) -> f64 {
    sym4_min_eigenvalue_sweeps(a).0
}

/// [`sym4_min_eigenvalue`] and the number of sweeps it ran.
pub(crate) fn sym4_min_eigenvalue_sweeps(a: &[[f64; 4]; 4]) -> (f64, usize) {
    // the upper triangle, row by row: u[idx(i, j)] = a[i][j], i ≤ j
    let mut u = [
        a[0][0], a[0][1], a[0][2], a[0][3], a[1][1], a[1][2], a[1][3], a[2][2], a[2][3], a[3][3],
    ];
    let mut s = 0.0f64;
    for v in u {
        if !v.is_finite() {
            return (f64::NAN, 0);
        }
        s = max(s, v.abs());
    }
    // powers of two: exact scalings
    const BIG: f64 = f64::from_bits((1023 + 400) << 52); // 2^400
    const SMALL: f64 = f64::from_bits((1023 - 400) << 52); // 2^-400
    const DOWN: f64 = f64::from_bits((1023 - 500) << 52); // 2^-500
    const UP: f64 = f64::from_bits((1023 + 500) << 52); // 2^500
    let scale = if s > BIG {
        DOWN
    } else if s < SMALL && s > 0.0 {
        UP
    } else {
        1.0
    };
    if scale != 1.0 {
        for v in u.iter_mut() {
            *v *= scale;
        }
        s *= scale;
    }
    let tol = 0.5 * f64::EPSILON * s;
    let mut sweeps = 0;
    while sweeps < MAX_SWEEPS {
        sweeps += 1;
        // the largest |a_pq| rotated away in this sweep (0: none rotated)
        let mut big = rotate::<0, 1>(&mut u, tol);
        big = max(big, rotate::<0, 2>(&mut u, tol));
        big = max(big, rotate::<0, 3>(&mut u, tol));
        big = max(big, rotate::<1, 2>(&mut u, tol));
        big = max(big, rotate::<1, 3>(&mut u, tol));
        big = max(big, rotate::<2, 3>(&mut u, tol));
        // the Kato–Temple test only once the rotations were small (it cannot
        // pass before: see `min_isolated`), to spare its cost on early sweeps
        if big == 0.0 || (big <= KT_GATE * s && min_isolated(&u, tol)) {
            break;
        }
    }
    let min = min(min(u[idx(0, 0)], u[idx(1, 1)]), min(u[idx(2, 2)], u[idx(3, 3)]));
    (min / scale, sweeps)
}

/// The Kato–Temple stop: whether the smallest diagonal entry d_i is within
/// `tol` of the smallest eigenvalue already, although other off-diagonal
/// entries may still exceed it. With ρ = d_i = e_iᵀAe_i and r = Ae_i − ρe_i
/// (row i off the diagonal), λ_min ≤ ρ (Rayleigh) and, when ρ < β ≤ λ₂,
/// ρ − λ_min ≤ ‖r‖²/(β − ρ) (the Kato–Temple inequality: T. Kato, "On the
/// upper and lower bounds of eigenvalues", J. Phys. Soc. Japan 4:334–339,
/// 1949, with the interval (−∞, β) holding λ_min alone). By Weyl
/// λ₂ ≥ d₍₂₎ − ‖E‖_F (d₍₂₎ the second-smallest diagonal entry, E the
/// off-diagonal part), so β = d₍₂₎ − ‖E‖_F, g = β − ρ > 0 and ‖r‖² ≤ tol·g
/// suffice. Never true for a repeated smallest diagonal entry (g ≤ 0): then
/// the sweeps run until all off-diagonal entries are negligible. (Rounding
/// in g matters only when g is within a few u·s of 0; then ‖r‖ ≤ a few u·s
/// and, by Weyl, λ_min ≥ min(ρ, d₍₂₎ − ‖E‖_F) − ‖r‖ is within a few u·s of
/// ρ all the same.)
#[inline(always)]
fn min_isolated(u: &[f64; 10], tol: f64) -> bool {
    let d = [u[idx(0, 0)], u[idx(1, 1)], u[idx(2, 2)], u[idx(3, 3)]];
    let sq = |i, j| u[idx(i, j)] * u[idx(i, j)];
    let (s01, s02, s03, s12, s13, s23) = (sq(0, 1), sq(0, 2), sq(0, 3), sq(1, 2), sq(1, 3), sq(2, 3));
    let r2 = [s01 + s02 + s03, s01 + s12 + s13, s02 + s12 + s23, s03 + s13 + s23];
    let e = (2.0 * (s01 + s02 + s03 + s12 + s13 + s23)).sqrt();
    // the smallest diagonal entry with its row, and the second smallest
    // (a sorting network: pairs, then the winners and the losers)
    let (lo01, hi01, r01) = if d[0] <= d[1] {
        (d[0], d[1], r2[0])
    } else {
        (d[1], d[0], r2[1])
    };
    let (lo23, hi23, r23) = if d[2] <= d[3] {
        (d[2], d[3], r2[2])
    } else {
        (d[3], d[2], r2[3])
    };
    let (rho, other, r) = if lo01 <= lo23 {
        (lo01, lo23, r01)
    } else {
        (lo23, lo01, r23)
    };
    let d2 = min(other, min(hi01, hi23));
    let g = d2 - e - rho;
    g > 0.0 && r <= tol * g
}

/// max(a, b) and min(a, b) for non-NaN a, b (one `maxsd`/`minsd`;
/// `f64::max`/`min` also order NaN, for a few instructions more).
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Position of a[i][j] (i ≤ j) in the row-wise packed upper triangle.
#[inline(always)]
const fn idx(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    // rows 0..i hold 4 + 3 + … entries: 4i − i(i−1)/2 = i(9 − i)/2
    i * (9 - i) / 2 + (j - i)
}

/// One Jacobi rotation in the (P, Q) plane annihilating a_PQ (Golub & Van
/// Loan, Algorithm 8.5.1, with t = tan θ the smaller root of
/// t² + 2τt − 1 = 0), unless |a_PQ| ≤ tol. Returns |a_PQ| if it rotated,
/// else 0.
#[inline(always)]
fn rotate<const P: usize, const Q: usize>(u: &mut [f64; 10], tol: f64) -> f64 {
    let apq = u[idx(P, Q)];
    if !(apq.abs() > tol) {
        return 0.0;
    }
    let (app, aqq) = (u[idx(P, P)], u[idx(Q, Q)]);
    let tau = (aqq - app) / (2.0 * apq);
    // |τ| ≥ 1e150: τ² would overflow; t = 1/(2τ) to working precision
    let t = if tau.abs() < 1e150 {
        (1.0 / (tau.abs() + (1.0 + tau * tau).sqrt())).copysign(tau)
    } else {
        0.5 / tau
    };
    let c = 1.0 / (1.0 + t * t).sqrt();
    let sn = t * c;
    u[idx(P, P)] = app - t * apq;
    u[idx(Q, Q)] = aqq + t * apq;
    u[idx(P, Q)] = 0.0;
    // the other two rows/columns r: (a_rp, a_rq) ← (c a_rp − s a_rq, s a_rp + c a_rq)
    let mut r = 0;
    while r < 4 {
        if r != P && r != Q {
            let (rp, rq) = (u[idx(r, P)], u[idx(r, Q)]);
            u[idx(r, P)] = c * rp - sn * rq;
            u[idx(r, Q)] = sn * rp + c * rq;
        }
        r += 1;
    }
    apq.abs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, SymmetricEigen};

    /// The kernel's error bound in units of ε‖A‖_F on matrices whose
    /// spectrum is known exactly (module docs: ≤ √12·u·s ≤ 1.75 ε‖A‖_F from
    /// the stopping tests plus the rounding of the rotations; the worst seen
    /// on the exact matrices of [`known_spectra`] is 1.9).
    const KERNEL: f64 = 4.0;
    /// The bound against nalgebra's `SymmetricEigen`, whose own error is up
    /// to 8 ε‖A‖_F on such exact matrices (5.4 in [`known_spectra`], which
    /// checks that share; 8.3 on 20,000 others): [`KERNEL`] + 8.
    const VS_NALGEBRA: f64 = 12.0;

    fn to_arr(m: &Matrix4<f64>) -> [[f64; 4]; 4] {
        (*m).into()
    }

    fn fro(a: &[[f64; 4]; 4]) -> f64 {
        a.iter().flatten().map(|v| v * v).sum::<f64>().sqrt()
    }

    fn nalgebra_min(a: &[[f64; 4]; 4]) -> f64 {
        SymmetricEigen::new(Matrix4::from(*a)).eigenvalues.min()
    }

    /// Checks the kernel against `want` within `c`·ε‖A‖_F and that it
    /// stopped by its test, not by the cap; returns the error in ε‖A‖_F.
    fn check(a: &[[f64; 4]; 4], want: f64, c: f64, what: &str) -> f64 {
        let (got, sweeps) = sym4_min_eigenvalue_sweeps(a);
        assert_eq!(got.to_bits(), sym4_min_eigenvalue(a).to_bits());
        assert!(sweeps <= 8, "{what}: {sweeps} sweeps for {a:?}");
        let unit = f64::EPSILON * fro(a);
        let err = (got - want).abs();
        assert!(
            err <= c * unit,
            "{what}: got {got:e}, want {want:e} (error {:.2} ε‖A‖_F) for {a:?}",
            err / unit
        );
        if unit > 0.0 {
            err / unit
        } else {
            0.0
        }
    }

    fn random_sym(rnd: &mut impl FnMut() -> f64) -> [[f64; 4]; 4] {
        let mut a = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in i..4 {
                a[i][j] = rnd();
                a[j][i] = a[i][j];
            }
        }
        a
    }

    fn scaled(a: &[[f64; 4]; 4], s: f64) -> [[f64; 4]; 4] {
        a.map(|r| r.map(|v| v * s))
    }

    /// M = L(p) R(q) for integer quaternions p, q: L and R are the left and
    /// right quaternion-multiplication matrices, so M Mᵀ = |p|²|q|² 1
    /// exactly and M/(|p||q|) is a rotation (every rotation of R⁴ is one
    /// such product). With integer λ, M diag(λ) Mᵀ is computed exactly and
    /// has the eigenvalues |p|²|q|² λ_i exactly.
    fn integer_rotation(rng: &mut crate::prng::SplitMix64) -> (Matrix4<f64>, f64) {
        let mut ri = || rng.uniform(-30.0, 30.0).round();
        let (a, b, c, d) = (ri(), ri(), ri(), ri());
        let l = Matrix4::new(a, -b, -c, -d, b, a, -d, c, c, d, a, -b, d, -c, b, a);
        let (a, b, c, d) = (ri(), ri(), ri(), ri());
        let r = Matrix4::new(a, -b, -c, -d, b, a, d, -c, c, -d, a, b, d, c, -b, a);
        let m = l * r;
        let n = (m * m.transpose())[(0, 0)];
        assert_eq!(m * m.transpose(), Matrix4::identity() * n);
        (m, n)
    }

    const SCALES: [f64; 9] = [1e-12, 1e-9, 1e-6, 1e-3, 1.0, 1e3, 1e6, 1e9, 1e12];

    /// Thousands of random symmetric matrices of several kinds (dense,
    /// positive semidefinite, rank-deficient, nearly diagonal, with exact
    /// zeros) at scales 1e-12…1e12 against nalgebra's `SymmetricEigen`.
    #[test]
    fn random_matrices_match_nalgebra() {
        let mut rng = crate::prng::SplitMix64::new(11);
        let mut worst = 0.0f64;
        for trial in 0..4000 {
            let kind = trial % 5;
            let mut rnd = || rng.uniform(-1.0, 1.0);
            let a = match kind {
                // dense, indefinite
                0 => random_sym(&mut rnd),
                // B Bᵀ with B 4×r: positive semidefinite, rank r ≤ 4
                1 | 2 => {
                    let r = 1 + trial % 4;
                    let b = nalgebra::Matrix4::from_fn(|_, k| if k < r { rnd() } else { 0.0 });
                    to_arr(&(b * b.transpose()))
                }
                // nearly diagonal
                3 => {
                    let mut a = random_sym(&mut || 1e-9 * rnd());
                    for (i, row) in a.iter_mut().enumerate() {
                        row[i] = rnd();
                    }
                    a
                }
                // entries exactly zero
                _ => {
                    let mut a = random_sym(&mut rnd);
                    for i in 0..4 {
                        for j in i..4 {
                            if rnd() < 0.0 {
                                a[i][j] = 0.0;
                                a[j][i] = 0.0;
                            }
                        }
                    }
                    a
                }
            };
            let a = scaled(&a, SCALES[trial % SCALES.len()]);
            worst = worst.max(check(&a, nalgebra_min(&a), VS_NALGEBRA, "random"));
        }
        // the bound is not loose by orders of magnitude either
        assert!(worst > 0.05, "worst error {worst} ε‖A‖_F");
    }

    /// Known spectra: dense M diag(λ) Mᵀ with M an integer multiple of a
    /// random rotation (exact, see [`integer_rotation`]) and integer λ:
    /// distinct, repeated, all equal, clustered, zero (rank-deficient),
    /// indefinite; exact at power-of-two scales, rounded once at 1e-12…1e12.
    #[test]
    fn known_spectra() {
        let mut rng = crate::prng::SplitMix64::new(23);
        let (mut worst, mut worst_nalgebra) = (0.0f64, 0.0f64);
        for trial in 0..4000 {
            let (m, n) = integer_rotation(&mut rng);
            let mut ri = |k: f64| rng.uniform(-k, k).round();
            let x = ri(1e5);
            let lam: [f64; 4] = match trial % 8 {
                0 => [ri(1e5), ri(1e5), ri(1e5), ri(1e5)],
                1 => [x, x, ri(1e5), x],
                2 => [x, x, x, x],
                3 => [0.0, 0.0, ri(10.0), ri(1e5)],
                4 => [0.0, 0.0, 0.0, 0.0],
                5 => [x, x + 1.0, x + 2.0, -x],
                6 => [x.abs(), x.abs() + 1.0, ri(10.0).abs(), 0.0],
                _ => [-x.abs(), x.abs(), ri(1e5), 1.0],
            };
            let a = m * Matrix4::from_diagonal(&nalgebra::Vector4::from(lam)) * m.transpose();
            assert!(a.iter().all(|v| v.abs() < 2f64.powi(53)), "not exact");
            let want = n * lam.iter().cloned().fold(f64::INFINITY, f64::min);
            let a = to_arr(&a);
            worst = worst.max(check(&a, want, KERNEL, "exact spectrum"));
            let unit = f64::EPSILON * fro(&a);
            if unit > 0.0 {
                worst_nalgebra = worst_nalgebra.max((nalgebra_min(&a) - want).abs() / unit);
            }
            let k = [-40, -20, 20, 40][trial % 4];
            let f = 2f64.powi(k);
            check(&scaled(&a, f), want * f, KERNEL, "exact spectrum, 2^k");
            let s = SCALES[trial % SCALES.len()] / fro(&a).max(1.0);
            check(&scaled(&a, s), want * s, KERNEL, "spectrum, scaled");
        }
        assert!(worst > 0.05, "worst error {worst} ε‖A‖_F");
        // the share of VS_NALGEBRA that is nalgebra's own error
        assert!(
            worst_nalgebra <= VS_NALGEBRA - KERNEL,
            "nalgebra's error {worst_nalgebra} ε‖A‖_F"
        );
    }

    /// Diagonal matrices come back bit for bit (no rotation); 2×2 blocks
    /// in any two planes against the closed form.
    #[test]
    fn diagonal_and_block_diagonal() {
        let mut rng = crate::prng::SplitMix64::new(31);
        for _ in 0..200 {
            let d = [0, 1, 2, 3].map(|_| rng.uniform(-1.0, 1.0) * 10f64.powi(rng.uniform(-12.0, 12.0) as i32));
            let mut a = [[0.0; 4]; 4];
            for i in 0..4 {
                a[i][i] = d[i];
            }
            let (got, sweeps) = sym4_min_eigenvalue_sweeps(&a);
            assert_eq!(got.to_bits(), d.iter().cloned().fold(f64::INFINITY, f64::min).to_bits());
            assert_eq!(sweeps, 1);
        }
        assert_eq!(sym4_min_eigenvalue(&[[0.0; 4]; 4]), 0.0);
        // 2×2 blocks [a −b; b a] diag(λ1, λ2) [a b; −b a] in any two planes:
        // exact, eigenvalues (a² + b²) λ_i
        let mut ri = |k: f64| rng.uniform(-k, k).round();
        for (p, q, r, s) in [(0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2)] {
            for trial in 0..300 {
                let mut a = [[0.0; 4]; 4];
                let mut want = f64::INFINITY;
                for (i, j) in [(p, q), (r, s)] {
                    let (c, d, l1, l2) = (ri(100.0), ri(100.0), ri(1e4), ri(1e4));
                    a[i][i] = c * c * l1 + d * d * l2;
                    a[j][j] = d * d * l1 + c * c * l2;
                    a[i][j] = c * d * (l1 - l2);
                    a[j][i] = a[i][j];
                    want = want.min((c * c + d * d) * l1.min(l2));
                }
                let f = SCALES[trial % SCALES.len()];
                check(&scaled(&a, f), want * f, KERNEL, "2×2 blocks");
            }
        }
    }

    /// Scaling by a power of two scales the result exactly, also across the
    /// kernel's internal rescaling (max |a_ij| beyond 2^±400), down to
    /// subnormal and up to near-overflow inputs.
    #[test]
    fn power_of_two_scaling_is_exact_at_any_magnitude() {
        let mut rng = crate::prng::SplitMix64::new(41);
        for _ in 0..200 {
            let a = random_sym(&mut || rng.uniform(0.5, 1.0) * if rng.next_f64() < 0.5 { -1.0 } else { 1.0 });
            let base = sym4_min_eigenvalue(&a);
            for k in [-1000, -800, -450, -401, -399, -100, 100, 399, 401, 450, 800, 1020] {
                let f = 2f64.powi(k);
                let got = sym4_min_eigenvalue(&scaled(&a, f));
                assert_eq!(got.to_bits(), (base * f).to_bits(), "2^{k}: {a:?}");
            }
        }
        // subnormal: [3 1; 1 3]·2^-1074 (and 5·2^-1074 alone) has eigenvalues 2, 4 (and 5) times 2^-1074
        let tiny = f64::from_bits(1);
        let mut a = [[0.0; 4]; 4];
        a[0][0] = 3.0 * tiny;
        a[1][1] = 3.0 * tiny;
        a[0][1] = tiny;
        a[1][0] = tiny;
        a[2][2] = 5.0 * tiny;
        a[3][3] = 5.0 * tiny;
        assert_eq!(sym4_min_eigenvalue(&a), 2.0 * tiny);
        // near f64::MAX: a_00 − a_11 would overflow without the rescaling
        let a = [
            [0.9 * f64::MAX, 0.1 * f64::MAX, 0.0, 0.0],
            [0.1 * f64::MAX, -0.9 * f64::MAX, 0.0, 0.0],
            [0.0; 4],
            [0.0; 4],
        ];
        let want = -(0.82f64).sqrt() * f64::MAX;
        let got = sym4_min_eigenvalue(&a);
        assert!(
            (got - want).abs() <= 4.0 * f64::EPSILON * f64::MAX,
            "{got:e}, want {want:e}"
        );
    }

    /// The Kato–Temple stop fires on a separated smallest diagonal entry
    /// with a tiny row, not on a repeated one nor on a large row.
    #[test]
    fn kato_temple_stop() {
        let pack = |a: [[f64; 4]; 4]| {
            [
                a[0][0], a[0][1], a[0][2], a[0][3], a[1][1], a[1][2], a[1][3], a[2][2], a[2][3], a[3][3],
            ]
        };
        let tol = 0.5 * f64::EPSILON * 3.0;
        // row 0 off-diagonal 1e-9: ‖r‖² = 2e-18 ≤ tol·g with g ≈ 1; the others' 1e-3 do not matter
        let a = [
            [1.0, 1e-9, 1e-9, 0.0],
            [1e-9, 2.0, 1e-3, 1e-3],
            [1e-9, 1e-3, 3.0, 1e-3],
            [0.0, 1e-3, 1e-3, 2.5],
        ];
        assert!(min_isolated(&pack(a), tol));
        // ‖r‖² = 2e-14: not yet
        let mut b = a;
        (b[0][1], b[1][0], b[0][2], b[2][0]) = (1e-7, 1e-7, 1e-7, 1e-7);
        assert!(!min_isolated(&pack(b), tol));
        // a repeated smallest diagonal entry: g ≤ 0
        let mut c = a;
        c[1][1] = 1.0;
        assert!(!min_isolated(&pack(c), tol));
        // and the kernel agrees with nalgebra on all three
        for m in [a, b, c] {
            check(&m, nalgebra_min(&m), VS_NALGEBRA, "Kato–Temple");
        }
    }

    /// Any NaN or infinite entry of the read triangle gives NaN.
    #[test]
    fn non_finite_entries_give_nan() {
        let mut rng = crate::prng::SplitMix64::new(5);
        let a = random_sym(&mut || rng.uniform(-1.0, 1.0));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for i in 0..4 {
                for j in i..4 {
                    let mut b = a;
                    b[i][j] = bad;
                    b[j][i] = bad;
                    assert!(sym4_min_eigenvalue(&b).is_nan(), "{bad} at ({i}, {j})");
                    let mut z = [[0.0; 4]; 4];
                    z[i][j] = bad;
                    assert!(sym4_min_eigenvalue(&z).is_nan(), "{bad} at ({i}, {j}) of zeros");
                }
            }
        }
    }
}
