//! Exact first- and second-order derivatives of the midpoint VI's one-step map.
//!
//! Write the DEL system as `R(s, θ) = 0` with unknowns `s = (q_d(k+1), λ)` and parameters
//! `θ = (q(k), p(k), ρ, u_f)`. At the converged root the implicit-function theorem gives
//! `S = ds/dθ = −J_s⁻¹ J_θ`, from which `A` and `B` follow by the chain rule through
//! `q(k+1) = (q_d(k+1), ρ)` and `p(k+1) = D2 L_d(q(k), q(k+1))_d`.
//!
//! For the second order, `z · f(x, u)` is (up to affine terms) the reduced function of
//! `Φ(s, θ) = z_d · q_d(k+1) + z_p · p(k+1)`. With the adjoint `μ` solving
//! `J_sᵀ μ = ∇_s Φ` and the Lagrangian `𝓛 = Φ − μᵀ R`, the reduced Hessian is
//! `[S; I]ᵀ ∇²𝓛 [S; I]`. The terms of `∇²𝓛` are the third derivatives of `L` contracted
//! with `c = T2 z_p − T1 μ_d`, the force Hessian contracted with `μ_d`, `−μ_c · ∂²h(q(k+1))`,
//! the cross term `∂²h(q(k)) μ_d` between `λ` and `q(k)`, and `λ · ∂³h(q(k)) μ_d`; with
//! force inputs also the force-input Hessian contracted with `μ_d`, whose `(q, u_f)` blocks
//! couple `u_f` to `q(k)` and `q(k+1)`. Without force inputs (`NF = 0`) their terms are
//! zero-sized or behind constant tests and compile away.

use nalgebra::{SMatrix, SVector};

use super::del::endpoint_blocks;
use super::midpoint::{MidpointStageData, MidpointVI};
use crate::error::StepError;
use crate::mechanics::{Mechanics, PhaseHessian};

/// The `R × C` block of `m` at `(r0, c0)`, copied element by element (`into_owned` on a
/// view goes through an iterator that the compiler does not always inline).
#[inline(always)]
fn block<const R: usize, const C: usize, const MR: usize, const MC: usize>(
    m: &SMatrix<f64, MR, MC>,
    r0: usize,
    c0: usize,
) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| m[(r0 + i, c0 + j)])
}

/// Sensitivities of the root with respect to `(q(k), p(k), ρ, u_f)`.
struct Sensitivity<
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
    const NF: usize,
> {
    /// The DEL Jacobian's inverse at the root.
    jinv: SMatrix<f64, NS, NS>,
    xq: SMatrix<f64, ND, NQ>,
    xp: SMatrix<f64, ND, ND>,
    xr: SMatrix<f64, ND, NK>,
    lq: SMatrix<f64, NC, NQ>,
    lp: SMatrix<f64, NC, ND>,
    lr: SMatrix<f64, NC, NK>,
    xf: SMatrix<f64, ND, NF>,
    lf: SMatrix<f64, NC, NF>,
    /// Rows `0..ND` of `M21 = M12ᵀ` and of `M22`, with `M_ab = Δt T_aᵀ ∇²L T_b` at the
    /// midpoint (the only rows the derivatives read).
    m21: SMatrix<f64, ND, NQ>,
    m22: SMatrix<f64, ND, NQ>,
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
    const NF: usize,
    const NU: usize,
> MidpointVI<M, NQ, ND, NK, NC, NS, NX, NF, NU>
where
    M: Mechanics<NQ, ND, NK, NC, NF>,
{
    #[inline(always)]
    fn sensitivity(
        &self,
        x: &SVector<f64, NX>,
        uf: &SVector<f64, NF>,
        data: &MidpointStageData<NQ, NC>,
    ) -> Result<Sensitivity<NQ, ND, NK, NC, NS, NF>, StepError> {
        let dt = self.dt;
        let (q1, _) = Self::split_state(x);
        let jinv = self.root_jacobian_inverse(&q1, uf, data)?;
        let q2 = data.q2;
        let (qm, vm) = self.midpoint(&q1, &q2);
        let mech = &self.mechanics;
        let hl1 = mech.constraint_hessian(&q1, &data.lambda);
        let dh2 = mech.constraint_jacobian(&q2);
        let jd = jinv.fixed_columns::<ND>(0);
        let jc = jinv.fixed_columns::<NC>(ND);
        // ∂F_d/∂u_f = Δt ∂F_u/∂u_f.
        let mut fu = SMatrix::<f64, ND, NF>::zeros();
        let mut m21 = SMatrix::<f64, ND, NQ>::zeros();
        let mut m22 = SMatrix::<f64, ND, NQ>::zeros();
        // ∂F_d/∂q(k) and ∂F_d/∂ρ (the latter through L and F, without the constraint term).
        let top_q: SMatrix<f64, ND, NQ>;
        let sr: SMatrix<f64, NS, NK>;
        if M::KINEMATICS_ONLY_IN_CONSTRAINTS && NF == 0 {
            // Only the dynamic blocks of ∇²L and ∂F are nonzero: ∂F_d/∂ρ comes from the
            // constraint alone, and the kinematic columns of ∂F_d/∂q(k) from λ · ∂²h.
            let md = endpoint_blocks(&mech.lagrangian_hessian_dynamic(&qm, &vm), dt, dt);
            let dfd = mech.force_jacobian_dynamic(&qm, &vm);
            #[cfg(debug_assertions)]
            self.debug_check_kinematics_only_in_constraints(&qm, &vm);
            let g1 = dfd.q * (0.5 * dt) - dfd.v;
            let mut tq: SMatrix<f64, ND, NQ> = SMatrix::zeros();
            tq.fixed_columns_mut::<ND>(0)
                .copy_from(&(md.b11 + g1 - hl1.fixed_view::<ND, ND>(0, 0)));
            // (Element by element: negating a matrix view goes through a copy that is not
            // inlined.)
            for j in ND..NQ {
                for i in 0..ND {
                    tq[(i, j)] = -hl1[(i, j)];
                }
            }
            top_q = tq;
            m21.fixed_columns_mut::<ND>(0)
                .copy_from(&md.b12.transpose());
            m22.fixed_columns_mut::<ND>(0).copy_from(&md.b22);
            sr = -(jc * dh2.fixed_columns::<NK>(ND));
        } else {
            let m = endpoint_blocks(&mech.lagrangian_hessian(&qm, &vm), dt, dt);
            let mut df = mech.force_jacobian(&qm, &vm);
            if NF > 0 {
                let du = mech.input_force_jacobian(&qm, &vm, uf);
                df.q += du.q;
                df.v += du.v;
                fu = du.u * dt;
            }
            let g1 = df.q * (0.5 * dt) - df.v;
            let g2 = df.q * (0.5 * dt) + df.v;
            top_q = m.b11.fixed_rows::<ND>(0) + g1 - hl1.fixed_rows::<ND>(0);
            let top_r: SMatrix<f64, ND, NK> = (m.b12.fixed_rows::<ND>(0) + g2)
                .fixed_columns::<NK>(ND)
                .into_owned();
            m21 = m.b12.transpose().fixed_rows::<ND>(0).into_owned();
            m22 = block(&m.b22, 0, 0);
            sr = -(jd * top_r + jc * dh2.fixed_columns::<NK>(ND));
        }
        let sq: SMatrix<f64, NS, NQ> = -(jd * top_q);
        let sp: SMatrix<f64, NS, ND> = -block::<NS, ND, NS, NS>(&jinv, 0, 0);
        let sf: SMatrix<f64, NS, NF> = -(jd * fu);
        Ok(Sensitivity {
            jinv,
            xq: block(&sq, 0, 0),
            xp: block(&sp, 0, 0),
            xr: block(&sr, 0, 0),
            lq: block(&sq, ND, 0),
            lp: block(&sp, ND, 0),
            lr: block(&sr, ND, 0),
            xf: block(&sf, 0, 0),
            lf: block(&sf, ND, 0),
            m21,
            m22,
            qm,
            vm,
            q1,
        })
    }

    /// Debug builds: panics unless the Lagrangian's Hessian and the force Jacobian vanish
    /// outside their dynamic blocks at `(q, q̇)` and those blocks are
    /// [`Mechanics::lagrangian_hessian_dynamic`] and [`Mechanics::force_jacobian_dynamic`],
    /// as [`Mechanics::KINEMATICS_ONLY_IN_CONSTRAINTS`] promises.
    #[cfg(debug_assertions)]
    fn debug_check_kinematics_only_in_constraints(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
    ) {
        let mech = &self.mechanics;
        let (h, hd) = (
            mech.lagrangian_hessian(q, v),
            mech.lagrangian_hessian_dynamic(q, v),
        );
        let (f, fd) = (mech.force_jacobian(q, v), mech.force_jacobian_dynamic(q, v));
        let mut ok = true;
        for (full, dynamic) in [(&h.qq, &hd.qq), (&h.qv, &hd.qv), (&h.vv, &hd.vv)] {
            let mut rest = *full;
            rest.fixed_view_mut::<ND, ND>(0, 0).fill(0.0);
            ok &= rest.amax() == 0.0 && full.fixed_view::<ND, ND>(0, 0) == *dynamic;
        }
        for (full, dynamic) in [(&f.q, &fd.q), (&f.v, &fd.v)] {
            ok &= full.fixed_columns::<NK>(ND).amax() == 0.0
                && full.fixed_columns::<ND>(0) == *dynamic;
        }
        assert!(
            ok,
            "Mechanics::KINEMATICS_ONLY_IN_CONSTRAINTS is declared, but at q = {q:?}, \
             q̇ = {v:?} the Lagrangian's Hessian or the force Jacobian has nonzero entries \
             outside its dynamic blocks (or those differ from the *_dynamic methods)"
        );
    }

    /// Debug builds: panics unless the third derivatives vanish at the midpoint
    /// `(q, q̇)` and at `q1`, as [`Mechanics::ZERO_THIRD_DERIVATIVES`] promises (checked
    /// with unit contractions).
    #[cfg(debug_assertions)]
    fn debug_check_zero_third_derivatives(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        q1: &SVector<f64, NQ>,
        w: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
    ) {
        let mech = &self.mechanics;
        let ones_q = SVector::<f64, NQ>::repeat(1.0);
        let l3 = mech.lagrangian_third(q, v, &ones_q, &ones_q);
        let f2 = mech.force_hessian(q, v, &SVector::<f64, ND>::repeat(1.0));
        let h3 = mech.constraint_third(q1, &SVector::<f64, NC>::repeat(1.0), &ones_q);
        let h3w = mech.constraint_third(q1, lambda, w);
        let zero = [l3.qq, l3.qv, l3.vv, f2.qq, f2.qv, f2.vv, h3, h3w]
            .iter()
            .all(|m| m.amax() == 0.0);
        assert!(
            zero,
            "Mechanics::ZERO_THIRD_DERIVATIVES is declared, but at q = {q:?}, q̇ = {v:?} \
             the Lagrangian's third derivative, the force Hessian or the constraints' third \
             derivative is nonzero"
        );
    }

    /// `A = ∂f/∂x`, `B = ∂f/∂u` at the root stored in `data` (see the module docs).
    ///
    /// # Errors
    /// As [`MidpointVI::del_jacobian_inverse`].
    #[inline]
    pub(crate) fn linearize_impl(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &MidpointStageData<NQ, NC>,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NU>,
    ) -> Result<(), StepError> {
        let (uf, _) = Self::split_input(u);
        let s = self.sensitivity(x, &uf, data)?;
        let inv_dt = 1.0 / self.dt;
        let m22_dd = s.m22.fixed_view::<ND, ND>(0, 0);
        let m22_dk = s.m22.fixed_view::<ND, NK>(0, ND);
        let pq: SMatrix<f64, ND, NQ> = s.m21 + m22_dd * s.xq;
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

        // Columns: the force inputs, which move q_d(k+1) and p(k+1) through the root, then
        // the kinematic inputs.
        *b = SMatrix::zeros();
        if NF > 0 {
            b.fixed_view_mut::<ND, NF>(0, 0).copy_from(&s.xf);
            b.fixed_view_mut::<ND, NF>(NQ, 0)
                .copy_from(&(m22_dd * s.xf));
        }
        b.fixed_view_mut::<ND, NK>(0, NF).copy_from(&s.xr);
        b.fixed_view_mut::<ND, NK>(NQ, NF).copy_from(&pr);
        for i in 0..NK {
            b[(ND + i, NF + i)] = 1.0;
            b[(NQ + ND + i, NF + i)] = inv_dt;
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
        u: &SVector<f64, NU>,
        data: &MidpointStageData<NQ, NC>,
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NU>,
        fuu: &mut SMatrix<f64, NU, NU>,
    ) -> Result<(), StepError> {
        let dt = self.dt;
        let (uf, _) = Self::split_input(u);
        let s = self.sensitivity(x, &uf, data)?;
        let mech = &self.mechanics;
        let zd = z.fixed_rows::<ND>(0);
        let zp = z.fixed_rows::<ND>(NQ);

        // Adjoint: J_sᵀ μ = ∇_s Φ = [z_d + (∂p2/∂q_d2)ᵀ z_p; 0].
        let gs: SVector<f64, ND> = zd + s.m22.fixed_view::<ND, ND>(0, 0).transpose() * zp;
        let mu: SVector<f64, NS> = s.jinv.fixed_rows::<ND>(0).transpose() * gs;
        let mu_d: SVector<f64, ND> = block(&mu, 0, 0);
        let mu_c: SVector<f64, NC> = block(&mu, ND, 0);
        let mut mu_q = SVector::<f64, NQ>::zeros();
        mu_q.fixed_rows_mut::<ND>(0).copy_from(&mu_d);

        // Hessian of 𝓛 over the endpoint configurations (q1, q2): W11, W12, W22. Without
        // third derivatives only the constraint's Hessian at q2 is left (W22).
        let third = !(M::ZERO_THIRD_DERIVATIVES && NF == 0);
        let mut w11 = SMatrix::<f64, NQ, NQ>::zeros();
        let mut w12 = SMatrix::<f64, NQ, NQ>::zeros();
        let mut w22 = SMatrix::<f64, NQ, NQ>::zeros();
        // W22 times the total derivatives of q2 with respect to q1, p1, ρ, which are
        // [x_q; 0], [x_p; 0] and [x_r; I] (the kinematic part of q2 is ρ). `_d` marks rows
        // 0..ND.
        let w22q_d: SMatrix<f64, ND, NQ>;
        let w22p_d: SMatrix<f64, ND, ND>;
        let w22r: SMatrix<f64, NQ, NK>;
        // The force inputs' blocks of 𝓛 = … − μ_d · Δt F_u: (q1, u_f), (q2, u_f), (u_f, u_f).
        let mut w1u = SMatrix::<f64, NQ, NF>::zeros();
        let mut w2u = SMatrix::<f64, NQ, NF>::zeros();
        let mut wuu = SMatrix::<f64, NF, NF>::zeros();
        if third {
            let mut zp_q = SVector::<f64, NQ>::zeros();
            zp_q.fixed_rows_mut::<ND>(0).copy_from(&zp);
            let cq = (zp_q - mu_q) * 0.5;
            let cv = (zp_q + mu_q) * (1.0 / dt);
            let l3 = mech.lagrangian_third(&s.qm, &s.vm, &cq, &cv);
            let mut f2 = mech.force_hessian(&s.qm, &s.vm, &mu_d);
            if NF > 0 {
                let fh = mech.input_force_hessian(&s.qm, &s.vm, &uf, &mu_d);
                f2.qq += fh.phase.qq;
                f2.qv += fh.phase.qv;
                f2.vv += fh.phase.vv;
                w1u = fh.vu - fh.qu * (0.5 * dt);
                w2u = -(fh.qu * (0.5 * dt) + fh.vu);
                wuu = -(fh.uu * dt);
            }
            let hy = PhaseHessian {
                qq: l3.qq - f2.qq,
                qv: l3.qv - f2.qv,
                vv: l3.vv - f2.vv,
            };
            let w = endpoint_blocks(&hy, dt, dt);
            w11 = w.b11 + mech.constraint_third(&s.q1, &data.lambda, &mu_q);
            w12 = w.b12;
            w22 = w.b22 - mech.constraint_hessian(&data.q2, &mu_c);
            // Only the nonzero rows of the total derivatives enter the products.
            let w22_dd = w22.fixed_view::<ND, ND>(0, 0);
            w22q_d = w22_dd * s.xq;
            w22p_d = w22_dd * s.xp;
            w22r = w22.fixed_columns::<ND>(0) * s.xr + w22.fixed_columns::<NK>(ND);
        } else {
            #[cfg(debug_assertions)]
            self.debug_check_zero_third_derivatives(&s.qm, &s.vm, &s.q1, &mu_q, &data.lambda);
            // W22 = −μ_c · ∂²h(q2), applied by the mechanics (which knows its sparsity).
            let neg_mu_c = -mu_c;
            let mut q2q = SMatrix::<f64, NQ, NQ>::zeros();
            q2q.fixed_rows_mut::<ND>(0).copy_from(&s.xq);
            let mut q2p = SMatrix::<f64, NQ, ND>::zeros();
            q2p.fixed_rows_mut::<ND>(0).copy_from(&s.xp);
            let mut q2r = SMatrix::<f64, NQ, NK>::zeros();
            q2r.fixed_rows_mut::<ND>(0).copy_from(&s.xr);
            for i in 0..NK {
                q2r[(ND + i, i)] = 1.0;
            }
            w22q_d = block(
                &mech.constraint_hessian_mul(&data.q2, &neg_mu_c, &q2q),
                0,
                0,
            );
            w22p_d = block(
                &mech.constraint_hessian_mul(&data.q2, &neg_mu_c, &q2p),
                0,
                0,
            );
            w22r = mech.constraint_hessian_mul(&data.q2, &neg_mu_c, &q2r);
        }
        let c = mech.constraint_hessian_dir(&s.q1, &mu_q);
        let w22r_d = w22r.fixed_rows::<ND>(0);
        let ctl_q = c.transpose() * s.lq;
        let xqt = s.xq.transpose();
        let xpt = s.xp.transpose();
        let mut phi_qq = xqt * w22q_d + ctl_q + ctl_q.transpose();
        let mut phi_qp = xqt * w22p_d + c.transpose() * s.lp;
        let phi_pp = xpt * w22p_d;
        let mut phi_qr = xqt * w22r_d + c.transpose() * s.lr;
        let phi_pr = xpt * w22r_d;
        let phi_rr = s.xr.transpose() * w22r_d + w22r.fixed_rows::<NK>(ND);
        if third {
            let w12_d = w12.fixed_columns::<ND>(0);
            let w12q: SMatrix<f64, NQ, NQ> = w12_d * s.xq;
            phi_qq += w11 + w12q + w12q.transpose();
            phi_qp += w12_d * s.xp;
            phi_qr += w12_d * s.xr + w12.fixed_columns::<NK>(ND);
        }

        // Only the structural zeros are written (the kinematic velocities' rows and
        // columns); the symmetric blocks are symmetrized from their two halves.
        fxx.fixed_view_mut::<NK, NX>(NQ + ND, 0).fill(0.0);
        fxx.fixed_view_mut::<NX, NK>(0, NQ + ND).fill(0.0);
        for j in 0..NQ {
            for i in 0..=j {
                let v = 0.5 * (phi_qq[(i, j)] + phi_qq[(j, i)]);
                fxx[(i, j)] = v;
                fxx[(j, i)] = v;
            }
        }
        fxx.fixed_view_mut::<NQ, ND>(0, NQ).copy_from(&phi_qp);
        fxx.fixed_view_mut::<ND, NQ>(NQ, 0)
            .copy_from(&phi_qp.transpose());
        for j in 0..ND {
            for i in 0..=j {
                let v = 0.5 * (phi_pp[(i, j)] + phi_pp[(j, i)]);
                fxx[(NQ + i, NQ + j)] = v;
                fxx[(NQ + j, NQ + i)] = v;
            }
        }
        *fxu = SMatrix::zeros();
        fxu.fixed_view_mut::<NQ, NK>(0, NF).copy_from(&phi_qr);
        fxu.fixed_view_mut::<ND, NK>(NQ, NF).copy_from(&phi_pr);
        fuu.fixed_view_mut::<NK, NK>(NF, NF)
            .copy_from(&((phi_rr + phi_rr.transpose()) * 0.5));
        if NF > 0 {
            // q2's total derivative with respect to u_f is [x_f; 0].
            let w2f: SMatrix<f64, NQ, NF> = w22.fixed_columns::<ND>(0) * s.xf + w2u;
            let w2f_d = w2f.fixed_rows::<ND>(0);
            let phi_qf =
                w12.fixed_columns::<ND>(0) * s.xf + c.transpose() * s.lf + w1u + xqt * w2f_d;
            let phi_pf = xpt * w2f_d;
            let phi_rf = s.xr.transpose() * w2f_d + w2f.fixed_rows::<NK>(ND);
            let xft = s.xf.transpose();
            let w2u_d = w2u.fixed_rows::<ND>(0);
            let phi_ff = xft * w22.fixed_view::<ND, ND>(0, 0) * s.xf
                + xft * w2u_d
                + w2u_d.transpose() * s.xf
                + wuu;
            fxu.fixed_view_mut::<NQ, NF>(0, 0).copy_from(&phi_qf);
            fxu.fixed_view_mut::<ND, NF>(NQ, 0).copy_from(&phi_pf);
            fuu.fixed_view_mut::<NF, NF>(0, 0)
                .copy_from(&((phi_ff + phi_ff.transpose()) * 0.5));
            fuu.fixed_view_mut::<NK, NF>(NF, 0).copy_from(&phi_rf);
            fuu.fixed_view_mut::<NF, NK>(0, NF)
                .copy_from(&phi_rf.transpose());
        }
        Ok(())
    }
}
