//! Discrete LQR: time-varying Riccati recursions, the LQ subproblem and the DARE.
//!
//! Conventions (trep `dlqr`, MODEL_SPEC §6): the feedback is `u = ū − K (x − x̄)`; every
//! Riccati step symmetrises `P ← (P + Pᵀ)/2`. All functions work on fixed-size `nalgebra`
//! matrices and write into caller-provided slices: nothing here allocates.

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::error::LqrError;

/// Default relative tolerance of [`dare`]: `‖P_{i+1} − P_i‖_max ≤ tol · max(1, ‖P_{i+1}‖_max)`.
pub const DARE_DEFAULT_TOLERANCE: f64 = 1e-12;
/// Default iteration cap of [`dare`].
pub const DARE_DEFAULT_MAX_ITERATIONS: usize = 100_000;

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), LqrError> {
    if expected == got {
        Ok(())
    } else {
        Err(LqrError::Dimension {
            what,
            expected,
            got,
        })
    }
}

/// One Riccati step of the LQR recursion, in place: given `P = P_{k+1}`, returns
/// `K_k = Γ⁻¹BᵀPA` with `Γ = R + BᵀPB` (Cholesky) and overwrites `P` with
/// `P_k = Q + AᵀPA − (BᵀPA)ᵀK`, symmetrised. `None` when `Γ` is not positive definite.
#[inline(always)]
pub fn riccati_step<const NX: usize, const NU: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SMatrix<f64, NX, NU>,
    q: &SMatrix<f64, NX, NX>,
    r: &SMatrix<f64, NU, NU>,
    p: &mut SMatrix<f64, NX, NX>,
) -> Option<SMatrix<f64, NU, NX>> {
    let at = a.transpose();
    let pa = mul(p, a);
    let pb = mul(p, b);
    // (BᵀPA)ᵀ = AᵀPB for symmetric P (the long inner dimension vectorises better).
    let bpa_t = mul(&at, &pb);
    let gamma = r + mul(&b.transpose(), &pb);
    let chol = Cholesky::new(gamma)?;
    let k = chol.solve(&bpa_t.transpose());
    let mut pn = q + mul(&at, &pa) - mul(&bpa_t, &k);
    symmetrize(&mut pn);
    *p = pn;
    Some(k)
}

/// `a * b` for small fixed-size matrices, written as column axpys over the contiguous
/// column-major storage so that the compiler unrolls and vectorises it.
#[inline(always)]
fn mul<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    let a = &a.data.0;
    let b = &b.data.0;
    let mut out = SMatrix::<f64, R, C>::zeros();
    let o = &mut out.data.0;
    for j in 0..C {
        for l in 0..K {
            let blj = b[j][l];
            for i in 0..R {
                o[j][i] += a[l][i] * blj;
            }
        }
    }
    out
}

/// Solves `G X = M` and `G y = c` in place by Gaussian elimination with partial pivoting
/// (LU). Returns `false` when a pivot is zero (or not finite).
#[inline]
fn lu_solve2<const N: usize, const M: usize>(
    mut g: SMatrix<f64, N, N>,
    x: &mut SMatrix<f64, N, M>,
    y: &mut SVector<f64, N>,
) -> bool {
    for col in 0..N {
        let mut piv = col;
        let mut best = g[(col, col)].abs();
        for row in (col + 1)..N {
            let v = g[(row, col)].abs();
            if v > best {
                best = v;
                piv = row;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if piv != col {
            g.swap_rows(piv, col);
            x.swap_rows(piv, col);
            y.swap_rows(piv, col);
        }
        let d = g[(col, col)];
        for row in (col + 1)..N {
            let f = g[(row, col)] / d;
            if f != 0.0 {
                for j in col..N {
                    g[(row, j)] -= f * g[(col, j)];
                }
                for j in 0..M {
                    x[(row, j)] -= f * x[(col, j)];
                }
                y[row] -= f * y[col];
            }
        }
    }
    for col in (0..N).rev() {
        let d = g[(col, col)];
        for j in 0..M {
            let mut s = x[(col, j)];
            for i in (col + 1)..N {
                s -= g[(col, i)] * x[(i, j)];
            }
            x[(col, j)] = s / d;
        }
        let mut s = y[col];
        for i in (col + 1)..N {
            s -= g[(col, i)] * y[i];
        }
        y[col] = s / d;
    }
    true
}

#[inline]
fn symmetrize<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for j in 0..N {
        for i in (j + 1)..N {
            let s = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = s;
            p[(j, i)] = s;
        }
    }
}

/// Time-varying LQR (trep `solve_tv_lqr`): `P_N = Qf`; for `k = N−1..0`,
/// `Γ = R + B_kᵀPB_k`, `K_k = Γ⁻¹B_kᵀPA_k`, `P ← Q + A_kᵀPA_k − (B_kᵀPA_k)ᵀK_k`, then
/// `P ← (P + Pᵀ)/2`. Writes `K` (`N` gains, feedback `u = ū − K(x − x̄)`) and `P`
/// (`N + 1` matrices, `p_out[N] = Qf`).
///
/// # Errors
/// [`LqrError::Dimension`] when `b`, `k_out` do not have `a.len()` entries or `p_out` does
/// not have `a.len() + 1`; [`LqrError::NotPositiveDefinite`] with the stage `k` where the
/// Cholesky factorisation of `Γ` failed (the outputs for stages `> k` are written).
pub fn tv_lqr<const NX: usize, const NU: usize>(
    a: &[SMatrix<f64, NX, NX>],
    b: &[SMatrix<f64, NX, NU>],
    q: &SMatrix<f64, NX, NX>,
    r: &SMatrix<f64, NU, NU>,
    qf: &SMatrix<f64, NX, NX>,
    k_out: &mut [SMatrix<f64, NU, NX>],
    p_out: &mut [SMatrix<f64, NX, NX>],
) -> Result<(), LqrError> {
    let n = a.len();
    check_len("B", n, b.len())?;
    check_len("K", n, k_out.len())?;
    check_len("P", n + 1, p_out.len())?;
    tv_lqr_dispatch(a, b, q, r, qf, k_out, Some(p_out)).map(|_| ())
}

multiversion! {
    /// The backward pass shared by [`tv_lqr`] and [`tv_lqr_gains`]; lengths are checked.
    fn tv_lqr_dispatch / tv_lqr_fast<const NX: usize, const NU: usize>(
        a: &[SMatrix<f64, NX, NX>],
        b: &[SMatrix<f64, NX, NU>],
        q: &SMatrix<f64, NX, NX>,
        r: &SMatrix<f64, NU, NU>,
        qf: &SMatrix<f64, NX, NX>,
        k_out: &mut [SMatrix<f64, NU, NX>],
        p_out: Option<&mut [SMatrix<f64, NX, NX>]>,
    ) -> Result<SMatrix<f64, NX, NX>, LqrError> {
        let mut p_out = p_out;
        let n = a.len();
        let mut p = *qf;
        if let Some(po) = p_out.as_deref_mut() {
            po[n] = p;
        }
        for k in (0..n).rev() {
            if crate::cancel::at(k) {
                return Err(LqrError::Interrupted);
            }
            k_out[k] = riccati_step(&a[k], &b[k], q, r, &mut p)
                .ok_or(LqrError::NotPositiveDefinite { stage: k })?;
            if let Some(po) = p_out.as_deref_mut() {
                po[k] = p;
            }
        }
        Ok(p)
    }
}

/// Whether the AVX2+FMA builds of the hot kernels can run on this CPU (detected once and
/// cached by `std`). On other architectures: `false`.
#[inline]
pub(crate) fn fast_path() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Declares a hot kernel once and builds it twice: `$fast`, compiled with AVX2+FMA, and
/// `$name`, which calls `$fast` when [`fast_path`] holds and runs the portable build of the
/// same body otherwise. Results of the two builds differ only by rounding (fused
/// multiply-adds).
///
/// ```text
/// multiversion! {
///     /// Docs of the kernel.
///     pub(crate) fn name / name_fast<const NX: usize; S: Bound<NX>>(a: &S, b: usize) -> f64 {
///         body
///     }
/// }
/// ```
///
/// Generic parameters: the const ones first, then (after `;`) the type parameters with
/// one bound each. Arguments are plain identifiers (rebind inside the body for `mut`).
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident / $fast:ident
        < $(const $c:ident : usize),* $(; $($t:ident : $bound:path),+)? >
        ( $($arg:ident : $ty:ty),* $(,)? ) -> $ret:ty
        $body:block
    ) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[allow(clippy::too_many_arguments)]
        fn $fast<$($($t: $bound,)+)? $(const $c: usize),*>($($arg: $ty),*) -> $ret $body

        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name<$($($t: $bound,)+)? $(const $c: usize),*>($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                if $crate::lqr::fast_path() {
                    // SAFETY: the CPU supports the features `$fast` is compiled for.
                    return unsafe { $fast($($arg),*) };
                }
            }
            $body
        }
    };
}
pub(crate) use multiversion;

multiversion! {
    fn tv_lq_dispatch / tv_lq_fast<const NX: usize, const NU: usize>(
        prob: &LqProblem<'_, NX, NU>,
        k_out: &mut [SMatrix<f64, NU, NX>],
        c_out: &mut [SVector<f64, NU>],
    ) -> Result<(), LqrError> {
        let n = prob.horizon();
        let mut p = prob.q_xx[n];
        let mut bv = prob.q_x[n];
        for k in (0..n).rev() {
            if crate::cancel::at(k) {
                return Err(LqrError::Interrupted);
            }
            let (kk, cc) = lq_step(
                &prob.a[k],
                &prob.b[k],
                &prob.q_xx[k],
                &prob.s_xu[k],
                &prob.r_uu[k],
                &prob.q_x[k],
                &prob.r_u[k],
                &mut p,
                &mut bv,
            )
            .ok_or(LqrError::Singular { stage: k })?;
            k_out[k] = kk;
            c_out[k] = cc;
        }
        Ok(())
    }
}

/// Like [`tv_lqr`] but keeps only the gains (the cost-to-go matrices are not stored).
/// Returns `P_0`.
///
/// # Errors
/// As [`tv_lqr`].
pub fn tv_lqr_gains<const NX: usize, const NU: usize>(
    a: &[SMatrix<f64, NX, NX>],
    b: &[SMatrix<f64, NX, NU>],
    q: &SMatrix<f64, NX, NX>,
    r: &SMatrix<f64, NU, NU>,
    qf: &SMatrix<f64, NX, NX>,
    k_out: &mut [SMatrix<f64, NU, NX>],
) -> Result<SMatrix<f64, NX, NX>, LqrError> {
    let n = a.len();
    check_len("B", n, b.len())?;
    check_len("K", n, k_out.len())?;
    tv_lqr_dispatch(a, b, q, r, qf, k_out, None)
}

/// The LQ subproblem of MODEL_SPEC §6.4 (trep `solve_tv_lq`):
///
/// minimise `Σ_k [q_kᵀδx_k + r_kᵀδu_k + ½(δx_kᵀQ_kδx_k + 2δx_kᵀS_kδu_k + δu_kᵀR_kδu_k)]
/// + q_Nᵀδx_N + ½δx_NᵀQ_Nδx_N` subject to `δx_{k+1} = A_kδx_k + B_kδu_k`.
///
/// Slices: `a`, `b`, `s_xu`, `r_uu`, `r_u` have `N` entries; `q_xx`, `q_x` have `N + 1`
/// (the last is the terminal term).
#[derive(Debug, Clone, Copy)]
pub struct LqProblem<'a, const NX: usize, const NU: usize> {
    /// `A_k`, `N` entries.
    pub a: &'a [SMatrix<f64, NX, NX>],
    /// `B_k`, `N` entries.
    pub b: &'a [SMatrix<f64, NX, NU>],
    /// `Q_k`, `N + 1` entries (`Q_N` last).
    pub q_xx: &'a [SMatrix<f64, NX, NX>],
    /// `S_k` (cross term `δxᵀSδu`), `N` entries.
    pub s_xu: &'a [SMatrix<f64, NX, NU>],
    /// `R_k`, `N` entries.
    pub r_uu: &'a [SMatrix<f64, NU, NU>],
    /// `q_k`, `N + 1` entries (`q_N` last).
    pub q_x: &'a [SVector<f64, NX>],
    /// `r_k`, `N` entries.
    pub r_u: &'a [SVector<f64, NU>],
}

impl<const NX: usize, const NU: usize> LqProblem<'_, NX, NU> {
    /// Horizon `N` (number of stages).
    pub fn horizon(&self) -> usize {
        self.a.len()
    }

    fn check(&self) -> Result<(), LqrError> {
        let n = self.a.len();
        check_len("B", n, self.b.len())?;
        check_len("Q_xx", n + 1, self.q_xx.len())?;
        check_len("S_xu", n, self.s_xu.len())?;
        check_len("R_uu", n, self.r_uu.len())?;
        check_len("q_x", n + 1, self.q_x.len())?;
        check_len("r_u", n, self.r_u.len())
    }
}

/// Backward recursion of the LQ subproblem: `P = Q_N`, `b = q_N`; for `k = N−1..0`,
/// `Γ = R_k + B_kᵀPB_k` (LU), `K_k = Γ⁻¹(B_kᵀPA_k + S_kᵀ)`, `C_k = Γ⁻¹(B_kᵀb + r_k)`,
/// `b ← q_k − K_kᵀr_k + (A_k − B_kK_k)ᵀb`, `P ← Q_k + A_kᵀPA_k − (B_kᵀPA_k + S_kᵀ)ᵀK_k`,
/// `P ← (P + Pᵀ)/2`. The optimal inputs are `δu_k = −K_kδx_k − C_k`.
///
/// `Γ` is only required to be invertible (LU), as in trep: with a Newton model it may be
/// indefinite, and the caller detects a non-descent direction from its directional derivative.
///
/// # Errors
/// [`LqrError::Dimension`] on inconsistent lengths (`k_out`, `c_out` need `N` entries);
/// [`LqrError::Singular`] with the stage where `Γ` is singular.
pub fn solve_tv_lq<const NX: usize, const NU: usize>(
    prob: &LqProblem<'_, NX, NU>,
    k_out: &mut [SMatrix<f64, NU, NX>],
    c_out: &mut [SVector<f64, NU>],
) -> Result<(), LqrError> {
    prob.check()?;
    let n = prob.horizon();
    check_len("K", n, k_out.len())?;
    check_len("C", n, c_out.len())?;
    tv_lq_dispatch(prob, k_out, c_out)
}

/// One stage of the LQ subproblem's backward recursion ([`solve_tv_lq`]), in place: given
/// `P = P_{k+1}` and `b = b_{k+1}`, returns `(K_k, C_k)` and overwrites `P`, `b` with
/// `P_k`, `b_k`; `None` when `Γ` is singular or the gains are not finite (then `P`, `b` are
/// unchanged). [`solve_tv_lq`] is this step for `k = N−1..0`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn lq_step<const NX: usize, const NU: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SMatrix<f64, NX, NU>,
    q_xx: &SMatrix<f64, NX, NX>,
    s: &SMatrix<f64, NX, NU>,
    r_uu: &SMatrix<f64, NU, NU>,
    q_x: &SVector<f64, NX>,
    r_u: &SVector<f64, NU>,
    p: &mut SMatrix<f64, NX, NX>,
    bv: &mut SVector<f64, NX>,
) -> Option<(SMatrix<f64, NU, NX>, SVector<f64, NU>)> {
    let at = a.transpose();
    let bt = b.transpose();
    let pa = mul(p, a);
    let pb = mul(p, b);
    // Mᵀ = (BᵀPA + Sᵀ)ᵀ = AᵀPB + S for symmetric P.
    let m_t = mul(&at, &pb) + s;
    let gamma = r_uu + mul(&bt, &pb);
    let mut kk: SMatrix<f64, NU, NX> = m_t.transpose();
    let rhs = mul(&bt, bv) + r_u;
    let mut cc: SVector<f64, NU> = rhs;
    if !lu_solve2(gamma, &mut kk, &mut cc)
        || !kk.iter().all(|v| v.is_finite())
        || !cc.iter().all(|v| v.is_finite())
    {
        return None;
    }
    // b ← q − Kᵀr + (A − BK)ᵀb = q + Aᵀb − Kᵀ(r + Bᵀb).
    *bv = q_x + mul(&at, bv) - mul(&kk.transpose(), &rhs);
    // P ← Q + AᵀPA − MᵀK.
    let mut pn = q_xx + mul(&at, &pa) - mul(&m_t, &kk);
    symmetrize(&mut pn);
    *p = pn;
    Some((kk, cc))
}

/// Forward pass of the LQ solution: `δx_0 = 0`, `δu_k = −K_kδx_k − C_k`,
/// `δx_{k+1} = A_kδx_k + B_kδu_k`. `dx` has `N + 1` entries, the others `N`.
///
/// # Panics
/// When the slice lengths are inconsistent.
#[inline(always)]
pub fn lq_forward<const NX: usize, const NU: usize>(
    a: &[SMatrix<f64, NX, NX>],
    b: &[SMatrix<f64, NX, NU>],
    k: &[SMatrix<f64, NU, NX>],
    c: &[SVector<f64, NU>],
    dx: &mut [SVector<f64, NX>],
    du: &mut [SVector<f64, NU>],
) {
    let n = a.len();
    assert!(
        b.len() == n && k.len() == n && c.len() == n && du.len() == n && dx.len() == n + 1,
        "lq_forward: inconsistent slice lengths"
    );
    dx[0] = SVector::zeros();
    for i in 0..n {
        let u = -(k[i] * dx[i]) - c[i];
        du[i] = u;
        dx[i + 1] = a[i] * dx[i] + b[i] * u;
    }
}

/// The infinite-horizon solution returned by [`dare`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DareSolution<const NX: usize, const NU: usize> {
    /// Stationary gain, feedback `u = ū − K (x − x̄)`.
    pub k: SMatrix<f64, NU, NX>,
    /// Stationary cost-to-go matrix `P`.
    pub p: SMatrix<f64, NX, NX>,
    /// Riccati iterations taken.
    pub iterations: usize,
}

/// Discrete algebraic Riccati equation by Riccati iteration from `P = Q`:
/// `P ← Q + AᵀPA − (BᵀPA)ᵀ(R + BᵀPB)⁻¹BᵀPA` (symmetrised) until
/// `‖ΔP‖_max ≤ tolerance · max(1, ‖P‖_max)`. Returns `K = (R + BᵀPB)⁻¹BᵀPA` for the
/// converged `P`. Use [`DARE_DEFAULT_TOLERANCE`] and [`DARE_DEFAULT_MAX_ITERATIONS`] unless
/// you need otherwise.
///
/// # Errors
/// [`LqrError::NotPositiveDefinite`] (stage = the iteration) when `R + BᵀPB` is not
/// positive definite, [`LqrError::NonFinite`] when `P` blows up, and
/// [`LqrError::DareNotConverged`] when `max_iterations` is reached (for example when
/// `(A, B)` is not stabilisable).
pub fn dare<const NX: usize, const NU: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SMatrix<f64, NX, NU>,
    q: &SMatrix<f64, NX, NX>,
    r: &SMatrix<f64, NU, NU>,
    tolerance: f64,
    max_iterations: usize,
) -> Result<DareSolution<NX, NU>, LqrError> {
    let mut p = *q;
    let mut residual = f64::INFINITY;
    for it in 0..max_iterations {
        if crate::cancel::at(it) {
            return Err(LqrError::Interrupted);
        }
        let prev = p;
        riccati_step(a, b, q, r, &mut p).ok_or(LqrError::NotPositiveDefinite { stage: it })?;
        if !p.iter().all(|v| v.is_finite()) {
            return Err(LqrError::NonFinite("P"));
        }
        let scale = p.amax().max(1.0);
        residual = (p - prev).amax() / scale;
        if residual <= tolerance {
            let mut pk = p;
            let k = riccati_step(a, b, q, r, &mut pk)
                .ok_or(LqrError::NotPositiveDefinite { stage: it + 1 })?;
            return Ok(DareSolution {
                k,
                p,
                iterations: it + 1,
            });
        }
    }
    Err(LqrError::DareNotConverged {
        iterations: max_iterations,
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Vector1};

    #[test]
    fn scalar_riccati_closed_form() {
        // x+ = a x + b u, cost q x² + r u²: one step from P = p gives
        // K = b p a / (r + b² p), P = q + a² p r / (r + b² p).
        let (a, b, q, r, pf) = (1.3, 0.7, 2.0, 0.5, 3.0);
        let am = [Matrix1::new(a); 3];
        let bm = [Matrix1::new(b); 3];
        let mut k = [Matrix1::zeros(); 3];
        let mut p = [Matrix1::zeros(); 4];
        tv_lqr(
            &am,
            &bm,
            &Matrix1::new(q),
            &Matrix1::new(r),
            &Matrix1::new(pf),
            &mut k,
            &mut p,
        )
        .unwrap();
        let mut pe = pf;
        for i in (0..3).rev() {
            let ke = b * pe * a / (r + b * b * pe);
            pe = q + a * a * pe * r / (r + b * b * pe);
            assert!((k[i][0] - ke).abs() < 1e-14);
            assert!((p[i][0] - pe).abs() < 1e-13);
        }
        // Scalar DARE: b²P² + (r − a²r − qb²)P − qr = 0, positive root.
        let d = dare(
            &Matrix1::new(a),
            &Matrix1::new(b),
            &Matrix1::new(q),
            &Matrix1::new(r),
            1e-14,
            10_000,
        )
        .unwrap();
        let bb = r - a * a * r - q * b * b;
        let pstar = (-bb + (bb * bb + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        assert!((d.p[0] - pstar).abs() < 1e-10 * pstar);
        assert!((d.k[0] - b * pstar * a / (r + b * b * pstar)).abs() < 1e-10);
        let _ = Vector1::new(0.0);
    }

    #[test]
    fn not_positive_definite_reports_stage() {
        let am = [Matrix1::new(1.0); 4];
        let bm = [Matrix1::new(1.0); 4];
        let mut k = [Matrix1::zeros(); 4];
        let mut p = [Matrix1::zeros(); 5];
        // R = -5, P_N = 1: Γ = -4 at the last stage.
        let e = tv_lqr(
            &am,
            &bm,
            &Matrix1::new(1.0),
            &Matrix1::new(-5.0),
            &Matrix1::new(1.0),
            &mut k,
            &mut p,
        )
        .unwrap_err();
        assert_eq!(e, LqrError::NotPositiveDefinite { stage: 3 });
        let e = tv_lqr(
            &am,
            &bm,
            &Matrix1::new(1.0),
            &Matrix1::new(1.0),
            &Matrix1::new(1.0),
            &mut k,
            &mut p[..4],
        )
        .unwrap_err();
        assert!(matches!(e, LqrError::Dimension { what: "P", .. }));
    }

    #[test]
    fn dare_not_converged_for_unstabilisable() {
        // Unstable and uncontrollable mode: P grows without bound.
        let a = SMatrix::<f64, 2, 2>::new(2.0, 0.0, 0.0, 0.5);
        let b = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
        let e = dare(&a, &b, &SMatrix::identity(), &Matrix1::new(1.0), 1e-12, 50).unwrap_err();
        assert!(matches!(
            e,
            LqrError::DareNotConverged { iterations: 50, .. }
        ));
    }
}
