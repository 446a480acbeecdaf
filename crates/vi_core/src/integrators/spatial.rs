//! The spatial crane in minimal coordinates: the explicit integrators' discrete system and
//! its output map to the [`crate::SpatialCraneVI`]'s state.
//!
//! # Coordinates
//! The string direction is `e(a, b) = (sin a cos b, sin b, −cos a cos b)` (`z` up): the
//! downward vertical rotated about `y` by `a`, then about `x` by `b`. The mass hangs at
//! `p = (xr, yr, h0) + r e`. The chart is singular only at `b = ±π/2` (the string
//! horizontal along `y`); its domain is `|b| < π/2` and `r > 0`.
//!
//! State `x = [a, b, wa, wb, xr, yr, r, vxr, vyr, vr]` (10): the angles and their rates
//! `wa = ȧ`, `wb = ḃ` (left limits at `t_k`), the kinematic configuration and the
//! kinematic velocities of the period just ended. Input `u = [xr, yr, r]` at `t_{k+1}`,
//! linear in time over the period, as for the VI.
//!
//! # Equations of motion
//! With `e_a = ∂e/∂a = (cos a cos b, 0, sin a cos b)` and
//! `e_b = ∂e/∂b = (−sin a sin b, cos b, cos a sin b)`, the three vectors `e, e_a, e_b` are
//! orthogonal, `|e_a| = cos b`, `|e_b| = 1`; the second derivatives satisfy
//! `e_aa·e_a = 0`, `e_ab·e_a = −sin b cos b`, `e_bb = −e`, `e_aa·e_b = sin b cos b`,
//! `e_ab·e_b = 0`. The mass velocity is `ṗ = Ṙ + ṙ e + r (ȧ e_a + ḃ e_b)` with
//! `Ṙ = (vxr, vyr, 0)`. The string tension acts along `e`, so the virtual work along the
//! angles (`∂p/∂a = r e_a`, `∂p/∂b = r e_b`) of `m p̈ + m g ẑ + c ṗ` vanishes:
//! `(p̈ + g ẑ + k ṗ)·e_a = 0` and `·e_b = 0`, `k = c/m`. Inside a period the kinematic
//! accelerations vanish, `p̈ = 2 ṙ ė + r ë`, and with `ė·e_a = ȧ cos²b`, `ė·e_b = ḃ`,
//! `ẑ·e_a = sin a cos b`, `ẑ·e_b = cos a sin b`, `ṗ·e_a = vxr cos a cos b + r ȧ cos²b`,
//! `ṗ·e_b = −vxr sin a sin b + vyr cos b + r ḃ`:
//!
//! * `ä = 2 tan b ȧ ḃ − (2 ṙ/r + k) ȧ − (g sin a + k vxr cos a)/(r cos b)`,
//! * `b̈ = −sin b cos b ȧ² − (2 ṙ/r + k) ḃ − (g cos a sin b + k (vyr cos b − vxr sin a sin b))/r`.
//!
//! At `b = 0`, `vyr = 0` the first is the planar crane's `θ̈` with `θ = a`.
//!
//! # The knot
//! At `t_k` the kinematic velocities jump to `v⁺ = (u − (xr, yr, r))/Δt`. The string's
//! impulse on the mass is along `e`, so the mass velocity normal to the string,
//! `ṗ·e_a` and `ṗ·e_b`, is continuous:
//! `ȧ⁺ = ȧ + cos a (vxr − vxr⁺)/(r cos b)`,
//! `ḃ⁺ = ḃ + (cos b (vyr − vyr⁺) − sin a sin b (vxr − vxr⁺))/r`; a jump of `ṙ` changes
//! neither.
//!
//! # Derivatives
//! The step depends on `(x, u)` only through the ten reduced variables
//! `w = (a, b, wa, wb, r, vxr, vyr, vxr⁺, vyr⁺, vr⁺)`, linear in `(x, u)` (`T`, `10 × 13`).
//! The jump and the stages are written once, generic over `num-dual`'s [`DualNum`]:
//! `f64` for the step, forward dual numbers ([`DualSVec64`]) in `w` for `A`, `B`, and
//! second-order dual numbers ([`Dual2SVec64`]) for the Hessian of `z · f`, pulled back by
//! `T` (exact, no second-order term: `T` is linear). All on the stack.

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualNum, DualSVec64};

use super::{
    ExplicitRk, ExplicitScheme, MAX_STAGES, OutputMap, dual_hessian_contracted, dual_jacobian,
};
use crate::error::StepError;
use crate::mechanics::SpatialCrane;
use crate::system::DiscreteSystem;

/// The names of the spatial state `x = [a, b, wa, wb, xr, yr, r, vxr, vyr, vr]`.
pub const SPATIAL_STATE_NAMES: [&str; 10] =
    ["a", "b", "wa", "wb", "xr", "yr", "r", "vxr", "vyr", "vr"];

/// The names of the spatial output (the [`crate::SpatialCraneVI`]'s state layout).
pub const SPATIAL_OUTPUT_NAMES: [&str; 12] = [
    "xm", "ym", "zm", "xr", "yr", "r", "pxm", "pym", "pzm", "vxr", "vyr", "vr",
];

/// The number of reduced variables `w` of a step.
const NW: usize = 10;

/// `(a, b, wa, wb)` in any scalar.
type Angles<D> = [D; 4];

impl<S: ExplicitScheme> ExplicitRk<S, SpatialCrane> {
    /// `(ä, b̈)` inside a period (zero kinematic accelerations) at angles `a`, `b` (rad),
    /// rates `wa`, `wb` (rad/s), string length `r` (m) and kinematic velocities
    /// `vxr`, `vyr`, `vr` (m/s) (see the module documentation).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn angular_accelerations(
        &self,
        a: f64,
        b: f64,
        wa: f64,
        wb: f64,
        r: f64,
        vxr: f64,
        vyr: f64,
        vr: f64,
    ) -> (f64, f64) {
        let d = self.rhs([a, b, wa, wb], r, vxr, vyr, vr);
        (d[2], d[3])
    }

    /// The time derivative of `(a, b, wa, wb)` at string length `r` and kinematic
    /// velocities `(vx, vy, vr)`.
    #[inline(always)]
    fn rhs<D: DualNum<Primitive = f64> + Copy>(
        &self,
        y: Angles<D>,
        r: D,
        vx: D,
        vy: D,
        vr: D,
    ) -> Angles<D> {
        let [a, b, wa, wb] = y;
        let g = self.crane.gravity();
        let k = self.crane.damping() / self.crane.mass();
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let ir = r.recip();
        let fric = vr * ir * 2.0 + k;
        let acc_a = (sb / cb) * wa * wb * 2.0 - fric * wa - (sa * g + ca * vx * k) * ir / cb;
        let acc_b =
            -(sb * cb * wa * wa) - fric * wb - (ca * sb * g + (vy * cb - vx * sa * sb) * k) * ir;
        [wa, wb, acc_a, acc_b]
    }

    /// `(a, b, wa, wb)` at the end of the period from `w` in any scalar: the jump, then
    /// `substeps` scheme steps with the string length linear in time.
    #[inline(always)]
    fn flow<D: DualNum<Primitive = f64> + Copy>(&self, w: [D; NW]) -> Angles<D> {
        let [a, b, wa, wb, r0, vxo, vyo, vx, vy, vr] = w;
        let h = self.dt / self.substeps as f64;
        let mut y = Self::jump_rates([a, b, wa, wb], r0, vxo - vx, vyo - vy);
        for n in 0..self.substeps {
            let t0 = n as f64 * h;
            let mut ks = [y; MAX_STAGES];
            for i in 0..S::STAGES {
                let mut yi = y;
                for (j, kj) in ks.iter().enumerate().take(i) {
                    let c = S::A[i][j] * h;
                    if c != 0.0 {
                        for (yv, kv) in yi.iter_mut().zip(kj.iter()) {
                            *yv += *kv * c;
                        }
                    }
                }
                let r = r0 + vr * (t0 + S::C[i] * h);
                ks[i] = self.rhs(yi, r, vx, vy, vr);
            }
            for (i, ki) in ks.iter().enumerate().take(S::STAGES) {
                let c = S::B[i] * h;
                for (yv, kv) in y.iter_mut().zip(ki.iter()) {
                    *yv += *kv * c;
                }
            }
        }
        y
    }

    /// The rates after the knot: `dvx = vxr − vxr⁺`, `dvy = vyr − vyr⁺`.
    #[inline(always)]
    fn jump_rates<D: DualNum<Primitive = f64> + Copy>(
        y: Angles<D>,
        r: D,
        dvx: D,
        dvy: D,
    ) -> Angles<D> {
        let [a, b, wa, wb] = y;
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let ir = r.recip();
        [
            a,
            b,
            wa + ca * dvx * ir / cb,
            wb + (cb * dvy - sa * sb * dvx) * ir,
        ]
    }

    /// The right limit at `t_k` of the state `x` when the period's input is `u`: the new
    /// kinematic velocities and the jumped angular rates.
    pub fn jump(&self, x: &SVector<f64, 10>, u: &SVector<f64, 3>) -> SVector<f64, 10> {
        let w = self.reduced(x, u);
        let y = Self::jump_rates([w[0], w[1], w[2], w[3]], w[4], w[5] - w[7], w[6] - w[8]);
        SVector::<f64, 10>::from([y[0], y[1], y[2], y[3], x[4], x[5], x[6], w[7], w[8], w[9]])
    }

    /// `w(x, u)`.
    #[inline(always)]
    fn reduced(&self, x: &SVector<f64, 10>, u: &SVector<f64, 3>) -> [f64; NW] {
        let idt = 1.0 / self.dt;
        [
            x[0],
            x[1],
            x[2],
            x[3],
            x[6],
            x[7],
            x[8],
            (u[0] - x[4]) * idt,
            (u[1] - x[5]) * idt,
            (u[2] - x[6]) * idt,
        ]
    }

    /// `T = ∂w/∂(x, u)` (`10 × 13`, columns `x` then `u`).
    #[inline(always)]
    fn reduced_jacobian(&self) -> SMatrix<f64, NW, 13> {
        let idt = 1.0 / self.dt;
        let mut t = SMatrix::<f64, NW, 13>::zeros();
        for i in 0..4 {
            t[(i, i)] = 1.0;
        }
        t[(4, 6)] = 1.0;
        t[(5, 7)] = 1.0;
        t[(6, 8)] = 1.0;
        for i in 0..3 {
            t[(7 + i, 4 + i)] = -idt;
            t[(7 + i, 10 + i)] = idt;
        }
        t
    }

    /// The minimal state of a crane state in the [`crate::SpatialCraneVI`]'s layout
    /// `y = [xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr]` (or the continuous
    /// plant's, with the momentum `m ṗ`): the angles of the direction of `d = p − R`
    /// (`a = atan2(dx, −dz)`, `b = atan2(dy, √(dx² + dz²))`), the kinematic components
    /// copied and the rates from the mass velocity normal to the string,
    /// `r cos²b ȧ = ṗ·e_a − vxr cos a cos b`, `r ḃ = ṗ·e_b + vxr sin a sin b − vyr cos b`.
    /// The string length is the kinematic `r` (`y[5]`). The inverse of
    /// [`OutputMap::output`] on its image (`|a| < π`, `|b| < π/2`); a `y` off the
    /// constraint or with a momentum component along the string is projected.
    pub fn state_from_output(&self, y: &SVector<f64, 12>) -> SVector<f64, 10> {
        let h0 = self.crane.robot_height();
        let (dx, dy, dz) = (y[0] - y[3], y[1] - y[4], y[2] - h0);
        let a = dx.atan2(-dz);
        let b = dy.atan2(dx.hypot(dz));
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let m = self.crane.mass();
        let (vmx, vmy, vmz) = (y[6] / m, y[7] / m, y[8] / m);
        let r = y[5];
        let (vx, vy) = (y[9], y[10]);
        let va = vmx * ca * cb + vmz * sa * cb;
        let vb = -vmx * sa * sb + vmy * cb + vmz * ca * sb;
        let wa = (va - vx * ca * cb) / (r * cb * cb);
        let wb = (vb + vx * sa * sb - vy * cb) / r;
        SVector::<f64, 10>::from([a, b, wa, wb, y[3], y[4], r, vx, vy, y[11]])
    }

    /// The gradients in `w` of the angles and rates at the end of the period (forward
    /// dual numbers).
    fn jacobian_rows(&self, w: &[f64; NW]) -> SMatrix<f64, 4, NW> {
        let wd: [DualSVec64<NW>; NW] =
            std::array::from_fn(|i| DualSVec64::from_re(w[i]).derivative(i));
        let y = self.flow(wd);
        let mut g = SMatrix::<f64, 4, NW>::zeros();
        for (i, yi) in y.iter().enumerate() {
            g.set_row(i, &yi.eps.unwrap_generic(Const::<NW>, U1).transpose());
        }
        g
    }

    /// The string stays longer than zero over the period iff it is at both ends (it is
    /// linear in time): the state and the input must be in the domain.
    #[inline(always)]
    fn check_domain(&self, x: &SVector<f64, 10>, u: &SVector<f64, 3>) -> Result<(), StepError> {
        if !self.state_in_domain(x) {
            Err(StepError::OutOfDomain("state"))
        } else if !self.input_in_domain(u) {
            Err(StepError::OutOfDomain("input"))
        } else {
            Ok(())
        }
    }
}

impl<S: ExplicitScheme> DiscreteSystem<10, 3> for ExplicitRk<S, SpatialCrane> {
    /// An explicit step keeps nothing: the derivatives re-run the stages.
    type StageData = ();

    const DOMAIN: &'static str = "a string length r > 0 and an angle |b| < pi/2";

    /// The input is the kinematic configuration at the next step: `r > 0`.
    #[inline(always)]
    fn input_in_domain(&self, u: &SVector<f64, 3>) -> bool {
        u[2] > 0.0
    }

    /// `r > 0` and `|b| < π/2` (the chart's domain).
    #[inline(always)]
    fn state_in_domain(&self, x: &SVector<f64, 10>) -> bool {
        x[6] > 0.0 && x[1].abs() < std::f64::consts::FRAC_PI_2
    }

    fn step(
        &self,
        x: &SVector<f64, 10>,
        u: &SVector<f64, 3>,
        _data: &mut (),
    ) -> Result<SVector<f64, 10>, StepError> {
        self.check_domain(x, u)?;
        let w = self.reduced(x, u);
        let y = self.flow(w);
        let xn =
            SVector::<f64, 10>::from([y[0], y[1], y[2], y[3], u[0], u[1], u[2], w[7], w[8], w[9]]);
        if !xn.iter().all(|v| v.is_finite()) {
            Err(StepError::NonFinite("state"))
        } else if !self.state_in_domain(&xn) {
            // The string turned horizontal along y (|b| reached π/2): out of the chart.
            Err(StepError::OutOfDomain("state"))
        } else {
            Ok(xn)
        }
    }

    fn linearize(
        &self,
        x: &SVector<f64, 10>,
        u: &SVector<f64, 3>,
        _data: &(),
        a: &mut SMatrix<f64, 10, 10>,
        b: &mut SMatrix<f64, 10, 3>,
    ) -> Result<(), StepError> {
        self.check_domain(x, u)?;
        let g = self.jacobian_rows(&self.reduced(x, u));
        let rows = g * self.reduced_jacobian();
        *a = SMatrix::zeros();
        *b = SMatrix::zeros();
        a.fixed_view_mut::<4, 10>(0, 0)
            .copy_from(&rows.fixed_view::<4, 10>(0, 0));
        b.fixed_view_mut::<4, 3>(0, 0)
            .copy_from(&rows.fixed_view::<4, 3>(0, 10));
        // The kinematic rows: q_k⁺ = u, v⁺ = (u − q_k)/Δt.
        let idt = 1.0 / self.dt;
        for i in 0..3 {
            b[(4 + i, i)] = 1.0;
            b[(7 + i, i)] = idt;
            a[(7 + i, 4 + i)] = -idt;
        }
        if rows.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(StepError::NonFinite("linearization"))
        }
    }

    fn second_order(
        &self,
        x: &SVector<f64, 10>,
        u: &SVector<f64, 3>,
        _data: &(),
        z: &SVector<f64, 10>,
        fxx: &mut SMatrix<f64, 10, 10>,
        fxu: &mut SMatrix<f64, 10, 3>,
        fuu: &mut SMatrix<f64, 3, 3>,
    ) -> Result<(), StepError> {
        self.check_domain(x, u)?;
        let w = self.reduced(x, u);
        let wd: [Dual2SVec64<NW>; NW] =
            std::array::from_fn(|i| Dual2SVec64::from_re(w[i]).derivative(i));
        let y = self.flow(wd);
        // The other components of f are linear in (x, u).
        let s = y[0] * z[0] + y[1] * z[1] + y[2] * z[2] + y[3] * z[3];
        let hw = s.v2.unwrap_generic(Const::<NW>, Const::<NW>);
        let t = self.reduced_jacobian();
        let h = t.transpose() * hw * t;
        fxx.copy_from(&h.fixed_view::<10, 10>(0, 0));
        fxu.copy_from(&h.fixed_view::<10, 3>(0, 10));
        fuu.copy_from(&h.fixed_view::<3, 3>(10, 10));
        if hw.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(StepError::NonFinite("second-order derivatives"))
        }
    }
}

/// `y(x) = [xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr]` with the mass momentum
/// `m ṗ` at `t_k⁻`.
#[inline(always)]
fn spatial_output<D: DualNum<Primitive = f64> + Copy>(crane: &SpatialCrane, x: [D; 10]) -> [D; 12] {
    let [a, b, wa, wb, xr, yr, r, vx, vy, vr] = x;
    let m = crane.mass();
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let e = [sa * cb, sb, -(ca * cb)];
    let ea = [ca * cb, D::zero(), sa * cb];
    let eb = [-(sa * sb), cb, ca * sb];
    let v = |i: usize| vr * e[i] + r * (ea[i] * wa + eb[i] * wb);
    [
        xr + r * e[0],
        yr + r * e[1],
        r * e[2] + crane.robot_height(),
        xr,
        yr,
        r,
        (vx + v(0)) * m,
        (vy + v(1)) * m,
        v(2) * m,
        vx,
        vy,
        vr,
    ]
}

impl<S: ExplicitScheme> OutputMap<10, 12> for ExplicitRk<S, SpatialCrane> {
    fn output(&self, x: &SVector<f64, 10>) -> SVector<f64, 12> {
        SVector::from(spatial_output(&self.crane, (*x).into()))
    }

    fn output_jacobian(&self, x: &SVector<f64, 10>) -> SMatrix<f64, 12, 10> {
        dual_jacobian(x, |xd| spatial_output(&self.crane, xd))
    }

    fn output_hessian_contracted(
        &self,
        x: &SVector<f64, 10>,
        w: &SVector<f64, 12>,
    ) -> SMatrix<f64, 10, 10> {
        dual_hessian_contracted(x, w, |xd| spatial_output(&self.crane, xd))
    }
}
