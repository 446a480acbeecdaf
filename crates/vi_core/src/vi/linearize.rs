//! Exact first- and second-order derivatives of the midpoint VI's one-step map.
//!
//! Write the DEL system as `R(s, θ) = 0` with unknowns `s = (q_d(k+1), λ)` and parameters
//! `θ = (q(k), p(k), ρ)`. At the converged root the implicit-function theorem gives
//! `S = ds/dθ = −J_s⁻¹ J_θ`, from which `A` and `B` follow by the chain rule through
//! `q(k+1) = (q_d(k+1), ρ)` and `p(k+1) = D2 L_d(q(k), q(k+1))_d`.
//!
//! For the second order, `z · f(x, u)` is (up to affine terms) the reduced function of
//! `Φ(s, θ) = z_d · q_d(k+1) + z_p · p(k+1)`. With the adjoint `μ` solving
//! `J_sᵀ μ = ∇_s Φ` and the Lagrangian `𝓛 = Φ − μᵀ R`, the reduced Hessian is
//! `[S; I]ᵀ ∇²𝓛 [S; I]`. The terms of `∇²𝓛` are the third derivatives of `L` contracted
//! with `c = T2 z_p − T1 μ_d`, the force Hessian contracted with `μ_d`, `−μ_c · ∂²h(q(k+1))`,
//! the cross term `∂²h(q(k)) μ_d` between `λ` and `q(k)`, and `λ · ∂³h(q(k)) μ_d`.

use nalgebra::{SMatrix, SVector};

use super::del::{EndpointBlocks, endpoint_blocks};
use super::midpoint::{MidpointStageData, MidpointVI};
use crate::error::StepError;
use crate::mechanics::{Mechanics, PhaseHessian};

/// Sensitivities of the root with respect to `(q(k), p(k), ρ)`.
struct Sensitivity<
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
> {
    /// The DEL Jacobian's inverse at the root.
    jinv: SMatrix<f64, NS, NS>,
    xq: SMatrix<f64, ND, NQ>,
    xp: SMatrix<f64, ND, ND>,
    xr: SMatrix<f64, ND, NK>,
    lq: SMatrix<f64, NC, NQ>,
    lp: SMatrix<f64, NC, ND>,
    lr: SMatrix<f64, NC, NK>,
    /// `Δt T_aᵀ ∇²L T_b` at the midpoint.
    m: EndpointBlocks<NQ>,
    qm: SVector<f64, NQ>,
    vm: SVector<f64, NQ>,
    q1: SVector<f64, NQ>,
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
    #[inline(always)]
    fn sensitivity(
        &self,
        x: &SVector<f64, NX>,
        data: &MidpointStageData<NQ, NC>,
    ) -> Result<Sensitivity<NQ, ND, NK, NC, NS>, StepError> {
        let dt = self.dt;
        let (q1, _) = Self::split_state(x);
        let jinv = self.root_jacobian_inverse(&q1, data)?;
        let q2 = data.q2;
        let (qm, vm) = self.midpoint(&q1, &q2);
        let mech = &self.mechanics;
        let m = endpoint_blocks(&mech.lagrangian_hessian(&qm, &vm), dt, dt);
        let df = mech.force_jacobian(&qm, &vm);
        let g1 = df.q * (0.5 * dt) - df.v;
        let g2 = df.q * (0.5 * dt) + df.v;
        let hl1 = mech.constraint_hessian(&q1, &data.lambda);
        let dh2 = mech.constraint_jacobian(&q2);

        let top_q: SMatrix<f64, ND, NQ> = m.b11.fixed_rows::<ND>(0) + g1 - hl1.fixed_rows::<ND>(0);
        let top_r: SMatrix<f64, ND, NK> = (m.b12.fixed_rows::<ND>(0) + g2)
            .fixed_columns::<NK>(ND)
            .into_owned();
        let jd = jinv.fixed_columns::<ND>(0);
        let jc = jinv.fixed_columns::<NC>(ND);
        let sq: SMatrix<f64, NS, NQ> = -(jd * top_q);
        let sp: SMatrix<f64, NS, ND> = -jd;
        let sr: SMatrix<f64, NS, NK> = -(jd * top_r + jc * dh2.fixed_columns::<NK>(ND));
        Ok(Sensitivity {
            jinv,
            xq: sq.fixed_rows::<ND>(0).into_owned(),
            xp: sp.fixed_rows::<ND>(0).into_owned(),
            xr: sr.fixed_rows::<ND>(0).into_owned(),
            lq: sq.fixed_rows::<NC>(ND).into_owned(),
            lp: sp.fixed_rows::<NC>(ND).into_owned(),
            lr: sr.fixed_rows::<NC>(ND).into_owned(),
            m,
            qm,
            vm,
            q1,
        })
    }

    /// `A = ∂f/∂x`, `B = ∂f/∂u` at the root stored in `data` (see the module docs).
    ///
    /// # Errors
    /// As [`MidpointVI::del_jacobian_inverse`].
    #[inline]
    pub(crate) fn linearize_impl(
        &self,
        x: &SVector<f64, NX>,
        _u: &SVector<f64, NK>,
        data: &MidpointStageData<NQ, NC>,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NK>,
    ) -> Result<(), StepError> {
        let s = self.sensitivity(x, data)?;
        let inv_dt = 1.0 / self.dt;
        let m22_dd = s.m.b22.fixed_view::<ND, ND>(0, 0);
        let m22_dk = s.m.b22.fixed_view::<ND, NK>(0, ND);
        let pq: SMatrix<f64, ND, NQ> = s.m.b12.transpose().fixed_rows::<ND>(0) + m22_dd * s.xq;
        let pp: SMatrix<f64, ND, ND> = m22_dd * s.xp;
        let pr: SMatrix<f64, ND, NK> = m22_dd * s.xr + m22_dk;

        // Only the structural zeros are written (clearing all of `a` first compiles to a
        // `memset` call): the rows of q_k(k+1) = u, the columns of the kinematic
        // velocities (the map does not read them), and the velocity rows.
        a.fixed_view_mut::<NK, NX>(ND, 0).fill(0.0);
        a.fixed_view_mut::<NX, NK>(0, NQ + ND).fill(0.0);
        a.fixed_view_mut::<NK, NQ>(NQ + ND, 0).fill(0.0);
        a.fixed_view_mut::<NK, ND>(NQ + ND, NQ).fill(0.0);
        a.fixed_view_mut::<ND, NQ>(0, 0).copy_from(&s.xq);
        a.fixed_view_mut::<ND, ND>(0, NQ).copy_from(&s.xp);
        a.fixed_view_mut::<ND, NQ>(NQ, 0).copy_from(&pq);
        a.fixed_view_mut::<ND, ND>(NQ, NQ).copy_from(&pp);
        for i in 0..NK {
            a[(NQ + ND + i, ND + i)] = -inv_dt;
        }

        *b = SMatrix::zeros();
        b.fixed_view_mut::<ND, NK>(0, 0).copy_from(&s.xr);
        b.fixed_view_mut::<ND, NK>(NQ, 0).copy_from(&pr);
        for i in 0..NK {
            b[(ND + i, i)] = 1.0;
            b[(NQ + ND + i, i)] = inv_dt;
        }
        Ok(())
    }

    /// Hessians of `z · f(x, u)` at the root stored in `data` (see the module docs).
    ///
    /// # Errors
    /// As [`MidpointVI::del_jacobian_inverse`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn second_order_impl(
        &self,
        x: &SVector<f64, NX>,
        _u: &SVector<f64, NK>,
        data: &MidpointStageData<NQ, NC>,
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NK>,
        fuu: &mut SMatrix<f64, NK, NK>,
    ) -> Result<(), StepError> {
        let dt = self.dt;
        let s = self.sensitivity(x, data)?;
        let mech = &self.mechanics;
        let zd = z.fixed_rows::<ND>(0);
        let zp = z.fixed_rows::<ND>(NQ);

        // Adjoint: J_sᵀ μ = ∇_s Φ = [z_d + (∂p2/∂q_d2)ᵀ z_p; 0].
        let gs: SVector<f64, ND> = zd + s.m.b22.fixed_view::<ND, ND>(0, 0).transpose() * zp;
        let mu: SVector<f64, NS> = s.jinv.fixed_rows::<ND>(0).transpose() * gs;
        let mu_d: SVector<f64, ND> = mu.fixed_rows::<ND>(0).into_owned();
        let mu_c: SVector<f64, NC> = mu.fixed_rows::<NC>(ND).into_owned();
        let mut mu_q = SVector::<f64, NQ>::zeros();
        mu_q.fixed_rows_mut::<ND>(0).copy_from(&mu_d);
        let mut zp_q = SVector::<f64, NQ>::zeros();
        zp_q.fixed_rows_mut::<ND>(0).copy_from(&zp);

        // Hessian of 𝓛 over the endpoint configurations (q1, q2).
        let cq = (zp_q - mu_q) * 0.5;
        let cv = (zp_q + mu_q) * (1.0 / dt);
        let l3 = mech.lagrangian_third(&s.qm, &s.vm, &cq, &cv);
        let f2 = mech.force_hessian(&s.qm, &s.vm, &mu_d);
        let hy = PhaseHessian {
            qq: l3.qq - f2.qq,
            qv: l3.qv - f2.qv,
            vv: l3.vv - f2.vv,
        };
        let w = endpoint_blocks(&hy, dt, dt);
        let w11 = w.b11 + mech.constraint_third(&s.q1, &data.lambda, &mu_q);
        let w12 = w.b12;
        let w22 = w.b22 - mech.constraint_hessian(&data.q2, &mu_c);
        let c = mech.constraint_hessian_dir(&s.q1, &mu_q);

        // Total derivatives of q2 with respect to q1, p1, ρ.
        let mut q2q = SMatrix::<f64, NQ, NQ>::zeros();
        q2q.fixed_rows_mut::<ND>(0).copy_from(&s.xq);
        let mut q2p = SMatrix::<f64, NQ, ND>::zeros();
        q2p.fixed_rows_mut::<ND>(0).copy_from(&s.xp);
        let mut q2r = SMatrix::<f64, NQ, NK>::zeros();
        q2r.fixed_rows_mut::<ND>(0).copy_from(&s.xr);
        for i in 0..NK {
            q2r[(ND + i, i)] = 1.0;
        }

        let w22q = w22 * q2q;
        let w22p = w22 * q2p;
        let w22r = w22 * q2r;
        let ctl_q = c.transpose() * s.lq;
        let w12q = w12 * q2q;
        let phi_qq =
            w11 + w12q + w12q.transpose() + q2q.transpose() * w22q + ctl_q + ctl_q.transpose();
        let phi_qp = w12 * q2p + q2q.transpose() * w22p + c.transpose() * s.lp;
        let phi_pp = q2p.transpose() * w22p;
        let phi_qr = w12 * q2r + q2q.transpose() * w22r + c.transpose() * s.lr;
        let phi_pr = q2p.transpose() * w22r;
        let phi_rr = q2r.transpose() * w22r;

        *fxx = SMatrix::zeros();
        fxx.fixed_view_mut::<NQ, NQ>(0, 0)
            .copy_from(&((phi_qq + phi_qq.transpose()) * 0.5));
        fxx.fixed_view_mut::<NQ, ND>(0, NQ).copy_from(&phi_qp);
        fxx.fixed_view_mut::<ND, NQ>(NQ, 0)
            .copy_from(&phi_qp.transpose());
        fxx.fixed_view_mut::<ND, ND>(NQ, NQ)
            .copy_from(&((phi_pp + phi_pp.transpose()) * 0.5));
        *fxu = SMatrix::zeros();
        fxu.fixed_view_mut::<NQ, NK>(0, 0).copy_from(&phi_qr);
        fxu.fixed_view_mut::<ND, NK>(NQ, 0).copy_from(&phi_pr);
        *fuu = (phi_rr + phi_rr.transpose()) * 0.5;
        Ok(())
    }
}
