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
//! **Batches** ([`sym4_min_eigenvalues`], what the simulation log uses: all
//! bodies of a row in one call): each rotation is a serial chain of two
//! square roots and three divisions, so one matrix after the other leaves
//! the core waiting on latency. The batched form runs [`LANES`] matrices in
//! lockstep, one lane each, in four groups of [`GROUP`] = 2 (one SSE2
//! register per value; [`crate::dispatch`] picks an AVX2-compiled copy
//! where the CPU has it, the same operations in VEX form):
//! the same sweeps, the same rotations in the same order with the same
//! operations on every lane, so each result is bit for bit the single
//! form's. A lane whose |a_pq| ≤ u·s keeps its values by a bitwise select
//! (not by a rotation through 0, which could turn −0 into +0); each lane
//! keeps its own s, scale, tolerance, Kato–Temple stop, NaN and sweep
//! count, a stopped lane rotates no more, and a group none of whose lanes
//! rotates in a plane skips that rotation. The chunk runs until its slowest
//! lane stops, so a batch costs about as long as its slowest matrix alone
//! (the other lanes' chains overlap with it) rather than the sum.
//! On the six pseudo-inertias of the PUMA 560 closed-loop benchmark
//! (`closed_loop` bench, AVX2 copy, load average ~1.2): at the Θ̂ the 10 s
//! run ends with, 0.93 µs per row batched against 2.07 µs one after the
//! other (2.2×); at Θ̂ = 1.5 Θ, where one body takes 18 rotations and the
//! others at most 9 (a batch cannot be shorter than its slowest matrix),
//! 0.65 against 0.73 µs. In the 10 s run the margins' share of the
//! wall-clock time falls from 17.9% to 8.5–8.8% (perf cpu-clock samples)
//! and the run from 129–131 ms to 116–117 ms. It executes more instructions, not fewer (a lane
//! that has stopped or skips a rotation still runs through it when the
//! other lane of its group rotates): ~9,600 per row of six on the SSE2 copy
//! against ~7,000 one at a time (callgrind, the 10 s run). Groups of 4 (one
//! AVX2 register) and of 1 (scalar lanes, overlapped by the core alone) were
//! measured too: the same wall-clock share within the noise, ~11,200 and
//! ~10,300 instructions per row.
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
    let Some(Prepared { mut u, s, scale, tol }) = prepare(a) else {
        return (f64::NAN, 0);
    };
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
        if stops(big, s, &u, tol) {
            break;
        }
    }
    (finish(&u, scale), sweeps)
}

/// The packed, scaled triangle of one input and its constants: shared by the
/// single and the batched form, so both start from the same bits.
struct Prepared {
    /// the upper triangle, row by row: u[idx(i, j)] = a[i][j]·scale, i ≤ j
    u: [f64; 10],
    /// max |a_ij|·scale
    s: f64,
    /// 1, 2^-500 or 2^500 (module docs, Range)
    scale: f64,
    /// the rotation threshold u·s (u = ε/2)
    tol: f64,
}

/// [`Prepared`] for `a`, or None when an entry of its upper triangle is not
/// finite.
#[inline(always)]
fn prepare(a: &[[f64; 4]; 4]) -> Option<Prepared> {
    let mut u = [
        a[0][0], a[0][1], a[0][2], a[0][3], a[1][1], a[1][2], a[1][3], a[2][2], a[2][3], a[3][3],
    ];
    let mut s = 0.0f64;
    for v in u {
        if !v.is_finite() {
            return None;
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
    Some(Prepared { u, s, scale, tol })
}

/// The stop after a sweep whose largest rotated |a_pq| was `big`: none
/// rotated, or the Kato–Temple test passes (run only after small rotations).
#[inline(always)]
fn stops(big: f64, s: f64, u: &[f64; 10], tol: f64) -> bool {
    big == 0.0 || (big <= KT_GATE * s && min_isolated(u, tol))
}

/// The smallest diagonal entry, scaled back.
#[inline(always)]
fn finish(u: &[f64; 10], scale: f64) -> f64 {
    let min = min(min(u[idx(0, 0)], u[idx(1, 1)]), min(u[idx(2, 2)], u[idx(3, 3)]));
    min / scale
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

/// How many matrices [`sym4_min_eigenvalues`] runs in lockstep: four
/// groups of [`GROUP`] (the PUMA's six bodies and the Panda's seven in one
/// chunk).
pub(crate) const LANES: usize = 8;

/// The lanes that rotate together (one SSE2 register per value); a group
/// none of whose lanes rotates in a plane skips that rotation.
const GROUP: usize = 2;

/// One group's packed triangles, structure of arrays: u[k][l] is entry k
/// ([`idx`]) of lane l.
type Group = [[f64; GROUP]; 10];

/// The smallest eigenvalue of each symmetric 4×4 matrix of `mats` into
/// `out` (the same length): bit for bit [`sym4_min_eigenvalue`] of each,
/// NaN for one with a non-finite entry, but eight matrices at a time in
/// lockstep (module docs, Batches). Allocation-free.
///
/// # Panics
/// If `out.len() != mats.len()`.
pub fn sym4_min_eigenvalues(mats: &[[[f64; 4]; 4]], out: &mut [f64]) {
    assert_eq!(
        mats.len(),
        out.len(),
        "sym4_min_eigenvalues: {} matrices, {} outputs",
        mats.len(),
        out.len()
    );
    sym4_min_eigenvalues_with(out, |k| mats[k]);
}

/// [`sym4_min_eigenvalues`] of the matrices `mat(0)`, …, `mat(out.len() − 1)`
/// (each built when its chunk of eight is loaded: no array of them).
pub fn sym4_min_eigenvalues_with(out: &mut [f64], mut mat: impl FnMut(usize) -> [[f64; 4]; 4]) {
    for (c, chunk) in out.chunks_mut(LANES).enumerate() {
        // the tail's unused lanes: zero matrices, marked finished from the start
        let mut a = [[[0.0; 4]; 4]; LANES];
        for (l, m) in a.iter_mut().take(chunk.len()).enumerate() {
            *m = mat(c * LANES + l);
        }
        let (min, _) = min_eigenvalues_lanes(&a, chunk.len());
        chunk.copy_from_slice(&min[..chunk.len()]);
    }
}

crate::dispatch::avx2_dispatch! {
/// The lockstep kernel on the first `live` lanes of `a` (the others are not
/// read and give NaN, 0 sweeps): their smallest eigenvalues and sweep
/// counts, each those of [`sym4_min_eigenvalue_sweeps`].
#[inline(never)]
fn min_eigenvalues_lanes(a: &[[[f64; 4]; 4]; LANES], live: usize) -> ([f64; LANES], [usize; LANES]) {
    lockstep(a, live)
}
}

/// [`min_eigenvalues_lanes`]: the single form's loop with one lane per
/// matrix. A lane rotates when its own test passes (|a_pq| > its `gate`);
/// otherwise every value it would write is replaced by the old one (a
/// select, not a rotation by 0, which could turn −0 into +0). A finished
/// lane gets `gate` = ∞: it never rotates again and keeps its bits.
#[inline(always)]
fn lockstep(a: &[[[f64; 4]; 4]; LANES], live: usize) -> ([f64; LANES], [usize; LANES]) {
    const GROUPS: usize = LANES / GROUP;
    let mut u = [[[0.0; GROUP]; 10]; GROUPS];
    let mut gate = [[f64::INFINITY; GROUP]; GROUPS];
    let (mut s, mut scale, mut tol) = ([0.0; LANES], [1.0; LANES], [0.0; LANES]);
    let mut running = [false; LANES];
    let mut min = [f64::NAN; LANES];
    let mut sweeps = [0usize; LANES];
    let live = live.min(LANES);
    for l in 0..live {
        if let Some(p) = prepare(&a[l]) {
            let (g, i) = (l / GROUP, l % GROUP);
            for (uk, pk) in u[g].iter_mut().zip(p.u) {
                uk[i] = pk;
            }
            gate[g][i] = p.tol;
            (s[l], scale[l], tol[l]) = (p.s, p.scale, p.tol);
            running[l] = true;
        }
    }
    let mut sweep = 0;
    while sweep < MAX_SWEEPS && running.contains(&true) {
        sweep += 1;
        // plane by plane, the groups one after the other: their chains are
        // independent and overlap in the core
        let mut big = [[0.0; GROUP]; GROUPS];
        for g in 0..GROUPS {
            big[g] = rotate_lanes::<0, 1>(&mut u[g], &gate[g]);
        }
        for g in 0..GROUPS {
            max_lanes(&mut big[g], rotate_lanes::<0, 2>(&mut u[g], &gate[g]));
        }
        for g in 0..GROUPS {
            max_lanes(&mut big[g], rotate_lanes::<0, 3>(&mut u[g], &gate[g]));
        }
        for g in 0..GROUPS {
            max_lanes(&mut big[g], rotate_lanes::<1, 2>(&mut u[g], &gate[g]));
        }
        for g in 0..GROUPS {
            max_lanes(&mut big[g], rotate_lanes::<1, 3>(&mut u[g], &gate[g]));
        }
        for g in 0..GROUPS {
            max_lanes(&mut big[g], rotate_lanes::<2, 3>(&mut u[g], &gate[g]));
        }
        for l in 0..LANES {
            let (g, i) = (l / GROUP, l % GROUP);
            if running[l] && stops(big[g][i], s[l], &lane(&u[g], i), tol[l]) {
                running[l] = false;
                gate[g][i] = f64::INFINITY;
                sweeps[l] = sweep;
            }
        }
    }
    for l in 0..live {
        if running[l] {
            sweeps[l] = sweep; // the cap
        }
        if sweeps[l] > 0 {
            min[l] = finish(&lane(&u[l / GROUP], l % GROUP), scale[l]);
        }
    }
    (min, sweeps)
}

/// Lane i of a group, as the single form's packed triangle.
#[inline(always)]
fn lane(u: &Group, i: usize) -> [f64; 10] {
    let mut v = [0.0; 10];
    for (vk, uk) in v.iter_mut().zip(u) {
        *vk = uk[i];
    }
    v
}

/// big ← max(big, b) lane by lane.
#[inline(always)]
fn max_lanes(big: &mut [f64; GROUP], b: [f64; GROUP]) {
    for (x, y) in big.iter_mut().zip(b) {
        *x = max(*x, y);
    }
}

/// [`rotate`] on every lane of a group whose |a_PQ| > `gate`, the same
/// operations (branch-free: `rotate`'s two formulas for t become one
/// division, sign(τ)/(|τ| + √(1 + τ²)) or 0.5/τ, the same bits since the
/// first denominator is positive); the other lanes keep their values (a
/// bitwise select), and when none rotates the group skips the work. Returns
/// each lane's |a_PQ| if it rotated, else 0.
#[inline(always)]
fn rotate_lanes<const P: usize, const Q: usize>(u: &mut Group, gate: &[f64; GROUP]) -> [f64; GROUP] {
    let apq = Lanes(u[idx(P, Q)]);
    let on = apq.abs().gt(Lanes(*gate));
    if on.none() {
        return [0.0; GROUP];
    }
    let (app, aqq) = (Lanes(u[idx(P, P)]), Lanes(u[idx(Q, Q)]));
    let tau = (aqq - app) / (Lanes::splat(2.0) * apq);
    let one = Lanes::splat(1.0);
    let near = tau.abs().lt(Lanes::splat(1e150));
    let num = near.select(one.copysign(tau), Lanes::splat(0.5));
    let den = near.select(tau.abs() + (one + tau * tau).sqrt(), tau);
    let t = num / den;
    let c = one / (one + t * t).sqrt();
    let sn = t * c;
    u[idx(P, P)] = on.select(app - t * apq, app).0;
    u[idx(Q, Q)] = on.select(aqq + t * apq, aqq).0;
    u[idx(P, Q)] = on.select(Lanes::splat(0.0), apq).0;
    let mut r = 0;
    while r < 4 {
        if r != P && r != Q {
            let (rp, rq) = (Lanes(u[idx(r, P)]), Lanes(u[idx(r, Q)]));
            u[idx(r, P)] = on.select(c * rp - sn * rq, rp).0;
            u[idx(r, Q)] = on.select(sn * rp + c * rq, rq).0;
        }
        r += 1;
    }
    on.select(apq.abs(), Lanes::splat(0.0)).0
}

/// A group's lanes as one value: lane-wise IEEE operations written as loops
/// over the lanes (which LLVM turns into vector instructions), each the
/// same operation as the scalar one, so the same bits.
#[derive(Clone, Copy)]
struct Lanes([f64; GROUP]);

/// A lane mask: all ones (true) or zero per lane.
#[derive(Clone, Copy)]
struct Mask([u64; GROUP]);

impl Lanes {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; GROUP])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self.0;
        for v in o.iter_mut() {
            *v = f(*v);
        }
        Lanes(o)
    }
    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut o = self.0;
        for (x, y) in o.iter_mut().zip(b.0) {
            *x = f(*x, y);
        }
        Lanes(o)
    }
    #[inline(always)]
    fn cmp(self, b: Self, f: impl Fn(f64, f64) -> bool) -> Mask {
        let mut m = [0u64; GROUP];
        for (k, (x, y)) in m.iter_mut().zip(self.0.iter().zip(b.0)) {
            *k = if f(*x, y) { !0 } else { 0 };
        }
        Mask(m)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline(always)]
    fn gt(self, b: Self) -> Mask {
        self.cmp(b, |x, y| x > y)
    }
    #[inline(always)]
    fn lt(self, b: Self) -> Mask {
        self.cmp(b, |x, y| x < y)
    }
}

impl Mask {
    /// Lane by lane: `a` where the mask is set, else `b` (the bits of one
    /// or the other).
    #[inline(always)]
    fn select(self, a: Lanes, b: Lanes) -> Lanes {
        let mut o = [0.0; GROUP];
        for (i, x) in o.iter_mut().enumerate() {
            *x = f64::from_bits((a.0[i].to_bits() & self.0[i]) | (b.0[i].to_bits() & !self.0[i]));
        }
        Lanes(o)
    }
    #[inline(always)]
    fn none(self) -> bool {
        self.0.iter().fold(0, |a, m| a | m) == 0
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl core::ops::$tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, b: Lanes) -> Lanes {
                self.zip(b, |x, y| x $op y)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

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

    /// The matrices of the tests above (a few of each kind), with signed
    /// zeros, NaN and ±∞ lanes, and diagonal ones, in a mixed order: every
    /// chunk of a batch holds lanes of different kinds and sweep counts.
    fn batch_matrices() -> Vec<[[f64; 4]; 4]> {
        let mut rng = crate::prng::SplitMix64::new(61);
        let mut mats = Vec::new();
        for trial in 0..100 {
            let (m, _) = integer_rotation(&mut rng);
            let mut ri = |k: f64| rng.uniform(-k, k).round();
            let x = ri(1e5);
            let lam = match trial % 4 {
                0 => [ri(1e5), ri(1e5), ri(1e5), ri(1e5)],
                1 => [x, x, ri(1e5), x],
                2 => [0.0, 0.0, ri(10.0), ri(1e5)],
                _ => [x, x + 1.0, x + 2.0, -x],
            };
            let a = to_arr(&(m * Matrix4::from_diagonal(&nalgebra::Vector4::from(lam)) * m.transpose()));
            mats.push(a);
            mats.push(scaled(&a, SCALES[trial % SCALES.len()] / fro(&a).max(1.0)));
            mats.push(scaled(&a, 2f64.powi([-1000, -450, 450, 1000][trial % 4])));
            let b = random_sym(&mut || rng.uniform(-1.0, 1.0));
            mats.push(scaled(&b, SCALES[trial % SCALES.len()]));
            // nearly diagonal: few rotations, Kato–Temple stops
            let mut c = random_sym(&mut || 1e-9 * rng.uniform(-1.0, 1.0));
            for (i, row) in c.iter_mut().enumerate() {
                row[i] = rng.uniform(-1.0, 1.0);
            }
            mats.push(c);
        }
        // diagonal, with signed zeros (kept bit for bit: -0 is the minimum of the first)
        let mut d = [[-0.0; 4]; 4];
        (d[0][0], d[1][1], d[2][2], d[3][3]) = (-0.0, 1.0, 2.0, 3.0);
        mats.push(d);
        (d[0][0], d[1][1], d[2][2], d[3][3]) = (5.0, -2.0, 0.0, -0.0);
        mats.push(d);
        mats.push([[0.0; 4]; 4]);
        mats.push([[-0.0; 4]; 4]);
        // a rotation in one plane, signed zeros elsewhere
        let mut e = [[-0.0; 4]; 4];
        (e[0][0], e[1][1], e[0][1], e[1][0], e[2][2], e[3][3]) = (1.0, 2.0, 0.5, 0.5, -0.0, 3.0);
        mats.push(e);
        // subnormal and near f64::MAX (power_of_two_scaling_is_exact_at_any_magnitude)
        let tiny = f64::from_bits(1);
        let mut f = [[0.0; 4]; 4];
        (f[0][0], f[1][1], f[0][1], f[1][0], f[2][2], f[3][3]) =
            (3.0 * tiny, 3.0 * tiny, tiny, tiny, 5.0 * tiny, 5.0 * tiny);
        mats.push(f);
        let mut g = [[0.0; 4]; 4];
        (g[0][0], g[0][1], g[1][0], g[1][1]) = (0.9 * f64::MAX, 0.1 * f64::MAX, 0.1 * f64::MAX, -0.9 * f64::MAX);
        mats.push(g);
        // |τ| ≥ 1e150 (rotate's second formula): a_pq tiny against a_qq − a_pp
        let mut h = [[0.0; 4]; 4];
        (h[0][0], h[1][1], h[0][1], h[1][0], h[2][2], h[3][3]) = (0.0, 1.0, 1e-160, 1e-160, 2.0, 3.0);
        mats.push(h);
        mats.push(scaled(&h, 1e-150));
        // non-finite lanes
        let base = mats[0];
        for (k, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY].into_iter().enumerate() {
            for (i, j) in [(0, 0), (1, 3), (2, 3), (3, 3)] {
                let mut b = scaled(&base, 1.0 + k as f64);
                b[i][j] = bad;
                b[j][i] = bad;
                mats.push(b);
            }
        }
        // mix the kinds
        for i in (1..mats.len()).rev() {
            let j = (rng.next_f64() * (i + 1) as f64) as usize;
            mats.swap(i, j.min(i));
        }
        mats
    }

    /// The batched form against [`sym4_min_eigenvalue`] bit for bit, for
    /// every batch length 1..=2·LANES + 1 (full chunks, padded tails, one
    /// lane in the last chunk), on the AVX2 and the baseline kernel; the
    /// lockstep kernel's sweep counts against the single form's.
    #[test]
    fn batch_matches_single_bit_for_bit() {
        let mats = batch_matrices();
        let want: Vec<u64> = mats.iter().map(|a| sym4_min_eigenvalue(a).to_bits()).collect();
        let sweeps: Vec<usize> = mats.iter().map(|a| sym4_min_eigenvalue_sweeps(a).1).collect();
        // the set is not trivial: NaN, signed zeros, 1 to several sweeps
        assert!(want.iter().any(|&b| f64::from_bits(b).is_nan()));
        assert!(want.iter().any(|&b| b == (-0.0f64).to_bits()));
        let (lo, hi) = (sweeps.iter().filter(|&&s| s > 0).min(), sweeps.iter().max());
        assert!(lo == Some(&1) && *hi.unwrap() >= 4, "sweeps {lo:?}..{hi:?}");
        for avx2 in [false, true] {
            crate::dispatch::set_avx2(avx2);
            for len in 1..=2 * LANES + 1 {
                let mut out = vec![0.0; len];
                for start in (0..mats.len() - len).step_by(len.min(5)) {
                    sym4_min_eigenvalues(&mats[start..start + len], &mut out);
                    for (k, o) in out.iter().enumerate() {
                        assert_eq!(
                            o.to_bits(),
                            want[start + k],
                            "avx2 {avx2}, batch of {len} at {start}, lane {k}: {o:e} vs {:e} for {:?}",
                            f64::from_bits(want[start + k]),
                            mats[start + k]
                        );
                    }
                }
            }
            // the kernel itself: minima and sweep counts of each lane
            for start in (0..mats.len() - LANES).step_by(3) {
                let live = 1 + start % LANES;
                let mut a = [[[7.0; 4]; 4]; LANES];
                a[..live].copy_from_slice(&mats[start..start + live]);
                let (min, n) = min_eigenvalues_lanes(&a, live);
                for l in 0..LANES {
                    if l < live {
                        assert_eq!(min[l].to_bits(), want[start + l], "avx2 {avx2}, lane {l}");
                        assert_eq!(n[l], sweeps[start + l], "avx2 {avx2}, lane {l}");
                    } else {
                        assert!(min[l].is_nan() && n[l] == 0, "unused lane {l}");
                    }
                }
            }
        }
        crate::dispatch::set_avx2(true);
        // the closure form builds the same matrices
        let mut out = vec![0.0; mats.len()];
        sym4_min_eigenvalues_with(&mut out, |k| mats[k]);
        assert_eq!(out.iter().map(|o| o.to_bits()).collect::<Vec<_>>(), want);
        sym4_min_eigenvalues(&[], &mut []);
    }

    #[test]
    #[should_panic(expected = "2 matrices, 3 outputs")]
    fn batch_lengths_must_agree() {
        sym4_min_eigenvalues(&[[[0.0; 4]; 4]; 2], &mut [0.0; 3]);
    }
}
