//! The [`Mechanics`] implementation of a frames system in a compiled size class, with
//! inert padding, and the [`Embedding`] of the user's state and input into the padded ones.
//!
//! # Size classes and padding
//!
//! The optimizer stack is compiled for constant sizes, so a frames system runs in a
//! [`FramesMechanics<NQ, ND, NK, NC, NF>`] whose blocks are at least as large as the
//! system's. The real system occupies the leading slots of each block (dynamic
//! configurations `0..nd`, kinematic ones `ND..ND+nk`, constraints `0..nc`, force inputs
//! `0..nf`); the rest is inert:
//!
//! * a padded dynamic configuration is a free unit particle (`L = ½ q̇²`, no force); at
//!   rest at the origin (its padded state is zero) it stays there;
//! * padded constraint `nc + j` is `h = q_{nd + j}` on padded dynamic configuration
//!   `nd + j` (so a system fits a class only if `nd + (NC − nc) ≤ ND`);
//! * padded kinematic configurations and force inputs affect nothing.
//!
//! The real slots of every result are those of the unpadded system exactly (the padding
//! is decoupled), and the padded slots of a step from a zero-padded state are zero.
//!
//! # Derivatives
//!
//! All derivatives are exact: the frame tree is evaluated with num-dual's stack dual
//! numbers (`DualSVec64` for gradients, `Dual2SVec64` and `HyperDualSVec64` for Hessian
//! blocks, the same types over a `Dual64` for third derivatives along a direction).

use std::sync::Arc;

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec, Dual64, DualSVec, HyperDualVec};

type HyperDualSVec<T, const M: usize, const N: usize> = HyperDualVec<T, Const<M>, Const<N>>;

use super::InvalidModel;
use super::spec::{DistanceLength, FrameSystem};
use crate::mechanics::{
    InputForceHessian, InputForceJacobian, Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian,
};
use crate::vi::MidpointVI;

/// The sizes of a compiled class (padded dimensions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ClassSizes {
    /// Dynamic configurations.
    pub nd: usize,
    /// Kinematic configurations.
    pub nk: usize,
    /// Constraints.
    pub nc: usize,
    /// Force inputs.
    pub nf: usize,
}

impl ClassSizes {
    /// Configurations `nd + nk`.
    #[inline]
    pub const fn nq(&self) -> usize {
        self.nd + self.nk
    }

    /// States `nq + nd + nk`.
    #[inline]
    pub const fn nx(&self) -> usize {
        self.nq() + self.nd + self.nk
    }

    /// Inputs `nf + nk`.
    #[inline]
    pub const fn nu(&self) -> usize {
        self.nf + self.nk
    }

    /// DEL unknowns `nd + nc`.
    #[inline]
    pub const fn ns(&self) -> usize {
        self.nd + self.nc
    }
}

/// The compiled size classes of frames systems, smallest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SizeClass {
    /// `nd 3, nk 3, nc 1, nf 1`: the cranes, a pendulum on a driven cart, a double
    /// pendulum on a kinematic cart.
    Small,
    /// `nd 6, nk 4, nc 2, nf 2`.
    Medium,
    /// `nd 11, nk 4, nc 3, nf 4`: up to 8 dynamic configurations with 3 constraints.
    Large,
}

impl SizeClass {
    /// All classes, smallest first.
    pub const ALL: [SizeClass; 3] = [SizeClass::Small, SizeClass::Medium, SizeClass::Large];

    /// The padded sizes of the class.
    #[inline]
    pub const fn sizes(self) -> ClassSizes {
        match self {
            SizeClass::Small => ClassSizes {
                nd: 3,
                nk: 3,
                nc: 1,
                nf: 1,
            },
            SizeClass::Medium => ClassSizes {
                nd: 6,
                nk: 4,
                nc: 2,
                nf: 2,
            },
            SizeClass::Large => ClassSizes {
                nd: 11,
                nk: 4,
                nc: 3,
                nf: 4,
            },
        }
    }

    /// `"small"`, `"medium"` or `"large"`.
    pub fn name(self) -> &'static str {
        match self {
            SizeClass::Small => "small",
            SizeClass::Medium => "medium",
            SizeClass::Large => "large",
        }
    }
}

/// [`FramesMechanics`] of [`SizeClass::Small`].
pub type FramesMechanicsSmall = FramesMechanics<6, 3, 3, 1, 1>;
/// [`FramesMechanics`] of [`SizeClass::Medium`].
pub type FramesMechanicsMedium = FramesMechanics<10, 6, 4, 2, 2>;
/// [`FramesMechanics`] of [`SizeClass::Large`].
pub type FramesMechanicsLarge = FramesMechanics<15, 11, 4, 3, 4>;

/// The midpoint VI of a frames system in [`SizeClass::Small`] (`nx 12`, `nu 4`).
pub type FramesVISmall = MidpointVI<FramesMechanicsSmall, 6, 3, 3, 1, 4, 12, 1, 4>;
/// The midpoint VI of a frames system in [`SizeClass::Medium`] (`nx 20`, `nu 6`).
pub type FramesVIMedium = MidpointVI<FramesMechanicsMedium, 10, 6, 4, 2, 8, 20, 2, 6>;
/// The midpoint VI of a frames system in [`SizeClass::Large`] (`nx 30`, `nu 8`).
pub type FramesVILarge = MidpointVI<FramesMechanicsLarge, 15, 11, 4, 3, 14, 30, 4, 8>;

impl FrameSystem {
    /// The system's own sizes.
    #[inline]
    pub fn sizes(&self) -> ClassSizes {
        ClassSizes {
            nd: self.nd(),
            nk: self.nk(),
            nc: self.nc(),
            nf: self.nf(),
        }
    }

    /// Whether the system fits padded sizes `class`: every block fits and there are
    /// enough padded dynamic configurations for the padded constraints
    /// (`nd + (NC − nc) ≤ ND`).
    pub fn fits(&self, class: ClassSizes) -> bool {
        let s = self.sizes();
        s.nd <= class.nd
            && s.nk <= class.nk
            && s.nc <= class.nc
            && s.nf <= class.nf
            && s.nd + (class.nc - s.nc) <= class.nd
    }

    /// The smallest [`SizeClass`] the system fits, `None` if it is too large for all.
    pub fn size_class(&self) -> Option<SizeClass> {
        SizeClass::ALL.into_iter().find(|c| self.fits(c.sizes()))
    }

    /// [`FrameSystem::size_class`], or an error naming the system's sizes and the largest
    /// class.
    ///
    /// # Errors
    /// [`InvalidModel`] if no class fits.
    pub fn require_size_class(&self) -> Result<SizeClass, InvalidModel> {
        self.size_class().ok_or_else(|| {
            let s = self.sizes();
            let l = SizeClass::Large.sizes();
            InvalidModel {
                message: format!(
                    "the frames system is too large: {} dynamic, {} kinematic configurations, \
                     {} constraints, {} force inputs; the largest size class holds {} dynamic \
                     (including one per missing constraint), {} kinematic, {} constraints, {} \
                     force inputs",
                    s.nd, s.nk, s.nc, s.nf, l.nd, l.nk, l.nc, l.nf
                ),
            }
        })
    }
}

/// Where the user's state, input and configuration indices sit in a padded class.
///
/// User layouts are trep's (see [`FrameSystem`]); padded ones are those of the class's
/// [`MidpointVI`]: `x = [q (NQ); p (ND); v (NK)]`, `u = [u_f (NF); ρ (NK)]`. Scatter a user
/// array into a zero padded one with [`Embedding::scatter`], and gather results back with
/// [`Embedding::gather`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Embedding {
    /// The padded sizes.
    pub class: ClassSizes,
    /// For each user configuration (trep order), its padded configuration index.
    pub configs: Vec<usize>,
    /// For each user state index, its padded state index.
    pub states: Vec<usize>,
    /// For each user input index, its padded input index.
    pub inputs: Vec<usize>,
}

impl Embedding {
    /// The embedding of `system` into `class`.
    ///
    /// # Errors
    /// [`InvalidModel`] if the system does not fit `class`.
    pub fn new(system: &FrameSystem, class: ClassSizes) -> Result<Self, InvalidModel> {
        if !system.fits(class) {
            let s = system.sizes();
            return Err(InvalidModel {
                message: format!(
                    "the frames system (nd {}, nk {}, nc {}, nf {}) does not fit the size class \
                     (nd {}, nk {}, nc {}, nf {}; it needs nd + (class nc - nc) <= class nd)",
                    s.nd, s.nk, s.nc, s.nf, class.nd, class.nk, class.nc, class.nf
                ),
            });
        }
        let (nd, nk) = (system.nd(), system.nk());
        let configs: Vec<usize> = (0..nd).chain((0..nk).map(|j| class.nd + j)).collect();
        let nqp = class.nq();
        let mut states = configs.clone();
        states.extend((0..nd).map(|j| nqp + j));
        states.extend((0..nk).map(|j| nqp + class.nd + j));
        let inputs = (0..system.nf())
            .chain((0..nk).map(|j| class.nf + j))
            .collect();
        Ok(Self {
            class,
            configs,
            states,
            inputs,
        })
    }

    /// Writes the user array `user` into `padded` at `index` (`padded[index[i]] = user[i]`),
    /// setting every other padded slot to zero. `index` is [`Embedding::states`],
    /// [`Embedding::inputs`] or [`Embedding::configs`].
    ///
    /// # Panics
    /// If the lengths disagree with `index` (a programming error).
    pub fn scatter(index: &[usize], user: &[f64], padded: &mut [f64]) {
        assert_eq!(user.len(), index.len(), "Embedding::scatter: user length");
        padded.fill(0.0);
        for (u, &i) in user.iter().zip(index) {
            padded[i] = *u;
        }
    }

    /// Reads the user array back from `padded` (`user[i] = padded[index[i]]`).
    ///
    /// # Panics
    /// If the lengths disagree with `index` (a programming error).
    pub fn gather(index: &[usize], padded: &[f64], user: &mut [f64]) {
        assert_eq!(user.len(), index.len(), "Embedding::gather: user length");
        for (u, &i) in user.iter_mut().zip(index) {
            *u = padded[i];
        }
    }
}

/// A frames system as [`Mechanics`] in padded sizes `NQ = ND + NK`, `NC`, `NF` (see the
/// module documentation for the padding). Cloning shares the system.
#[derive(Debug, Clone)]
pub struct FramesMechanics<
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NF: usize,
> {
    system: Arc<FrameSystem>,
    embedding: Arc<Embedding>,
    /// Padded configuration index of each configuration, by creation index.
    slots: [usize; NQ],
    /// Damping per padded dynamic slot.
    damping: [f64; ND],
    /// Padded configuration index of each force input's configuration.
    force_slots: [usize; NF],
    /// Kinematic indices (into `qk`) of the distance-length configurations.
    length_kin: [usize; NC],
    n_lengths: usize,
    nd: usize,
    nc: usize,
    nf: usize,
}

impl<const NQ: usize, const ND: usize, const NK: usize, const NC: usize, const NF: usize>
    FramesMechanics<NQ, ND, NK, NC, NF>
{
    const SIZES_OK: () = assert!(NQ == ND + NK, "FramesMechanics: NQ must equal ND + NK");

    /// The padded sizes.
    pub const CLASS: ClassSizes = ClassSizes {
        nd: ND,
        nk: NK,
        nc: NC,
        nf: NF,
    };

    /// `system` in these sizes.
    ///
    /// # Errors
    /// [`InvalidModel`] if it does not fit (see [`FrameSystem::fits`]).
    pub fn new(system: Arc<FrameSystem>) -> Result<Self, InvalidModel> {
        let () = Self::SIZES_OK;
        let embedding = Embedding::new(&system, Self::CLASS)?;
        let mut slots = [0; NQ];
        for (c, &t) in system.rank.iter().enumerate() {
            slots[c] = embedding.configs[t];
        }
        let mut damping = [0.0; ND];
        for (c, &d) in system.damping_eff.iter().enumerate() {
            if d > 0.0 {
                damping[slots[c]] = d;
            }
        }
        let mut force_slots = [0; NF];
        for (i, f) in system.spec().forces.iter().enumerate() {
            force_slots[i] = slots[f.config];
        }
        let mut length_kin = [0; NC];
        let mut n_lengths = 0;
        for d in &system.spec().distances {
            if let DistanceLength::Config(c) = d.length {
                length_kin[n_lengths] = slots[c] - ND;
                n_lengths += 1;
            }
        }
        Ok(Self {
            nd: system.nd(),
            nc: system.nc(),
            nf: system.nf(),
            system,
            embedding: Arc::new(embedding),
            slots,
            damping,
            force_slots,
            length_kin,
            n_lengths,
        })
    }

    /// The system.
    #[inline]
    pub fn system(&self) -> &Arc<FrameSystem> {
        &self.system
    }

    /// Where the user's indices sit in the padded layouts.
    #[inline]
    pub fn embedding(&self) -> &Embedding {
        &self.embedding
    }

    #[inline(always)]
    fn slots(&self) -> &[usize] {
        &self.slots[..self.system.spec().configs.len()]
    }

    /// The Hessian blocks of `L` over the first `N` configurations and velocities: the
    /// frames part and the padding `½ q̇²` of the padded dynamic slots.
    #[inline]
    fn padded_hessian<const N: usize>(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
    ) -> PhaseHessian<N> {
        let sys = &*self.system;
        let slots = self.slots();
        let seed2 = |x: f64, i: usize| {
            let d = Dual2SVec::<f64, N>::from_re(x);
            if i < N { d.derivative(i) } else { d }
        };
        let real2 = |x: f64| Dual2SVec::<f64, N>::from_re(x);
        let qd: [_; NQ] = std::array::from_fn(|i| seed2(q[i], i));
        let vr: [_; NQ] = std::array::from_fn(|i| real2(v[i]));
        let qq = sys
            .lagrangian_t(slots, &qd, &vr)
            .v2
            .unwrap_generic(Const::<N>, Const::<N>);
        let qr: [_; NQ] = std::array::from_fn(|i| real2(q[i]));
        let vd: [_; NQ] = std::array::from_fn(|i| seed2(v[i], i));
        let vv = sys
            .lagrangian_t(slots, &qr, &vd)
            .v2
            .unwrap_generic(Const::<N>, Const::<N>);
        let qh: [_; NQ] = std::array::from_fn(|i| {
            let d = HyperDualSVec::<f64, N, N>::from_re(q[i]);
            if i < N { d.derivative1(i) } else { d }
        });
        let vh: [_; NQ] = std::array::from_fn(|i| {
            let d = HyperDualSVec::<f64, N, N>::from_re(v[i]);
            if i < N { d.derivative2(i) } else { d }
        });
        let qv = sys
            .lagrangian_t(slots, &qh, &vh)
            .eps1eps2
            .unwrap_generic(Const::<N>, Const::<N>);
        let mut h = PhaseHessian { qq, qv, vv };
        for j in self.nd..ND {
            h.vv[(j, j)] += 1.0;
        }
        h
    }
}

impl<const NQ: usize, const ND: usize, const NK: usize, const NC: usize, const NF: usize>
    Mechanics<NQ, ND, NK, NC, NF> for FramesMechanics<NQ, ND, NK, NC, NF>
{
    const KINEMATIC_DOMAIN: &'static str =
        "every Distance length configuration > 0 (and a finite configuration)";

    #[inline]
    fn kinematic_in_domain(&self, qk: &SVector<f64, NK>) -> bool {
        self.length_kin[..self.n_lengths]
            .iter()
            .all(|&j| qk[j] > 0.0)
    }

    fn lagrangian(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> f64 {
        let mut l = self
            .system
            .lagrangian_t(self.slots(), q.as_slice(), v.as_slice());
        for j in self.nd..ND {
            l += 0.5 * v[j] * v[j];
        }
        l
    }

    fn lagrangian_gradient(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> PhaseGradient<NQ> {
        let sys = &*self.system;
        let slots = self.slots();
        let qd: [_; NQ] = std::array::from_fn(|i| DualSVec::<f64, NQ>::from_re(q[i]).derivative(i));
        let vr: [_; NQ] = std::array::from_fn(|i| DualSVec::<f64, NQ>::from_re(v[i]));
        let gq = sys
            .lagrangian_t(slots, &qd, &vr)
            .eps
            .unwrap_generic(Const::<NQ>, U1);
        let qr: [_; NQ] = std::array::from_fn(|i| DualSVec::<f64, NQ>::from_re(q[i]));
        let vd: [_; NQ] = std::array::from_fn(|i| DualSVec::<f64, NQ>::from_re(v[i]).derivative(i));
        let mut gv = sys
            .lagrangian_t(slots, &qr, &vd)
            .eps
            .unwrap_generic(Const::<NQ>, U1);
        for j in self.nd..ND {
            gv[j] += v[j];
        }
        PhaseGradient { q: gq, v: gv }
    }

    fn lagrangian_hessian(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> PhaseHessian<NQ> {
        self.padded_hessian::<NQ>(q, v)
    }

    fn lagrangian_hessian_dynamic(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
    ) -> PhaseHessian<ND> {
        self.padded_hessian::<ND>(q, v)
    }

    fn lagrangian_third(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        cq: &SVector<f64, NQ>,
        cv: &SVector<f64, NQ>,
    ) -> PhaseHessian<NQ> {
        // The Hessian of the directional derivative D_c L: the same blocks as
        // `padded_hessian`, over scalars whose inner `Dual64` carries the direction. The
        // padding (½ q̇²) has no third derivative.
        let sys = &*self.system;
        let slots = self.slots();
        let dq = |i: usize| Dual64::new(q[i], cq[i]);
        let dv = |i: usize| Dual64::new(v[i], cv[i]);
        let eps = |m: SMatrix<Dual64, NQ, NQ>| m.map(|d| d.eps);
        let qd: [_; NQ] =
            std::array::from_fn(|i| Dual2SVec::<Dual64, NQ>::from_re(dq(i)).derivative(i));
        let vr: [_; NQ] = std::array::from_fn(|i| Dual2SVec::<Dual64, NQ>::from_re(dv(i)));
        let qq = eps(sys
            .lagrangian_t(slots, &qd, &vr)
            .v2
            .unwrap_generic(Const::<NQ>, Const::<NQ>));
        let qr: [_; NQ] = std::array::from_fn(|i| Dual2SVec::<Dual64, NQ>::from_re(dq(i)));
        let vd: [_; NQ] =
            std::array::from_fn(|i| Dual2SVec::<Dual64, NQ>::from_re(dv(i)).derivative(i));
        let vv = eps(sys
            .lagrangian_t(slots, &qr, &vd)
            .v2
            .unwrap_generic(Const::<NQ>, Const::<NQ>));
        let qh: [_; NQ] =
            std::array::from_fn(|i| HyperDualSVec::<Dual64, NQ, NQ>::from_re(dq(i)).derivative1(i));
        let vh: [_; NQ] =
            std::array::from_fn(|i| HyperDualSVec::<Dual64, NQ, NQ>::from_re(dv(i)).derivative2(i));
        let qv = eps(sys
            .lagrangian_t(slots, &qh, &vh)
            .eps1eps2
            .unwrap_generic(Const::<NQ>, Const::<NQ>));
        PhaseHessian { qq, qv, vv }
    }

    #[inline]
    fn force(&self, _q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> SVector<f64, ND> {
        SVector::from_fn(|i, _| -self.damping[i] * v[i])
    }

    #[inline]
    fn force_jacobian(
        &self,
        _q: &SVector<f64, NQ>,
        _v: &SVector<f64, NQ>,
    ) -> PhaseJacobian<ND, NQ> {
        let mut dv = SMatrix::<f64, ND, NQ>::zeros();
        for i in 0..ND {
            dv[(i, i)] = -self.damping[i];
        }
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: dv,
        }
    }

    #[inline]
    fn force_jacobian_dynamic(
        &self,
        _q: &SVector<f64, NQ>,
        _v: &SVector<f64, NQ>,
    ) -> PhaseJacobian<ND, ND> {
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::from_diagonal(&SVector::from_fn(|i, _| -self.damping[i])),
        }
    }

    #[inline]
    fn force_hessian(
        &self,
        _q: &SVector<f64, NQ>,
        _v: &SVector<f64, NQ>,
        _w: &SVector<f64, ND>,
    ) -> PhaseHessian<NQ> {
        PhaseHessian::zeros()
    }

    #[inline]
    fn input_force(
        &self,
        _q: &SVector<f64, NQ>,
        _v: &SVector<f64, NQ>,
        uf: &SVector<f64, NF>,
    ) -> SVector<f64, ND> {
        let mut f = SVector::<f64, ND>::zeros();
        for i in 0..self.nf {
            f[self.force_slots[i]] += uf[i];
        }
        f
    }

    #[inline]
    fn input_force_jacobian(
        &self,
        _q: &SVector<f64, NQ>,
        _v: &SVector<f64, NQ>,
        _uf: &SVector<f64, NF>,
    ) -> InputForceJacobian<ND, NQ, NF> {
        let mut j = InputForceJacobian::zeros();
        for i in 0..self.nf {
            j.u[(self.force_slots[i], i)] = 1.0;
        }
        j
    }

    #[inline]
    fn input_force_hessian(
        &self,
        _q: &SVector<f64, NQ>,
        _v: &SVector<f64, NQ>,
        _uf: &SVector<f64, NF>,
        _w: &SVector<f64, ND>,
    ) -> InputForceHessian<NQ, NF> {
        InputForceHessian::zeros()
    }

    fn constraint(&self, q: &SVector<f64, NQ>) -> SVector<f64, NC> {
        let mut h = SVector::<f64, NC>::zeros();
        for k in 0..self.nc {
            h[k] = self.system.distance_t(k, self.slots(), q.as_slice());
        }
        for k in self.nc..NC {
            h[k] = q[self.nd + k - self.nc];
        }
        h
    }

    fn constraint_jacobian(&self, q: &SVector<f64, NQ>) -> SMatrix<f64, NC, NQ> {
        let mut jac = SMatrix::<f64, NC, NQ>::zeros();
        if self.nc > 0 {
            let qd: [_; NQ] =
                std::array::from_fn(|i| DualSVec::<f64, NQ>::from_re(q[i]).derivative(i));
            for k in 0..self.nc {
                let g = self
                    .system
                    .distance_t(k, self.slots(), &qd)
                    .eps
                    .unwrap_generic(Const::<NQ>, U1);
                jac.set_row(k, &g.transpose());
            }
        }
        for k in self.nc..NC {
            jac[(k, self.nd + k - self.nc)] = 1.0;
        }
        jac
    }

    fn constraint_hessian(
        &self,
        q: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
    ) -> SMatrix<f64, NQ, NQ> {
        if self.nc == 0 {
            return SMatrix::zeros();
        }
        let qd: [_; NQ] =
            std::array::from_fn(|i| Dual2SVec::<f64, NQ>::from_re(q[i]).derivative(i));
        self.system
            .weighted_constraints_t(lambda.as_slice(), self.slots(), &qd)
            .v2
            .unwrap_generic(Const::<NQ>, Const::<NQ>)
    }

    fn constraint_hessian_dir(
        &self,
        q: &SVector<f64, NQ>,
        w: &SVector<f64, NQ>,
    ) -> SMatrix<f64, NC, NQ> {
        let mut out = SMatrix::<f64, NC, NQ>::zeros();
        if self.nc > 0 {
            // The gradient of h_k over scalars carrying the direction w: its directional
            // parts are (∂²h_k) w.
            let qd: [_; NQ] = std::array::from_fn(|i| {
                DualSVec::<Dual64, NQ>::from_re(Dual64::new(q[i], w[i])).derivative(i)
            });
            for k in 0..self.nc {
                let g = self
                    .system
                    .distance_t(k, self.slots(), &qd)
                    .eps
                    .unwrap_generic(Const::<NQ>, U1);
                for i in 0..NQ {
                    out[(k, i)] = g[i].eps;
                }
            }
        }
        out
    }

    fn constraint_third(
        &self,
        q: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
        w: &SVector<f64, NQ>,
    ) -> SMatrix<f64, NQ, NQ> {
        if self.nc == 0 {
            return SMatrix::zeros();
        }
        let qd: [_; NQ] = std::array::from_fn(|i| {
            Dual2SVec::<Dual64, NQ>::from_re(Dual64::new(q[i], w[i])).derivative(i)
        });
        self.system
            .weighted_constraints_t(lambda.as_slice(), self.slots(), &qd)
            .v2
            .unwrap_generic(Const::<NQ>, Const::<NQ>)
            .map(|d| d.eps)
    }
}
