//! The DEL equations of one step and their linear algebra: the residual, the Newton
//! matrix `J = [[K, −G1ᵀ], [G2, 0]]` by blocks, its solve by the Schur complement and its
//! inverse at the root (which the derivatives start from).

use nalgebra::{SMatrix, SVector};

use super::midpoint::{MidpointStageData, MidpointVI};
use crate::error::StepError;
use crate::mechanics::{Mechanics, PhaseGradient, PhaseHessian};

/// `true` if every value is finite (branch-free, so it vectorizes).
#[inline(always)]
pub(crate) fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// Blocks `dt · T_aᵀ H T_b` of a phase Hessian mapped to the endpoint configurations
/// `(q1, q2)` by `q_mid = (q1 + q2)/2`, `q̇_mid = (q2 − q1)/dt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EndpointBlocks<const NQ: usize> {
    pub(crate) b11: SMatrix<f64, NQ, NQ>,
    pub(crate) b12: SMatrix<f64, NQ, NQ>,
    pub(crate) b22: SMatrix<f64, NQ, NQ>,
}

/// Maps a phase Hessian `H` over `(q_mid, q̇_mid)` to `scale · T_aᵀ H T_b`.
#[inline]
pub(crate) fn endpoint_blocks<const NQ: usize>(
    h: &PhaseHessian<NQ>,
    dt: f64,
    scale: f64,
) -> EndpointBlocks<NQ> {
    let qq = h.qq * (0.25 * scale);
    let sym = (h.qv + h.qv.transpose()) * (0.5 * scale / dt);
    let skew = (h.qv - h.qv.transpose()) * (0.5 * scale / dt);
    let vv = h.vv * (scale / (dt * dt));
    EndpointBlocks {
        b11: qq - sym + vv,
        b12: qq + skew - vv,
        b22: qq + sym + vv,
    }
}

impl<
    M,
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
    const NX: usize,
> MidpointVI<M, NQ, ND, NK, NC, NS, NX>
where
    M: Mechanics<NQ, ND, NK, NC>,
{
    /// Splits a state into `(q, p)` (the kinematic velocities are not used by the map).
    #[inline(always)]
    pub(crate) fn split_state(x: &SVector<f64, NX>) -> (SVector<f64, NQ>, SVector<f64, ND>) {
        (
            x.fixed_rows::<NQ>(0).into_owned(),
            x.fixed_rows::<ND>(NQ).into_owned(),
        )
    }

    /// `q(k+1) = (q_d(k+1), ρ)`.
    #[inline(always)]
    pub(crate) fn join_q(qd: &SVector<f64, ND>, rho: &SVector<f64, NK>) -> SVector<f64, NQ> {
        let mut q = SVector::<f64, NQ>::zeros();
        q.fixed_rows_mut::<ND>(0).copy_from(qd);
        q.fixed_rows_mut::<NK>(ND).copy_from(rho);
        q
    }

    /// Midpoint `(q_mid, q̇_mid)`.
    #[inline(always)]
    pub(crate) fn midpoint(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
    ) -> (SVector<f64, NQ>, SVector<f64, NQ>) {
        ((q1 + q2) * 0.5, (q2 - q1) * self.inv_dt)
    }

    /// The dynamic part `F_d` of the DEL residual, the constraint `h(q2)`, and the gradient
    /// of `L` at the midpoint (from which the step's `p(k+1)` follows at the root).
    #[inline(always)]
    pub(super) fn residual_parts(
        &self,
        q1: &SVector<f64, NQ>,
        p1: &SVector<f64, ND>,
        q2: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
        dh1: &SMatrix<f64, NC, NQ>,
    ) -> (SVector<f64, ND>, SVector<f64, NC>, PhaseGradient<NQ>) {
        let dt = self.dt;
        let (qm, vm) = self.midpoint(q1, q2);
        let g = self.mechanics.lagrangian_gradient(&qm, &vm);
        let force = self.mechanics.force(&qm, &vm);
        let ct = dh1.transpose() * lambda;
        // F_d = p1 + D1 L_d + Δt F − G1ᵀλ, summed as two halves: the velocity-dependent
        // terms, which carry Newton's critical path, join last.
        let slow = p1 + g.q.fixed_rows::<ND>(0) * (0.5 * dt) - ct.fixed_rows::<ND>(0);
        let fast = force * dt - g.v.fixed_rows::<ND>(0);
        let fd = slow + fast;
        (fd, self.mechanics.constraint(q2), g)
    }

    /// Inverts a small square matrix (closed form up to `4 × 4`, LU beyond); `None` if its
    /// determinant is zero. Non-finite results inside Newton show up as a non-finite
    /// residual at the next iterate; the stored inverse at the root is checked.
    #[inline(always)]
    pub(super) fn invert_small<const N: usize>(
        m: &SMatrix<f64, N, N>,
    ) -> Option<SMatrix<f64, N, N>> {
        let mut inv = *m;
        if inv.try_inverse_mut() {
            Some(inv)
        } else {
            None
        }
    }

    /// `K = ∂F_d/∂q_d(k+1)` (`ND × ND`) at `(q1, q2)`, the dynamic block of the DEL
    /// Jacobian `J = [[K, −G1ᵀ], [G2, 0]]` (`G1 = ∂h/∂q_d(q1)`, fixed over a step, and
    /// `G2 = ∂h/∂q_d(q2)`).
    #[inline(always)]
    pub(super) fn newton_block(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
    ) -> SMatrix<f64, ND, ND> {
        let dt = self.dt;
        let (qm, vm) = self.midpoint(q1, q2);
        let hl = self.mechanics.lagrangian_hessian_dynamic(&qm, &vm);
        let df = self.mechanics.force_jacobian_dynamic(&qm, &vm);
        // ∂(D1 L_d)/∂q_d2 + ∂(Δt F)/∂q_d2.
        hl.qq * (0.25 * dt) + (hl.qv - hl.qv.transpose()) * 0.5 - hl.vv * self.inv_dt
            + df.q * (0.5 * dt)
            + df.v
    }

    /// `G = ∂h/∂q_d(q)` (`NC × ND`).
    #[inline(always)]
    pub(super) fn constraint_block(&self, q: &SVector<f64, NQ>) -> SMatrix<f64, NC, ND> {
        self.mechanics
            .constraint_jacobian(q)
            .fixed_view::<NC, ND>(0, 0)
            .into_owned()
    }

    /// The constant `K⁻¹` factored at construction, if the mechanics declares `K` constant
    /// and it is invertible (the `const` test lets the other case compile away).
    #[inline(always)]
    pub(super) fn constant_newton_block_inverse(&self) -> Option<SMatrix<f64, ND, ND>> {
        if M::CONSTANT_DYNAMIC_HESSIAN {
            self.constant_k_inverse
        } else {
            None
        }
    }

    /// Assembles `J = [[K, −G1ᵀ], [G2, 0]]`.
    #[inline]
    pub(super) fn assemble(
        k: &SMatrix<f64, ND, ND>,
        g1: &SMatrix<f64, NC, ND>,
        g2: &SMatrix<f64, NC, ND>,
    ) -> SMatrix<f64, NS, NS> {
        let mut j = SMatrix::<f64, NS, NS>::zeros();
        j.fixed_view_mut::<ND, ND>(0, 0).copy_from(k);
        j.fixed_view_mut::<ND, NC>(0, ND)
            .copy_from(&(-g1.transpose()));
        j.fixed_view_mut::<NC, ND>(ND, 0).copy_from(g2);
        j
    }

    /// Solves `J δ = r` given `K⁻¹`, `Y = K⁻¹ G1ᵀ` and `G2` (Schur complement
    /// `S = G2 Y`); `None` if `S`, hence `J`, is singular.
    #[inline(always)]
    pub(super) fn schur_solve(
        kinv: &SMatrix<f64, ND, ND>,
        y: &SMatrix<f64, ND, NC>,
        g2: &SMatrix<f64, NC, ND>,
        r1: &SVector<f64, ND>,
        r2: &SVector<f64, NC>,
    ) -> Option<(SVector<f64, ND>, SVector<f64, NC>)> {
        let sinv = Self::invert_small(&(g2 * y))?;
        let yr = kinv * r1;
        let dl = sinv * (r2 - g2 * yr);
        Some((yr + y * dl, dl))
    }

    /// Solves `J δ = r` at `(q1, q2)` by block elimination on `K` (Schur complement
    /// `S = G2 K⁻¹ G1ᵀ`, so `det J = det K · det S`); falls back to inverting the assembled
    /// `J` if `K` is singular. `None` if `J` is singular.
    #[inline(always)]
    pub(super) fn solve_del(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
        g1: &SMatrix<f64, NC, ND>,
        r1: &SVector<f64, ND>,
        r2: &SVector<f64, NC>,
    ) -> Option<(SVector<f64, ND>, SVector<f64, NC>)> {
        let g2 = self.constraint_block(q2);
        let k = self.newton_block(q1, q2);
        if let Some(kinv) = Self::invert_small(&k) {
            Self::schur_solve(&kinv, &(kinv * g1.transpose()), &g2, r1, r2)
        } else {
            let jinv = Self::invert_small(&Self::assemble(&k, g1, &g2))?;
            let mut r = SVector::<f64, NS>::zeros();
            r.fixed_rows_mut::<ND>(0).copy_from(r1);
            r.fixed_rows_mut::<NC>(ND).copy_from(r2);
            let d = jinv * r;
            Some((
                d.fixed_rows::<ND>(0).into_owned(),
                d.fixed_rows::<NC>(ND).into_owned(),
            ))
        }
    }

    /// `J⁻¹` at `(q1, q2)` (see [`Self::solve_del`]); `None` if `J` is singular.
    #[inline(always)]
    pub(super) fn inverse_del(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
        g1: &SMatrix<f64, NC, ND>,
    ) -> Option<SMatrix<f64, NS, NS>> {
        let g2 = self.constraint_block(q2);
        let kinv = match self.constant_newton_block_inverse() {
            Some(kinv) => kinv,
            None => {
                let k = self.newton_block(q1, q2);
                let Some(kinv) = Self::invert_small(&k) else {
                    return Self::invert_small(&Self::assemble(&k, g1, &g2));
                };
                kinv
            }
        };
        let y = kinv * g1.transpose();
        let sinv = Self::invert_small(&(g2 * y))?;
        let sg = sinv * g2 * kinv;
        let mut j = SMatrix::<f64, NS, NS>::zeros();
        j.fixed_view_mut::<ND, ND>(0, 0).copy_from(&(kinv - y * sg));
        j.fixed_view_mut::<ND, NC>(0, ND).copy_from(&(y * sinv));
        j.fixed_view_mut::<NC, ND>(ND, 0).copy_from(&(-sg));
        j.fixed_view_mut::<NC, NC>(ND, ND).copy_from(&sinv);
        Some(j)
    }

    /// The DEL Jacobian `∂(F_d, F_c)/∂(q_d(k+1), λ)` of the step from `x` with input `u` at
    /// a trial root `qd2` (rows `(F_d, h)`, columns `(q_d(k+1), λ)`; it does not depend on
    /// `λ`).
    pub fn del_jacobian(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        qd2: &SVector<f64, ND>,
    ) -> SMatrix<f64, NS, NS> {
        let (q1, _) = Self::split_state(x);
        let q2 = Self::join_q(qd2, u);
        Self::assemble(
            &self.newton_block(&q1, &q2),
            &self.constraint_block(&q1),
            &self.constraint_block(&q2),
        )
    }

    /// The DEL residual `(F_d, h(q(k+1)))` (length `NS`) of the step from state `x` with
    /// input `u` at a trial root `(qd2, lambda)`, like trep's `calc_f`.
    pub fn del_residual(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        qd2: &SVector<f64, ND>,
        lambda: &SVector<f64, NC>,
    ) -> SVector<f64, NS> {
        let (q1, p1) = Self::split_state(x);
        let q2 = Self::join_q(qd2, u);
        let dh1 = self.mechanics.constraint_jacobian(&q1);
        let (fd, h, _) = self.residual_parts(&q1, &p1, &q2, lambda, &dh1);
        let mut r = SVector::<f64, NS>::zeros();
        r.fixed_rows_mut::<ND>(0).copy_from(&fd);
        r.fixed_rows_mut::<NC>(ND).copy_from(&h);
        r
    }

    /// The inverse of the DEL Jacobian `∂(F_d, F_c)/∂(q_d(k+1), λ)` at the root of the step
    /// from `x` stored in `data` (rows and columns ordered `(q_d(k+1), λ)`), as the
    /// implicit-function theorem needs it.
    ///
    /// # Errors
    /// [`StepError::NoRoot`] if `data` holds no converged step,
    /// [`StepError::SingularJacobian`] if the Jacobian is singular at the root.
    pub fn del_jacobian_inverse(
        &self,
        x: &SVector<f64, NX>,
        data: &MidpointStageData<NQ, NC>,
    ) -> Result<SMatrix<f64, NS, NS>, StepError> {
        self.root_jacobian_inverse(&Self::split_state(x).0, data)
    }

    /// [`Self::del_jacobian_inverse`] from `q(k)`, inlined into the derivatives.
    #[inline(always)]
    pub(crate) fn root_jacobian_inverse(
        &self,
        q1: &SVector<f64, NQ>,
        data: &MidpointStageData<NQ, NC>,
    ) -> Result<SMatrix<f64, NS, NS>, StepError> {
        if !data.valid {
            return Err(StepError::NoRoot);
        }
        self.inverse_del(q1, &data.q2, &self.constraint_block(q1))
            .filter(|m| all_finite(m.as_slice()))
            .ok_or(StepError::SingularJacobian {
                residual: data.residual_norm(),
            })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{SMatrix, SVector};

    use crate::error::StepError;
    use crate::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

    #[test]
    fn singular_jacobian_at_the_root_fails_the_derivatives() {
        // A root whose string direction is perpendicular to the one at q(k): then
        // ∂h/∂q_d(q(k+1)) K⁻¹ ∂h/∂q_d(q(k))ᵀ = 0 (K is a multiple of the identity for the
        // crane), so the DEL Jacobian is singular there. The step itself never factors it;
        // such a root is forged here (the fields are private to the crate).
        let th: f64 = 0.4;
        let x = SVector::<f64, 8>::from_column_slice(&[
            th.sin(),
            1.0 - th.cos(),
            0.0,
            1.0,
            0.05,
            -0.02,
            0.0,
            0.0,
        ]);
        let u = SVector::<f64, 2>::new(0.03, 0.98);
        let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
        let (dx, dy) = (th.sin(), -th.cos()); // string direction at q(k), robot at (0, 1)
        let mut data = MidpointStageData::default();
        vi.step(&x, &u, &mut data).unwrap();
        data.q2[0] = u[0] - dy * u[1];
        data.q2[1] = 1.0 + dx * u[1];
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SMatrix::<f64, 8, 2>::zeros();
        let r = vi.linearize(&x, &u, &data, &mut a, &mut b);
        assert!(
            matches!(r, Err(StepError::SingularJacobian { .. })),
            "{r:?}"
        );
        assert!(matches!(
            vi.del_jacobian_inverse(&x, &data),
            Err(StepError::SingularJacobian { .. })
        ));
    }
}
