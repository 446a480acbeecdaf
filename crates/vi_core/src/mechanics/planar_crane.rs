//! The planar crane of the paper: a point mass hanging from a massless robot on a string.
//!
//! Configurations `q = (xm, ym, xr, r)`: the mass position (dynamic), the robot's horizontal
//! position and the string length (kinematic). The robot runs at the fixed height `h0`
//! (`robot_height`).
//!
//! * Lagrangian `L = ½ m (ẋm² + ẏm²) − m g ym` (gravity potential `m g ym`).
//! * Damping `F = −c (ẋm, ẏm)` on the dynamic configurations only.
//! * Squared distance constraint `h = (xm − xr)² + (ym − h0)² − r²`.

use nalgebra::{SMatrix, SVector};

use super::{InvalidParameter, Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian};

/// The physical parameters of a crane, validated: shared by [`PlanarCrane`] and
/// [`super::SpatialCrane`], which read them through `Deref` (`crane.mass()`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CraneParameters {
    mass: f64,
    gravity: f64,
    damping: f64,
    robot_height: f64,
}

impl CraneParameters {
    /// The seed's crane: `mass = 0.1244`, `gravity = 9.81`, `damping = 0.05`,
    /// `robot_height = 1`.
    pub const SEED: CraneParameters = CraneParameters {
        mass: 0.1244,
        gravity: 9.81,
        damping: 0.05,
        robot_height: 1.0,
    };

    /// Parameters with the given values.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first offending parameter unless `mass > 0` and
    /// finite, `gravity` finite, `damping ≥ 0` and finite, and `robot_height` finite.
    pub fn new(
        mass: f64,
        gravity: f64,
        damping: f64,
        robot_height: f64,
    ) -> Result<Self, InvalidParameter> {
        InvalidParameter::check(
            mass.is_finite() && mass > 0.0,
            "mass",
            "a finite value > 0",
            mass,
        )?;
        InvalidParameter::check(gravity.is_finite(), "gravity", "a finite value", gravity)?;
        InvalidParameter::check(
            damping.is_finite() && damping >= 0.0,
            "damping",
            "a finite value >= 0",
            damping,
        )?;
        InvalidParameter::check(
            robot_height.is_finite(),
            "robot_height",
            "a finite value",
            robot_height,
        )?;
        Ok(Self {
            mass,
            gravity,
            damping,
            robot_height,
        })
    }

    /// The mass `m` (kg).
    #[inline]
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// The gravitational acceleration `g` (m/s², acting downwards: `−y` for the planar
    /// crane, `−z` for the spatial one).
    #[inline]
    pub fn gravity(&self) -> f64 {
        self.gravity
    }

    /// The viscous damping coefficient `c` on the mass (N s/m).
    #[inline]
    pub fn damping(&self) -> f64 {
        self.damping
    }

    /// The robot's height `h0` (m).
    #[inline]
    pub fn robot_height(&self) -> f64 {
        self.robot_height
    }
}

/// The planar crane (see the module documentation for the model). Its parameters are
/// read through `Deref` to [`CraneParameters`] (`crane.mass()`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarCrane(CraneParameters);

impl PlanarCrane {
    /// The seed's crane ([`CraneParameters::SEED`]).
    pub const SEED: PlanarCrane = PlanarCrane(CraneParameters::SEED);

    /// A crane with the given parameters.
    ///
    /// # Errors
    /// As [`CraneParameters::new`].
    pub fn new(
        mass: f64,
        gravity: f64,
        damping: f64,
        robot_height: f64,
    ) -> Result<Self, InvalidParameter> {
        CraneParameters::new(mass, gravity, damping, robot_height).map(Self)
    }
}

impl std::ops::Deref for PlanarCrane {
    type Target = CraneParameters;

    #[inline(always)]
    fn deref(&self) -> &CraneParameters {
        &self.0
    }
}

impl Default for PlanarCrane {
    fn default() -> Self {
        Self::SEED
    }
}

impl Mechanics<4, 2, 2, 1> for PlanarCrane {
    /// The mass matrix is `m I` and the damping linear.
    const CONSTANT_DYNAMIC_HESSIAN: bool = true;

    /// The robot is massless and the damping acts on the mass only: the robot's
    /// configurations enter through the string constraint alone.
    const KINEMATICS_ONLY_IN_CONSTRAINTS: bool = true;

    /// `L` is quadratic, the damping linear and the constraint quadratic.
    const ZERO_THIRD_DERIVATIVES: bool = true;

    const KINEMATIC_DOMAIN: &'static str = "a string length r > 0";

    /// A string of length `r ≤ 0` is no crane (the constraint only sees `r²`).
    #[inline(always)]
    fn kinematic_in_domain(&self, qk: &SVector<f64, 2>) -> bool {
        qk[1] > 0.0
    }

    #[inline(always)]
    fn lagrangian(&self, q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> f64 {
        0.5 * self.0.mass * (v[0] * v[0] + v[1] * v[1]) - self.0.mass * self.0.gravity * q[1]
    }

    #[inline(always)]
    fn lagrangian_gradient(&self, _q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> PhaseGradient<4> {
        PhaseGradient {
            q: SVector::<f64, 4>::new(0.0, -self.0.mass * self.0.gravity, 0.0, 0.0),
            v: SVector::<f64, 4>::new(self.0.mass * v[0], self.0.mass * v[1], 0.0, 0.0),
        }
    }

    #[inline(always)]
    fn lagrangian_hessian(&self, _q: &SVector<f64, 4>, _v: &SVector<f64, 4>) -> PhaseHessian<4> {
        let mut h = PhaseHessian::zeros();
        h.vv[(0, 0)] = self.0.mass;
        h.vv[(1, 1)] = self.0.mass;
        h
    }

    #[inline(always)]
    fn lagrangian_hessian_dynamic(
        &self,
        _q: &SVector<f64, 4>,
        _v: &SVector<f64, 4>,
    ) -> PhaseHessian<2> {
        PhaseHessian {
            qq: SMatrix::zeros(),
            qv: SMatrix::zeros(),
            vv: SMatrix::<f64, 2, 2>::new(self.0.mass, 0.0, 0.0, self.0.mass),
        }
    }

    #[inline(always)]
    fn lagrangian_third(
        &self,
        _q: &SVector<f64, 4>,
        _v: &SVector<f64, 4>,
        _cq: &SVector<f64, 4>,
        _cv: &SVector<f64, 4>,
    ) -> PhaseHessian<4> {
        PhaseHessian::zeros()
    }

    #[inline(always)]
    fn force(&self, _q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(-self.0.damping * v[0], -self.0.damping * v[1])
    }

    #[inline(always)]
    fn force_jacobian(&self, _q: &SVector<f64, 4>, _v: &SVector<f64, 4>) -> PhaseJacobian<2, 4> {
        let mut dv = SMatrix::<f64, 2, 4>::zeros();
        dv[(0, 0)] = -self.0.damping;
        dv[(1, 1)] = -self.0.damping;
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: dv,
        }
    }

    #[inline(always)]
    fn force_jacobian_dynamic(
        &self,
        _q: &SVector<f64, 4>,
        _v: &SVector<f64, 4>,
    ) -> PhaseJacobian<2, 2> {
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::<f64, 2, 2>::new(-self.0.damping, 0.0, 0.0, -self.0.damping),
        }
    }

    #[inline(always)]
    fn force_hessian(
        &self,
        _q: &SVector<f64, 4>,
        _v: &SVector<f64, 4>,
        _w: &SVector<f64, 2>,
    ) -> PhaseHessian<4> {
        PhaseHessian::zeros()
    }

    #[inline(always)]
    fn constraint(&self, q: &SVector<f64, 4>) -> SVector<f64, 1> {
        let dx = q[0] - q[2];
        let dy = q[1] - self.0.robot_height;
        SVector::<f64, 1>::new(dx * dx + dy * dy - q[3] * q[3])
    }

    #[inline(always)]
    fn constraint_jacobian(&self, q: &SVector<f64, 4>) -> SMatrix<f64, 1, 4> {
        let dx = q[0] - q[2];
        let dy = q[1] - self.0.robot_height;
        SMatrix::<f64, 1, 4>::new(2.0 * dx, 2.0 * dy, -2.0 * dx, -2.0 * q[3])
    }

    #[inline(always)]
    fn constraint_hessian(
        &self,
        _q: &SVector<f64, 4>,
        lambda: &SVector<f64, 1>,
    ) -> SMatrix<f64, 4, 4> {
        let l2 = 2.0 * lambda[0];
        #[rustfmt::skip]
        let h = SMatrix::<f64, 4, 4>::new(
             l2, 0.0, -l2, 0.0,
            0.0,  l2, 0.0, 0.0,
            -l2, 0.0,  l2, 0.0,
            0.0, 0.0, 0.0, -l2,
        );
        h
    }

    #[inline(always)]
    fn constraint_hessian_mul<const K: usize>(
        &self,
        _q: &SVector<f64, 4>,
        lambda: &SVector<f64, 1>,
        x: &SMatrix<f64, 4, K>,
    ) -> SMatrix<f64, 4, K> {
        let l2 = 2.0 * lambda[0];
        let mut out = SMatrix::<f64, 4, K>::zeros();
        for j in 0..K {
            let d = l2 * (x[(0, j)] - x[(2, j)]);
            out[(0, j)] = d;
            out[(1, j)] = l2 * x[(1, j)];
            out[(2, j)] = -d;
            out[(3, j)] = -l2 * x[(3, j)];
        }
        out
    }

    #[inline(always)]
    fn constraint_hessian_dir(
        &self,
        _q: &SVector<f64, 4>,
        w: &SVector<f64, 4>,
    ) -> SMatrix<f64, 1, 4> {
        let d = 2.0 * (w[0] - w[2]);
        SMatrix::<f64, 1, 4>::new(d, 2.0 * w[1], -d, -2.0 * w[3])
    }

    #[inline(always)]
    fn constraint_third(
        &self,
        _q: &SVector<f64, 4>,
        _lambda: &SVector<f64, 1>,
        _w: &SVector<f64, 4>,
    ) -> SMatrix<f64, 4, 4> {
        SMatrix::zeros()
    }
}
