//! The planar crane in minimal coordinates: the explicit integrators' discrete system and
//! the tracking output (see the parent module for the model and the state layout).
//!
//! The step depends on `(x, u)` only through `w = (θ, ω, r, vxr, vxr⁺, vr⁺)`, with
//! `vxr⁺ = (u₀ − xr)/Δt` and `vr⁺ = (u₁ − r)/Δt`; the map `(x, u) → w` is linear (`T`), so
//! the derivatives are taken in the six variables `w` and pulled back by `T` (no
//! second-order term of the pull-back): gradients forward through the jump and the stages,
//! the Hessian of `z · f` by an adjoint pass that adds each nonlinear node's local Hessian
//! once. `linearize_dual` / `second_order_dual` differentiate the same stages with
//! `num-dual`'s dual numbers, as an independent check.

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualNum, DualSVec64};

use super::{
    ExplicitRk, ExplicitScheme, MAX_STAGES, OutputMap, dual_hessian_contracted, dual_jacobian,
};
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

/// A scalar with its gradient in `w`.
#[derive(Debug, Clone, Copy)]
struct Jet {
    v: f64,
    g: Row,
}

impl Jet {
    const ZERO: Jet = Jet {
        v: 0.0,
        g: Row::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// `self += a · other`.
    #[inline(always)]
    fn axpy(&mut self, a: f64, other: &Self) {
        self.v += a * other.v;
        self.g.axpy(a, &other.g, 1.0);
    }
}

/// The jets of `(θ, ω)`.
type State = (Jet, Jet);

/// The partial derivatives of `φ` (see [`ExplicitRk::phi_jet`]) at one stage, first in
/// `(θ, ω)` and second in `(θ, ω, r, vx, vr)` (the others vanish), and the stage time.
#[derive(Debug, Clone, Copy, Default)]
struct PhiParts {
    p_th: f64,
    p_om: f64,
    h_thth: f64,
    h_thr: f64,
    h_thvx: f64,
    h_omr: f64,
    h_omvr: f64,
    h_rr: f64,
    h_rvx: f64,
    h_rvr: f64,
    t: f64,
}

/// A stage of a substep: its `(θ, ω)` jets and `φ`'s partial derivatives there.
#[derive(Debug, Clone, Copy)]
struct Stage {
    y: State,
    parts: PhiParts,
}

impl Stage {
    const ZERO: Stage = Stage {
        y: (Jet::ZERO, Jet::ZERO),
        parts: PhiParts {
            p_th: 0.0,
            p_om: 0.0,
            h_thth: 0.0,
            h_thr: 0.0,
            h_thvx: 0.0,
            h_omr: 0.0,
            h_omvr: 0.0,
            h_rr: 0.0,
            h_rvx: 0.0,
            h_rvr: 0.0,
            t: 0.0,
        },
    };
}

/// `h += c (a e_kᵀ + e_k aᵀ)`.
#[inline(always)]
fn sym_unit(h: &mut Hess, a: &Row, k: usize, c: f64) {
    for i in 0..NW {
        let v = c * a[i];
        h[(i, k)] += v;
        h[(k, i)] += v;
    }
}

/// `h[(i, j)] += v` and, off the diagonal, `h[(j, i)] += v`.
#[inline(always)]
fn add_pair(h: &mut Hess, i: usize, j: usize, v: f64) {
    h[(i, j)] += v;
    if i != j {
        h[(j, i)] += v;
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

    /// The minimal state of a crane state in the tracking layout
    /// `y = [xm, ym, xr, r, pxm, pym, vxr, vr]` (the VI's state, or the continuous plant's
    /// with its momentum `m·(ẋm, ẏm)`): `θ = atan2(xm − xr, h0 − ym)`, the kinematic
    /// components copied, and `ω` from the mass velocity normal to the string,
    /// `r ω = (p/m)·(cos θ, sin θ) − vxr cos θ`. The string length is the kinematic `r`
    /// (`y[3]`), not the distance of the mass. The inverse of [`OutputMap::output`] on its
    /// image: `state_from_output(output(x)) = x` (to round-off, for `|θ| < π`); a `y` off
    /// the constraint or with a momentum component along the string is projected (only
    /// the angle of the mass and the normal velocity are kept).
    pub fn state_from_output(&self, y: &SVector<f64, 8>) -> SVector<f64, 6> {
        let h0 = self.crane.robot_height();
        let theta = (y[0] - y[2]).atan2(h0 - y[1]);
        let (s, c) = theta.sin_cos();
        let m = self.crane.mass();
        let r = y[3];
        let omega = ((y[4] * c + y[5] * s) / m - y[6] * c) / r;
        SVector::<f64, 6>::new(theta, omega, y[2], r, y[6], y[7])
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

    /// The jets of `(θ, ω⁺)` right after the jump `ω⁺ = ω + ψ(θ, d, r0)`,
    /// `ψ = cos θ d / r0`, `d = vxo − vx`.
    #[inline(always)]
    fn jump_jets(&self, w: &[f64; NW]) -> State {
        let [th, om, r0, vxo, vx, _] = *w;
        let (s, c) = th.sin_cos();
        let (d, ir) = (vxo - vx, 1.0 / r0);
        let psi = c * d * ir;
        let mut g_om = Row::zeros();
        g_om[0] = -s * d * ir;
        g_om[1] = 1.0;
        g_om[2] = -psi * ir;
        g_om[3] = c * ir;
        g_om[4] = -c * ir;
        let mut g_th = Row::zeros();
        g_th[0] = 1.0;
        (
            Jet { v: th, g: g_th },
            Jet {
                v: om + psi,
                g: g_om,
            },
        )
    }

    /// `h += scale · ∇²ψ` in `w`.
    #[inline(always)]
    fn add_jump_hessian(&self, h: &mut Hess, w: &[f64; NW], scale: f64) {
        let [th, _, r0, vxo, vx, _] = *w;
        let (s, c) = th.sin_cos();
        let (d, ir) = (vxo - vx, 1.0 / r0);
        let psi = c * d * ir;
        // In (θ, d, r0) = (w0, w3 − w4, w2): ψ_θθ = −ψ, ψ_θd = −s/r0, ψ_θr = s d/r0²,
        // ψ_dd = 0, ψ_dr = −c/r0², ψ_rr = 2ψ/r0².
        let (p_thd, p_dr) = (-s * ir * scale, -c * ir * ir * scale);
        add_pair(h, 0, 0, -psi * scale);
        add_pair(h, 0, 3, p_thd);
        add_pair(h, 0, 4, -p_thd);
        add_pair(h, 0, 2, s * d * ir * ir * scale);
        add_pair(h, 3, 2, p_dr);
        add_pair(h, 4, 2, -p_dr);
        add_pair(h, 2, 2, 2.0 * psi * ir * ir * scale);
    }

    /// One scheme step of length `h` from time `t0` on the jets, recording its stages.
    #[inline(always)]
    fn substep(
        &self,
        y: &State,
        t0: f64,
        h: f64,
        w: &[f64; NW],
        stages: &mut [Stage; MAX_STAGES],
    ) -> State {
        let mut ks = [*y; MAX_STAGES];
        let mut out = *y;
        for i in 0..S::STAGES {
            let mut yi = *y;
            for (j, kj) in ks.iter().enumerate().take(i) {
                let a = S::A[i][j] * h;
                if a != 0.0 {
                    yi.0.axpy(a, &kj.0);
                    yi.1.axpy(a, &kj.1);
                }
            }
            let (phi, parts) = self.phi_jet(&yi, t0 + S::C[i] * h, w);
            stages[i] = Stage { y: yi, parts };
            // θ' = ω, ω' = φ.
            ks[i] = (yi.1, phi);
            let b = S::B[i] * h;
            out.0.axpy(b, &ks[i].0);
            out.1.axpy(b, &ks[i].1);
        }
        out
    }

    /// The jets of `(θ, ω)` after the jump and `n` substeps.
    #[inline(always)]
    fn flow_jets(&self, w: &[f64; NW], n: usize) -> State {
        let h = self.substep_length();
        let mut stages = [Stage::ZERO; MAX_STAGES];
        let mut y = self.jump_jets(w);
        for m in 0..n {
            y = self.substep(&y, m as f64 * h, h, w, &mut stages);
        }
        y
    }

    /// The Hessian in `w` of `z₀ θ + z₁ ω` at the end of the period, by the adjoint
    /// (reverse) pass through the stages: each nonlinear node (the jump and every stage's
    /// `φ`) adds its local Hessian, pulled back by its inputs' gradients, times its
    /// adjoint. Only `θ` and `ω` are nonlinear in `w`; the stage's string length
    /// `r0 + vr t` and the velocities are linear.
    #[inline(always)]
    fn hessian_jets(&self, w: &[f64; NW], z: (f64, f64)) -> Hess {
        let h = self.substep_length();
        let mut hess = Hess::zeros();
        let mut stages = [Stage::ZERO; MAX_STAGES];
        // The adjoint of (θ, ω) at the end of substep n.
        let mut ybar = z;
        for n in (0..self.substeps).rev() {
            // Substeps are few: recompute where this one starts rather than store them all.
            let y = self.flow_jets(w, n);
            self.substep(&y, n as f64 * h, h, w, &mut stages);
            // Adjoints of the stage states Y_i; k_i = (Y_i.ω, φ(Y_i)),
            // Y_i = y + h Σ_j a_ij k_j, y⁺ = y + h Σ_i b_i k_i.
            let mut stage_bar = [(0.0, 0.0); MAX_STAGES];
            for i in (0..S::STAGES).rev() {
                let b = S::B[i] * h;
                let mut kbar = (b * ybar.0, b * ybar.1);
                for (l, sb) in stage_bar.iter().enumerate().take(S::STAGES).skip(i + 1) {
                    let a = S::A[l][i] * h;
                    kbar.0 += a * sb.0;
                    kbar.1 += a * sb.1;
                }
                let p = &stages[i].parts;
                stage_bar[i] = (kbar.1 * p.p_th, kbar.0 + kbar.1 * p.p_om);
                Self::add_phi_hessian(&mut hess, kbar.1, &stages[i]);
            }
            for sb in stage_bar.iter().take(S::STAGES) {
                ybar.0 += sb.0;
                ybar.1 += sb.1;
            }
        }
        // ybar is the adjoint of (θ, ω⁺), and ω⁺ = ω + ψ.
        self.add_jump_hessian(&mut hess, w, ybar.1);
        hess
    }

    /// `h += c ∇²φ` at a stage, in `w`.
    #[inline(always)]
    fn add_phi_hessian(h: &mut Hess, c: f64, stage: &Stage) {
        let (th, om, p) = (&stage.y.0.g, &stage.y.1.g, &stage.parts);
        let t = p.t;
        // θ with θ, r = r0 + vr t, vx; ω with r, vr; r with r, vx, vr.
        h.ger(c * p.h_thth, th, th, 1.0);
        sym_unit(h, th, 2, c * p.h_thr);
        sym_unit(h, th, 5, c * p.h_thr * t);
        sym_unit(h, th, 4, c * p.h_thvx);
        sym_unit(h, om, 2, c * p.h_omr);
        sym_unit(h, om, 5, c * (p.h_omr * t + p.h_omvr));
        add_pair(h, 2, 2, c * p.h_rr);
        add_pair(h, 2, 5, c * (p.h_rr * t + p.h_rvr));
        add_pair(h, 5, 5, c * (p.h_rr * t * t + 2.0 * p.h_rvr * t));
        add_pair(h, 2, 4, c * p.h_rvx);
        add_pair(h, 5, 4, c * p.h_rvx * t);
    }

    /// The jet of `θ̈ = φ(θ, ω, r, vx, vr) = −(g sin θ + k vx cos θ + 2 vr ω)/r − k ω`
    /// (`k = c/m`) at stage time `t`, where `r = r0 + vr t`, and its partial derivatives.
    #[inline(always)]
    fn phi_jet(&self, y: &State, t: f64, w: &[f64; NW]) -> (Jet, PhiParts) {
        let (th, om) = (&y.0, &y.1);
        let (vx, vr) = (w[4], w[5]);
        let g = self.crane.gravity();
        let k = self.crane.damping() / self.crane.mass();
        let r = w[2] + vr * t;
        let ir = 1.0 / r;
        let irr = ir * ir;
        let (s, c) = th.v.sin_cos();
        let num = g * s + k * vx * c + 2.0 * vr * om.v;
        let (p_th, p_om) = (-(g * c - k * vx * s) * ir, -2.0 * vr * ir - k);
        let (p_r, p_vx, p_vr) = (num * irr, -k * c * ir, -2.0 * om.v * ir);
        // ∂r/∂w = e_r0 + t e_vr.
        let mut grad = th.g * p_th + om.g * p_om;
        grad[2] += p_r;
        grad[4] += p_vx;
        grad[5] += p_vr + p_r * t;
        let parts = PhiParts {
            p_th,
            p_om,
            h_thth: (g * s + k * vx * c) * ir,
            h_thr: (g * c - k * vx * s) * irr,
            h_thvx: k * s * ir,
            h_omr: 2.0 * vr * irr,
            h_omvr: -2.0 * ir,
            h_rr: -2.0 * num * irr * ir,
            h_rvx: k * c * irr,
            h_rvr: 2.0 * om.v * irr,
            t,
        };
        (
            Jet {
                v: -num * ir - k * om.v,
                g: grad,
            },
            parts,
        )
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
        let (th, om) = self.flow_jets(&self.reduced(x, u), self.substeps);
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
        // The other components of f are linear in (x, u).
        let hw = self.hessian_jets(&self.reduced(x, u), (z[0], z[1]));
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
        dual_jacobian(x, |xd| planar_output(&self.crane, xd))
    }

    fn output_hessian_contracted(
        &self,
        x: &SVector<f64, 6>,
        w: &SVector<f64, 8>,
    ) -> SMatrix<f64, 6, 6> {
        dual_hessian_contracted(x, w, |xd| planar_output(&self.crane, xd))
    }
}
