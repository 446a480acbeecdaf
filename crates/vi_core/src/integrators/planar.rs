//! The planar crane in minimal coordinates: the explicit integrators' discrete system and
//! the tracking output (see the parent module for the model and the state layout).
//!
//! The step depends on `(x, u)` only through `w = (θ, ω, r, vxr, vxr⁺, vr⁺)`, with
//! `vxr⁺ = (u₀ − xr)/Δt` and `vr⁺ = (u₁ − r)/Δt`; the map `(x, u) → w` is linear (`T`), so
//! the derivatives are taken in the six variables `w` by dual numbers and pulled back by
//! `T` (no second-order term of the pull-back).

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualNum, DualSVec64};

use super::{ExplicitRk, ExplicitScheme, MAX_STAGES, OutputMap};
use crate::error::StepError;
use crate::mechanics::{Mechanics, PlanarCrane};
use crate::system::DiscreteSystem;

/// The names of the planar state `x = [θ, ω, xr, r, vxr, vr]`.
pub const PLANAR_STATE_NAMES: [&str; 6] = ["theta", "omega", "xr", "r", "vxr", "vr"];

/// The names of the planar tracking output (the VI's state layout).
pub const PLANAR_OUTPUT_NAMES: [&str; 8] = ["xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr"];

/// The reduced variables `w` of a step.
const NW: usize = 6;

type Row = SVector<f64, NW>;
type Hess = SMatrix<f64, NW, NW>;

/// The second-order part of a [`Jet`]: a Hessian in `w`, or nothing for first derivatives
/// (so `linearize` neither computes nor copies Hessians).
trait Curvature: Copy {
    const ON: bool;
    fn zero() -> Self;
    /// `self += a · other`.
    fn add_scaled(&mut self, a: f64, other: &Self);
    /// `self += c (a e_kᵀ + e_k aᵀ)`.
    fn sym_unit(&mut self, a: &Row, k: usize, c: f64);
    /// `self += c a aᵀ`.
    fn outer(&mut self, a: &Row, c: f64);
    /// `self[(i, j)] += v` and, off the diagonal, `self[(j, i)] += v`.
    fn add_pair(&mut self, i: usize, j: usize, v: f64);
}

impl Curvature for () {
    const ON: bool = false;
    #[inline(always)]
    fn zero() -> Self {}
    #[inline(always)]
    fn add_scaled(&mut self, _a: f64, _other: &Self) {}
    #[inline(always)]
    fn sym_unit(&mut self, _a: &Row, _k: usize, _c: f64) {}
    #[inline(always)]
    fn outer(&mut self, _a: &Row, _c: f64) {}
    #[inline(always)]
    fn add_pair(&mut self, _i: usize, _j: usize, _v: f64) {}
}

impl Curvature for Hess {
    const ON: bool = true;
    #[inline(always)]
    fn zero() -> Self {
        Hess::zeros()
    }
    #[inline(always)]
    fn add_scaled(&mut self, a: f64, other: &Self) {
        *self += other * a;
    }
    #[inline(always)]
    fn sym_unit(&mut self, a: &Row, k: usize, c: f64) {
        for i in 0..NW {
            let v = c * a[i];
            self[(i, k)] += v;
            self[(k, i)] += v;
        }
    }
    #[inline(always)]
    fn outer(&mut self, a: &Row, c: f64) {
        self.ger(c, a, a, 1.0);
    }
    #[inline(always)]
    fn add_pair(&mut self, i: usize, j: usize, v: f64) {
        self[(i, j)] += v;
        if i != j {
            self[(j, i)] += v;
        }
    }
}

/// A scalar with its gradient and (if `H` is [`Hess`]) its Hessian in `w`.
#[derive(Debug, Clone, Copy)]
struct Jet<H> {
    v: f64,
    g: Row,
    h: H,
}

impl<H: Curvature> Jet<H> {
    /// `self += a · other`.
    #[inline(always)]
    fn axpy(&mut self, a: f64, other: &Self) {
        self.v += a * other.v;
        self.g.axpy(a, &other.g, 1.0);
        self.h.add_scaled(a, &other.h);
    }
}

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

    /// `(θ, ω)` at the end of the period from `w` in any scalar: the jump, then
    /// `substeps` scheme steps with the string length linear in time.
    #[inline(always)]
    fn flow<D: DualNum<Primitive = f64> + Copy>(&self, w: [D; NW]) -> (D, D) {
        let [th, om, r0, vxo, vx, vr] = w;
        let g = self.crane.gravity();
        let k = self.crane.damping() / self.crane.mass();
        let f = |t: f64, th: D, om: D| {
            let ir = (r0 + vr * t).recip();
            let (s, c) = th.sin_cos();
            (om, -(s * g + c * vx * k + vr * om * 2.0) * ir - om * k)
        };
        let h = self.substep_length();
        let mut y = (th, om + th.cos() * (vxo - vx) / r0);
        for n in 0..self.substeps {
            let t0 = n as f64 * h;
            let mut ks = [y; MAX_STAGES];
            for i in 0..S::STAGES {
                let mut yi = y;
                for (j, kj) in ks.iter().enumerate().take(i) {
                    let a = S::A[i][j] * h;
                    if a != 0.0 {
                        yi = (yi.0 + kj.0 * a, yi.1 + kj.1 * a);
                    }
                }
                ks[i] = f(t0 + S::C[i] * h, yi.0, yi.1);
            }
            for (i, ki) in ks.iter().enumerate().take(S::STAGES) {
                let b = S::B[i] * h;
                y = (y.0 + ki.0 * b, y.1 + ki.1 * b);
            }
        }
        y
    }

    #[inline(always)]
    fn substep_length(&self) -> f64 {
        let n = self.substeps as f64;
        self.dt / n
    }

    /// The jets of `(θ, ω)` at the end of the period: values, gradients in `w` and, if
    /// `H` is [`Hess`], Hessians in `w`, by the chain rule through the jump and the stages. Only
    /// `θ` and `ω` are nonlinear in `w` along the way; the stage's string length and
    /// velocities are linear, so each right-hand side adds its local Hessian through three
    /// symmetric rank-2 updates.
    #[inline(always)]
    fn flow_jets<H: Curvature>(&self, w: &[f64; NW]) -> (Jet<H>, Jet<H>) {
        let [th, _, r0, vxo, vx, _] = *w;
        let e = |i: usize| Row::from_fn(|j, _| f64::from(u8::from(i == j)));
        // Jump: ω⁺ = ω + ψ(θ, d, r0), ψ = cos θ d / r0, d = vxo − vx.
        let (s, c) = th.sin_cos();
        let d = vxo - vx;
        let ir = 1.0 / r0;
        let psi = c * d * ir;
        let g_d = e(3) - e(4);
        let mut om_jet = Jet {
            v: w[1] + psi,
            g: e(1) - e(0) * (s * d * ir) + g_d * (c * ir) - e(2) * (psi * ir),
            h: H::zero(),
        };
        if H::ON {
            // In (θ, d, r0) = (w0, w3 − w4, w2): ψ_θθ = −ψ, ψ_θd = −s/r0, ψ_θr = s d/r0²,
            // ψ_dd = 0, ψ_dr = −c/r0², ψ_rr = 2ψ/r0².
            let hh = &mut om_jet.h;
            let (p_thd, p_dr) = (-s * ir, -c * ir * ir);
            hh.add_pair(0, 0, -psi);
            hh.add_pair(0, 3, p_thd);
            hh.add_pair(0, 4, -p_thd);
            hh.add_pair(0, 2, s * d * ir * ir);
            hh.add_pair(3, 2, p_dr);
            hh.add_pair(4, 2, -p_dr);
            hh.add_pair(2, 2, 2.0 * psi * ir * ir);
        }
        let mut y = (
            Jet {
                v: th,
                g: e(0),
                h: H::zero(),
            },
            om_jet,
        );
        let h = self.substep_length();
        for n in 0..self.substeps {
            let t0 = n as f64 * h;
            let mut ks = [y; MAX_STAGES];
            for i in 0..S::STAGES {
                let mut yi = y;
                for (j, kj) in ks.iter().enumerate().take(i) {
                    let a = S::A[i][j] * h;
                    if a != 0.0 {
                        yi.0.axpy(a, &kj.0);
                        yi.1.axpy(a, &kj.1);
                    }
                }
                ks[i] = (yi.1, self.phi_jet(&yi, t0 + S::C[i] * h, w));
            }
            for (i, ki) in ks.iter().enumerate().take(S::STAGES) {
                let b = S::B[i] * h;
                y.0.axpy(b, &ki.0);
                y.1.axpy(b, &ki.1);
            }
        }
        y
    }

    /// The jet of `θ̈ = φ(θ, ω, r, vx, vr) = −(g sin θ + k vx cos θ + 2 vr ω)/r − k ω`
    /// (`k = c/m`) at stage time `t`, where `r = r0 + vr t`.
    #[inline(always)]
    fn phi_jet<H: Curvature>(&self, y: &(Jet<H>, Jet<H>), t: f64, w: &[f64; NW]) -> Jet<H> {
        let (th, om) = (&y.0, &y.1);
        let (vx, vr) = (w[4], w[5]);
        let g = self.crane.gravity();
        let k = self.crane.damping() / self.crane.mass();
        let r = w[2] + vr * t;
        let ir = 1.0 / r;
        let (s, c) = th.v.sin_cos();
        let num = g * s + k * vx * c + 2.0 * vr * om.v;
        let (p_th, p_om) = (-(g * c - k * vx * s) * ir, -2.0 * vr * ir - k);
        let (p_r, p_vx, p_vr) = (num * ir * ir, -k * c * ir, -2.0 * om.v * ir);
        // ∂r/∂w = e_r0 + t e_vr.
        let mut g_r = Row::zeros();
        g_r[2] = 1.0;
        g_r[5] = t;
        let mut grad = th.g * p_th + om.g * p_om + g_r * p_r;
        grad[4] += p_vx;
        grad[5] += p_vr;
        let mut hess = H::zero();
        if H::ON {
            hess.add_scaled(p_th, &th.h);
            hess.add_scaled(p_om, &om.h);
            // Local second derivatives of φ (the others vanish).
            let irr = ir * ir;
            let (h_thth, h_thr, h_thvx) = (
                (g * s + k * vx * c) * ir,
                (g * c - k * vx * s) * irr,
                k * s * ir,
            );
            let (h_omr, h_omvr) = (2.0 * vr * irr, -2.0 * ir);
            let (h_rr, h_rvx, h_rvr) = (-2.0 * num * irr * ir, k * c * irr, 2.0 * om.v * irr);
            // θ with θ, r = r0 + vr t, vx; ω with r, vr; r with r, vx, vr.
            hess.outer(&th.g, h_thth);
            hess.sym_unit(&th.g, 2, h_thr);
            hess.sym_unit(&th.g, 5, h_thr * t);
            hess.sym_unit(&th.g, 4, h_thvx);
            hess.sym_unit(&om.g, 2, h_omr);
            hess.sym_unit(&om.g, 5, h_omr * t + h_omvr);
            hess.add_pair(2, 2, h_rr);
            hess.add_pair(2, 5, h_rr * t + h_rvr);
            hess.add_pair(5, 5, h_rr * t * t + 2.0 * h_rvr * t);
            hess.add_pair(2, 4, h_rvx);
            hess.add_pair(5, 4, h_rvx * t);
        }
        Jet {
            v: -num * ir - k * om.v,
            g: grad,
            h: hess,
        }
    }

    /// `A`, `B` by dual numbers through the same stages (`num-dual`): slower than
    /// [`DiscreteSystem::linearize`], an independent check of its chain rule.
    pub fn linearize_dual(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>) {
        let w = self.reduced(x, u);
        let wd: [DualSVec64<NW>; NW] =
            std::array::from_fn(|i| DualSVec64::from_re(w[i]).derivative(i));
        let (th, om) = self.flow(wd);
        let g_th = th.eps.unwrap_generic(Const::<NW>, U1);
        let g_om = om.eps.unwrap_generic(Const::<NW>, U1);
        let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
        self.fill_jacobian(&g_th, &g_om, &mut a, &mut b);
        (a, b)
    }

    /// The Hessian of `z · f` over `(x, u)` (`8 × 8`) by second-order dual numbers through
    /// the same stages: an independent check of [`DiscreteSystem::second_order`].
    pub fn second_order_dual(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
        z: &SVector<f64, 6>,
    ) -> SMatrix<f64, 8, 8> {
        let w = self.reduced(x, u);
        let wd: [Dual2SVec64<NW>; NW] =
            std::array::from_fn(|i| Dual2SVec64::from_re(w[i]).derivative(i));
        let (th, om) = self.flow(wd);
        let s = th * z[0] + om * z[1];
        let t = self.reduced_jacobian();
        t.transpose() * s.v2.unwrap_generic(Const::<NW>, Const::<NW>) * t
    }

    /// `Tᵀ H T` for a Hessian `H` in `w`, using that each column of `T` has at most two
    /// entries.
    #[inline(always)]
    fn pull_back(&self, hw: &Hess) -> SMatrix<f64, 8, 8> {
        let idt = 1.0 / self.dt;
        // Column j of T as (w index, coefficient) pairs; x5 (the old vr) does not enter.
        let cols: [[(usize, f64); 2]; 8] = [
            [(0, 1.0), (0, 0.0)],
            [(1, 1.0), (1, 0.0)],
            [(4, -idt), (4, 0.0)],
            [(2, 1.0), (5, -idt)],
            [(3, 1.0), (3, 0.0)],
            [(0, 0.0), (0, 0.0)],
            [(4, idt), (4, 0.0)],
            [(5, idt), (5, 0.0)],
        ];
        SMatrix::<f64, 8, 8>::from_fn(|a, b| {
            let mut v = 0.0;
            for &(i, ci) in &cols[a] {
                for &(j, cj) in &cols[b] {
                    v += ci * cj * hw[(i, j)];
                }
            }
            v
        })
    }

    /// Writes `A`, `B` from the gradients of `θ`, `ω` in `w`; the other rows are linear.
    #[inline(always)]
    fn fill_jacobian(
        &self,
        g_th: &Row,
        g_om: &Row,
        a: &mut SMatrix<f64, 6, 6>,
        b: &mut SMatrix<f64, 6, 2>,
    ) {
        let idt = 1.0 / self.dt;
        // The rows of gᵀ T: x5 (the old vr) does not enter.
        let pull = |g: &Row| {
            [
                g[0],
                g[1],
                -g[4] * idt,
                g[2] - g[5] * idt,
                g[3],
                0.0,
                g[4] * idt,
                g[5] * idt,
            ]
        };
        let (row_th, row_om) = (pull(g_th), pull(g_om));
        *a = SMatrix::zeros();
        *b = SMatrix::zeros();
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
    }

    /// The string stays longer than zero over the period iff it is at both ends (it is
    /// linear in time): the state and the input must be in the domain.
    #[inline(always)]
    fn check_domain(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> Result<(), StepError> {
        if !self.state_in_domain(x) {
            Err(StepError::OutOfDomain("state"))
        } else if !self.input_in_domain(u) {
            Err(StepError::OutOfDomain("input"))
        } else {
            Ok(())
        }
    }
}

impl<S: ExplicitScheme> DiscreteSystem<6, 2> for ExplicitRk<S, PlanarCrane> {
    /// An explicit step keeps nothing: the derivatives re-run the stages.
    type StageData = ();

    const DOMAIN: &'static str = <PlanarCrane as Mechanics<4, 2, 2, 1>>::KINEMATIC_DOMAIN;

    /// The input is the kinematic configuration at the next step.
    #[inline(always)]
    fn input_in_domain(&self, u: &SVector<f64, 2>) -> bool {
        self.crane.kinematic_in_domain(u)
    }

    /// The kinematic configuration `(xr, r)` of the state.
    #[inline(always)]
    fn state_in_domain(&self, x: &SVector<f64, 6>) -> bool {
        self.crane
            .kinematic_in_domain(&SVector::<f64, 2>::new(x[2], x[3]))
    }

    fn step(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
        _data: &mut (),
    ) -> Result<SVector<f64, 6>, StepError> {
        self.check_domain(x, u)?;
        let w = self.reduced(x, u);
        let (th, om) = self.flow(w);
        let xn = SVector::<f64, 6>::new(th, om, u[0], u[1], w[4], w[5]);
        if finite(xn.as_slice()) {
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
        self.check_domain(x, u)?;
        let (th, om) = self.flow_jets::<()>(&self.reduced(x, u));
        self.fill_jacobian(&th.g, &om.g, a, b);
        // The other rows are finite with Δt.
        if finite(th.g.as_slice()) && finite(om.g.as_slice()) {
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
        self.check_domain(x, u)?;
        let (th, om) = self.flow_jets::<Hess>(&self.reduced(x, u));
        // The other components of f are linear in (x, u).
        let mut hw = th.h * z[0];
        hw.add_scaled(z[1], &om.h);
        let h = self.pull_back(&hw);
        *fxx = h.fixed_view::<6, 6>(0, 0).into_owned();
        *fxu = h.fixed_view::<6, 2>(0, 6).into_owned();
        *fuu = h.fixed_view::<2, 2>(6, 6).into_owned();
        if finite(hw.as_slice()) {
            Ok(())
        } else {
            Err(StepError::NonFinite("second-order derivatives"))
        }
    }
}

#[inline(always)]
fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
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
