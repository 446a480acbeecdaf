//! The planar crane in minimal coordinates: the explicit integrators' discrete system and
//! the tracking output (see the parent module for the model and the state layout).
//!
//! The step depends on `(x, u)` only through `w = (θ, ω, r, vxr, vxr⁺, vr⁺)`, with
//! `vxr⁺ = (u₀ − xr)/Δt` and `vr⁺ = (u₁ − r)/Δt`; the map `(x, u) → w` is linear (`T`), so
//! the derivatives are taken in the six variables `w` by dual numbers and pulled back by
//! `T` (no second-order term of the pull-back).

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualNum, DualSVec64};

use super::{ExplicitRk, ExplicitScheme, OutputMap};
use crate::error::StepError;
use crate::mechanics::PlanarCrane;
use crate::system::DiscreteSystem;

/// The names of the planar state `x = [θ, ω, xr, r, vxr, vr]`.
pub const PLANAR_STATE_NAMES: [&str; 6] = ["theta", "omega", "xr", "r", "vxr", "vr"];

/// The names of the planar tracking output (the VI's state layout).
pub const PLANAR_OUTPUT_NAMES: [&str; 8] = ["xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr"];

/// The reduced variables `w` of a step.
const NW: usize = 6;

impl<S: ExplicitScheme> ExplicitRk<S, PlanarCrane> {
    /// `θ̈` inside a period (zero kinematic accelerations) at angle `theta` (rad), rate
    /// `omega` (rad/s), string length `r` (m) and kinematic velocities `vxr`, `vr` (m/s).
    #[inline]
    pub fn angular_acceleration(&self, theta: f64, omega: f64, r: f64, vxr: f64, vr: f64) -> f64 {
        let k = self.crane.damping() / self.crane.mass();
        let (s, c) = theta.sin_cos();
        -(self.crane.gravity() * s + k * vxr * c) / r - (2.0 * vr / r + k) * omega
    }

    /// The right limit at `t_k` of the state `x` when the period's input is `u`:
    /// `[θ, ω⁺, xr, r, vxr⁺, vr⁺]` with the new kinematic velocities and the jumped rate.
    #[inline]
    pub fn jump(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, 6> {
        let w = self.reduced(x, u);
        let om_plus = w[1] + w[0].cos() * (w[3] - w[4]) / w[2];
        SVector::<f64, 6>::new(w[0], om_plus, x[2], x[3], w[4], w[5])
    }

    /// `w(x, u)`.
    #[inline(always)]
    fn reduced(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> [f64; NW] {
        let idt = 1.0 / self.dt;
        [
            x[0],
            x[1],
            x[3],
            x[4],
            (u[0] - x[2]) * idt,
            (u[1] - x[3]) * idt,
        ]
    }

    /// `T = ∂w/∂(x, u)` (`6 × 8`, columns `x` then `u`).
    #[inline(always)]
    fn reduced_jacobian(&self) -> SMatrix<f64, NW, 8> {
        let idt = 1.0 / self.dt;
        let mut t = SMatrix::<f64, NW, 8>::zeros();
        t[(0, 0)] = 1.0;
        t[(1, 1)] = 1.0;
        t[(2, 3)] = 1.0;
        t[(3, 4)] = 1.0;
        t[(4, 2)] = -idt;
        t[(4, 6)] = idt;
        t[(5, 3)] = -idt;
        t[(5, 7)] = idt;
        t
    }

    /// `(θ, ω)` at the end of the period from `w`: the jump, then `substeps` scheme steps
    /// with the string length linear in time.
    #[inline(always)]
    fn flow<D: DualNum<Primitive = f64> + Copy>(&self, w: [D; NW]) -> (D, D) {
        let [th, om, r0, vxo, vx, vr] = w;
        let g = self.crane.gravity();
        let k = self.crane.damping() / self.crane.mass();
        let f = |t: f64, th: D, om: D| {
            let ir = (r0 + vr * t).recip();
            let (s, c) = th.sin_cos();
            (om, -(s * g + c * vx * k) * ir - (vr * ir * 2.0 + k) * om)
        };
        #[allow(clippy::cast_precision_loss)]
        let h = self.dt / self.substeps as f64;
        let mut y = (th, om + th.cos() * (vxo - vx) / r0);
        for j in 0..self.substeps {
            #[allow(clippy::cast_precision_loss)]
            let t = j as f64 * h;
            y = S::advance(&f, t, h, y);
        }
        y
    }

    /// The string stays longer than zero over the period iff it is at both ends (it is
    /// linear in time).
    #[inline(always)]
    fn check_domain(x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> Result<(), StepError> {
        if x[3] > 0.0 && u[1] > 0.0 {
            Ok(())
        } else {
            Err(StepError::NonFinite(
                "the string length (r <= 0 or NaN, outside the domain r > 0)",
            ))
        }
    }
}

impl<S: ExplicitScheme> DiscreteSystem<6, 2> for ExplicitRk<S, PlanarCrane> {
    /// An explicit step keeps nothing: the derivatives re-run the stages in dual numbers.
    type StageData = ();

    fn step(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
        _data: &mut (),
    ) -> Result<SVector<f64, 6>, StepError> {
        Self::check_domain(x, u)?;
        let w = self.reduced(x, u);
        let (th, om) = self.flow(w);
        let xn = SVector::<f64, 6>::new(th, om, u[0], u[1], w[4], w[5]);
        if xn.iter().all(|v| v.is_finite()) {
            Ok(xn)
        } else {
            Err(StepError::NonFinite("state"))
        }
    }

    fn linearize(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
        _data: &(),
        a: &mut SMatrix<f64, 6, 6>,
        b: &mut SMatrix<f64, 6, 2>,
    ) -> Result<(), StepError> {
        Self::check_domain(x, u)?;
        let w = self.reduced(x, u);
        let wd: [DualSVec64<NW>; NW] =
            std::array::from_fn(|i| DualSVec64::from_re(w[i]).derivative(i));
        let (th, om) = self.flow(wd);
        let g_th = th.eps.unwrap_generic(Const::<NW>, U1);
        let g_om = om.eps.unwrap_generic(Const::<NW>, U1);
        let t = self.reduced_jacobian();
        let row_th = g_th.transpose() * t;
        let row_om = g_om.transpose() * t;
        let idt = 1.0 / self.dt;
        a.fill(0.0);
        b.fill(0.0);
        for j in 0..6 {
            a[(0, j)] = row_th[j];
            a[(1, j)] = row_om[j];
        }
        for j in 0..2 {
            b[(0, j)] = row_th[6 + j];
            b[(1, j)] = row_om[6 + j];
        }
        // xr⁺ = u₀, r⁺ = u₁, vxr⁺ = (u₀ − xr)/Δt, vr⁺ = (u₁ − r)/Δt.
        b[(2, 0)] = 1.0;
        b[(3, 1)] = 1.0;
        b[(4, 0)] = idt;
        a[(4, 2)] = -idt;
        b[(5, 1)] = idt;
        a[(5, 3)] = -idt;
        if a.iter().chain(b.iter()).all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(StepError::NonFinite("linearization"))
        }
    }

    fn second_order(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
        _data: &(),
        z: &SVector<f64, 6>,
        fxx: &mut SMatrix<f64, 6, 6>,
        fxu: &mut SMatrix<f64, 6, 2>,
        fuu: &mut SMatrix<f64, 2, 2>,
    ) -> Result<(), StepError> {
        Self::check_domain(x, u)?;
        let w = self.reduced(x, u);
        let wd: [Dual2SVec64<NW>; NW] =
            std::array::from_fn(|i| Dual2SVec64::from_re(w[i]).derivative(i));
        let (th, om) = self.flow(wd);
        // The other components of f are linear in (x, u).
        let s = th * z[0] + om * z[1];
        let hw = s.v2.unwrap_generic(Const::<NW>, Const::<NW>);
        let t = self.reduced_jacobian();
        let h = t.transpose() * hw * t;
        *fxx = h.fixed_view::<6, 6>(0, 0).into_owned();
        *fxu = h.fixed_view::<6, 2>(0, 6).into_owned();
        *fuu = h.fixed_view::<2, 2>(6, 6).into_owned();
        if h.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(StepError::NonFinite("second-order derivatives"))
        }
    }
}

/// `y(x) = [xm, ym, xr, r, pxm, pym, vxr, vr]` with the mass momentum at `t_k⁻`.
#[inline(always)]
fn planar_output<D: DualNum<Primitive = f64> + Copy>(crane: &PlanarCrane, x: [D; 6]) -> [D; 8] {
    let [th, om, xr, r, vx, vr] = x;
    let m = crane.mass();
    let (s, c) = th.sin_cos();
    let rom = r * om;
    [
        xr + r * s,
        -(r * c) + crane.robot_height(),
        xr,
        r,
        (vx + vr * s + rom * c) * m,
        (rom * s - vr * c) * m,
        vx,
        vr,
    ]
}

impl<S: ExplicitScheme> OutputMap<6, 8> for ExplicitRk<S, PlanarCrane> {
    fn output(&self, x: &SVector<f64, 6>) -> SVector<f64, 8> {
        SVector::from(planar_output(&self.crane, (*x).into()))
    }

    fn output_jacobian(&self, x: &SVector<f64, 6>) -> SMatrix<f64, 8, 6> {
        let xd: [DualSVec64<6>; 6] =
            std::array::from_fn(|i| DualSVec64::from_re(x[i]).derivative(i));
        let y = planar_output(&self.crane, xd);
        let mut jac = SMatrix::<f64, 8, 6>::zeros();
        for (i, yi) in y.into_iter().enumerate() {
            jac.set_row(i, &yi.eps.unwrap_generic(Const::<6>, U1).transpose());
        }
        jac
    }

    fn output_hessian_contracted(
        &self,
        x: &SVector<f64, 6>,
        w: &SVector<f64, 8>,
    ) -> SMatrix<f64, 6, 6> {
        let xd: [Dual2SVec64<6>; 6] =
            std::array::from_fn(|i| Dual2SVec64::from_re(x[i]).derivative(i));
        let y = planar_output(&self.crane, xd);
        let mut s = Dual2SVec64::<6>::from_re(0.0);
        for (yi, wi) in y.into_iter().zip(w.iter()) {
            s += yi * *wi;
        }
        s.v2.unwrap_generic(Const::<6>, Const::<6>)
    }
}
