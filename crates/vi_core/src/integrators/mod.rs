//! Explicit Runge–Kutta integrators of the cranes in minimal coordinates.
//!
//! The alternative to the midpoint VI that issue 16 compares inside the optimizer: the
//! crane's string angle `θ` is the only dynamic coordinate, the robot position `xr` and
//! the string length `r` are kinematic, prescribed as in the VI by their values at the next
//! sample (`u = [xr(k+1), r(k+1)]`, linear in time over a period). An explicit scheme
//! integrates the continuous equation of motion over the period; the kink of the
//! kinematic inputs at `t_k` is applied first, as a jump of `θ̇`.
//!
//! * [`Rk4`] and [`ExplicitEuler`]: [`ExplicitRk`] with the classical fourth-order and the
//!   forward Euler scheme, `substeps ≥ 1` equal steps per period, as
//!   [`crate::DiscreteSystem`]s with exact first and second derivatives: gradients forward
//!   through the jump and the Butcher stages, the Hessians of `z · f` by an adjoint pass
//!   (`linearize_dual` and `second_order_dual` compute the same by `num-dual`'s dual
//!   numbers, as a check). `second_order` recomputes the start of each substep, so its
//!   cost grows like `substeps²` (1–4 substeps are the useful range). An
//!   explicit step keeps no stage data (`StageData = ()`); the derivatives re-run the
//!   stages. The domain is the crane's, `r > 0`, declared through `input_in_domain` and
//!   `state_in_domain`; outside it the step fails with `StepError::OutOfDomain`.
//! * [`OutputMap`]: the map from the minimal state to the crane's tracking output
//!   `[xm, ym, xr, r, pxm, pym, vxr, vr]`, which is the VI's state (for [`crate::CraneVI`]
//!   the identity), so one cost fits every integrator. The VI's momentum agrees with the
//!   exact one to O(Δt²) only normal to the string; along it the VI's is off by about
//!   `Δt/2` times the string tension (its constraint impulse acts at the left end of a
//!   step), which a cost on `pxm, pym` sees.
//!
//! Planar crane, state `x = [θ, ω, xr, r, vxr, vr]`: `θ` from the downward vertical and its
//! rate `ω`, both left limits at `t_k`; `vxr, vr` the kinematic velocities of the period
//! just ended (the peers' harness layout). The mass hangs at `(xr + r sin θ, h0 − r cos θ)`.
//!
//! * Inside a period (`ẍr = r̈ = 0`), from the Lagrangian with damping `−c v` on the mass:
//!   `θ̈ = −(g sin θ + (c/m) ẋr cos θ)/r − (2 ṙ/r + c/m) θ̇`.
//! * At `t_k` the kinematic velocities jump to `v = (u − (xr, r))/Δt`. The impulse the string
//!   exerts on the mass is along the string, so the mass velocity normal to the string,
//!   `ẋr cos θ + r θ̇` (equivalently the momentum `p_θ = m r (ẋr cos θ + r θ̇)`), is
//!   continuous: `ω⁺ = ω + cos θ (vxr − vxr⁺)/r`; a jump of `ṙ` does not change `ω`.

mod planar;
mod spatial;

use std::marker::PhantomData;

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualSVec64};

use crate::mechanics::InvalidParameter;

pub use planar::{PLANAR_OUTPUT_NAMES, PLANAR_STATE_NAMES};
pub use spatial::{SPATIAL_OUTPUT_NAMES, SPATIAL_STATE_NAMES};

/// The most stages of an [`ExplicitScheme`].
pub const MAX_STAGES: usize = 4;

/// An explicit Runge–Kutta scheme given by its Butcher tableau (`STAGES ≤ MAX_STAGES`;
/// entries past `STAGES` are unused, `A` is strictly lower triangular).
pub trait ExplicitScheme: Copy + Default + Send + Sync + 'static {
    /// A short name (`"rk4"`, `"euler"`).
    const NAME: &'static str;
    /// The order of accuracy.
    const ORDER: u32;
    /// The number of stages.
    const STAGES: usize;
    /// Stage coefficients `a_ij`.
    const A: [[f64; MAX_STAGES]; MAX_STAGES];
    /// Weights `b_i`.
    const B: [f64; MAX_STAGES];
    /// Nodes `c_i` (stage times as fractions of the step).
    const C: [f64; MAX_STAGES];
}

/// The classical fourth-order Runge–Kutta scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rk4Scheme;

/// The forward Euler scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EulerScheme;

impl ExplicitScheme for Rk4Scheme {
    const NAME: &'static str = "rk4";
    const ORDER: u32 = 4;
    const STAGES: usize = 4;
    const A: [[f64; MAX_STAGES]; MAX_STAGES] = [
        [0.0, 0.0, 0.0, 0.0],
        [0.5, 0.0, 0.0, 0.0],
        [0.0, 0.5, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    const B: [f64; MAX_STAGES] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
    const C: [f64; MAX_STAGES] = [0.0, 0.5, 0.5, 1.0];
}

impl ExplicitScheme for EulerScheme {
    const NAME: &'static str = "euler";
    const ORDER: u32 = 1;
    const STAGES: usize = 1;
    const A: [[f64; MAX_STAGES]; MAX_STAGES] = [[0.0; MAX_STAGES]; MAX_STAGES];
    const B: [f64; MAX_STAGES] = [1.0, 0.0, 0.0, 0.0];
    const C: [f64; MAX_STAGES] = [0.0; MAX_STAGES];
}

/// An explicit Runge–Kutta integrator `S` of the crane `M` in minimal coordinates with
/// period `dt` split into `substeps` equal steps. See the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExplicitRk<S, M> {
    crane: M,
    dt: f64,
    substeps: usize,
    scheme: PhantomData<S>,
}

/// The classical RK4 integrator of a crane in minimal coordinates.
pub type Rk4<M = crate::PlanarCrane> = ExplicitRk<Rk4Scheme, M>;

/// The forward Euler integrator of a crane in minimal coordinates.
pub type ExplicitEuler<M = crate::PlanarCrane> = ExplicitRk<EulerScheme, M>;

impl<S: ExplicitScheme, M> ExplicitRk<S, M> {
    /// The integrator of `crane` (its parameters were validated by its constructor) with
    /// period `dt` (s) and `substeps` scheme steps per period.
    ///
    /// # Errors
    /// [`InvalidParameter`] (`dt`) unless `dt > 0` and finite, (`substeps`) unless
    /// `substeps ≥ 1`.
    pub fn new(crane: M, dt: f64, substeps: usize) -> Result<Self, InvalidParameter> {
        InvalidParameter::check(dt.is_finite() && dt > 0.0, "dt", "a finite value > 0", dt)?;
        InvalidParameter::check(
            substeps >= 1,
            "substeps",
            "an integer >= 1",
            substeps as f64,
        )?;
        Ok(Self {
            crane,
            dt,
            substeps,
            scheme: PhantomData,
        })
    }

    /// The crane.
    #[inline]
    pub fn crane(&self) -> &M {
        &self.crane
    }

    /// The period `Δt` (s).
    #[inline]
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The scheme steps per period.
    #[inline]
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The scheme's name (`"rk4"`, `"euler"`).
    #[inline]
    pub fn scheme_name(&self) -> &'static str {
        S::NAME
    }
}

/// The map from a discrete system's state to an output `y(x) ∈ R^NY` on which a cost can
/// be defined, with exact first and second derivatives.
pub trait OutputMap<const NX: usize, const NY: usize> {
    /// `y(x)`.
    fn output(&self, x: &SVector<f64, NX>) -> SVector<f64, NY>;

    /// `∂y/∂x` (`NY × NX`).
    fn output_jacobian(&self, x: &SVector<f64, NX>) -> SMatrix<f64, NY, NX>;

    /// The Hessian of the scalar `w · y(x)` (`NX × NX`).
    fn output_hessian_contracted(
        &self,
        x: &SVector<f64, NX>,
        w: &SVector<f64, NY>,
    ) -> SMatrix<f64, NX, NX>;
}

/// The spatial VI's state is the spatial crane's output already: the identity.
impl OutputMap<12, 12> for crate::SpatialCraneVI {
    #[inline]
    fn output(&self, x: &SVector<f64, 12>) -> SVector<f64, 12> {
        *x
    }

    #[inline]
    fn output_jacobian(&self, _x: &SVector<f64, 12>) -> SMatrix<f64, 12, 12> {
        SMatrix::identity()
    }

    #[inline]
    fn output_hessian_contracted(
        &self,
        _x: &SVector<f64, 12>,
        _w: &SVector<f64, 12>,
    ) -> SMatrix<f64, 12, 12> {
        SMatrix::zeros()
    }
}

/// The VI's state is the planar tracking output already: the identity.
impl OutputMap<8, 8> for crate::CraneVI {
    #[inline]
    fn output(&self, x: &SVector<f64, 8>) -> SVector<f64, 8> {
        *x
    }

    #[inline]
    fn output_jacobian(&self, _x: &SVector<f64, 8>) -> SMatrix<f64, 8, 8> {
        SMatrix::identity()
    }

    #[inline]
    fn output_hessian_contracted(
        &self,
        _x: &SVector<f64, 8>,
        _w: &SVector<f64, 8>,
    ) -> SMatrix<f64, 8, 8> {
        SMatrix::zeros()
    }
}

/// The Jacobian `(NY, NX)` at `x` of a map `f` written generic over dual numbers (an
/// output map), by forward-mode dual numbers: exact, on the stack.
pub(crate) fn dual_jacobian<const NX: usize, const NY: usize>(
    x: &SVector<f64, NX>,
    f: impl Fn([DualSVec64<NX>; NX]) -> [DualSVec64<NX>; NY],
) -> SMatrix<f64, NY, NX> {
    let y = f(std::array::from_fn(|i| {
        DualSVec64::from_re(x[i]).derivative(i)
    }));
    let mut jac = SMatrix::<f64, NY, NX>::zeros();
    for (i, yi) in y.into_iter().enumerate() {
        jac.set_row(i, &yi.eps.unwrap_generic(Const::<NX>, U1).transpose());
    }
    jac
}

/// The Hessian `(NX, NX)` of `w · f` at `x` for a map `f` written generic over dual numbers,
/// by second-order dual numbers: exact, on the stack.
pub(crate) fn dual_hessian_contracted<const NX: usize, const NY: usize>(
    x: &SVector<f64, NX>,
    w: &SVector<f64, NY>,
    f: impl Fn([Dual2SVec64<NX>; NX]) -> [Dual2SVec64<NX>; NY],
) -> SMatrix<f64, NX, NX> {
    let y = f(std::array::from_fn(|i| {
        Dual2SVec64::from_re(x[i]).derivative(i)
    }));
    let mut s = Dual2SVec64::<NX>::from_re(0.0);
    for (yi, wi) in y.into_iter().zip(w.iter()) {
        s += yi * *wi;
    }
    s.v2.unwrap_generic(Const::<NX>, Const::<NX>)
}
