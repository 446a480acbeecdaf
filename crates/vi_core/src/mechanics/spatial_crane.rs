//! The spatial (3-D) crane: a point mass hanging on a string from a massless robot that
//! moves in a horizontal plane.
//!
//! Configurations `q = (xm, ym, zm, xr, yr, r)`: the mass position (dynamic, `z` up), the
//! robot's position in its plane at the fixed height `h0` (`robot_height`) and the string
//! length (kinematic).
//!
//! * Lagrangian `L = ½ m (ẋm² + ẏm² + żm²) − m g zm`.
//! * Damping `F = −c (ẋm, ẏm, żm)` on the dynamic configurations only.
//! * Squared distance constraint `h = (xm − xr)² + (ym − yr)² + (zm − h0)² − r²`.
//!
//! Restricted to the vertical plane `ym = yr = 0` it is [`super::PlanarCrane`] with
//! `(xm, zm)` in the roles of the planar `(xm, ym)`.

use nalgebra::{SMatrix, SVector};

use super::{
    CraneParameters, InvalidParameter, Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian,
};

/// The spatial crane (see the module documentation for the model). Its parameters are
/// read through `Deref` to [`CraneParameters`] (`crane.mass()`), as for the planar crane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialCrane(CraneParameters);

impl SpatialCrane {
    /// The seed's parameters, as for the planar crane ([`CraneParameters::SEED`]).
    pub const SEED: SpatialCrane = SpatialCrane(CraneParameters::SEED);

    /// A crane with the given parameters.
    ///
    /// # Errors
    /// As [`CraneParameters::new`] (the same rules as [`super::PlanarCrane::new`]).
    pub fn new(
        mass: f64,
        gravity: f64,
        damping: f64,
        robot_height: f64,
    ) -> Result<Self, InvalidParameter> {
        CraneParameters::new(mass, gravity, damping, robot_height).map(Self)
    }
}

impl std::ops::Deref for SpatialCrane {
    type Target = CraneParameters;

    #[inline(always)]
    fn deref(&self) -> &CraneParameters {
        &self.0
    }
}

impl Default for SpatialCrane {
    fn default() -> Self {
        Self::SEED
    }
}

impl Mechanics<6, 3, 3, 1> for SpatialCrane {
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
    fn kinematic_in_domain(&self, qk: &SVector<f64, 3>) -> bool {
        qk[2] > 0.0
    }

    #[inline(always)]
    fn lagrangian(&self, q: &SVector<f64, 6>, v: &SVector<f64, 6>) -> f64 {
        0.5 * self.mass() * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            - self.mass() * self.gravity() * q[2]
    }

    #[inline(always)]
    fn lagrangian_gradient(&self, _q: &SVector<f64, 6>, v: &SVector<f64, 6>) -> PhaseGradient<6> {
        let m = self.mass();
        PhaseGradient {
            q: SVector::<f64, 6>::new(0.0, 0.0, -m * self.gravity(), 0.0, 0.0, 0.0),
            v: SVector::<f64, 6>::new(m * v[0], m * v[1], m * v[2], 0.0, 0.0, 0.0),
        }
    }

    #[inline(always)]
    fn lagrangian_hessian(&self, _q: &SVector<f64, 6>, _v: &SVector<f64, 6>) -> PhaseHessian<6> {
        let mut h = PhaseHessian::zeros();
        for i in 0..3 {
            h.vv[(i, i)] = self.mass();
        }
        h
    }

    #[inline(always)]
    fn lagrangian_hessian_dynamic(
        &self,
        _q: &SVector<f64, 6>,
        _v: &SVector<f64, 6>,
    ) -> PhaseHessian<3> {
        PhaseHessian {
            qq: SMatrix::zeros(),
            qv: SMatrix::zeros(),
            vv: SMatrix::<f64, 3, 3>::from_diagonal_element(self.mass()),
        }
    }

    #[inline(always)]
    fn lagrangian_third(
        &self,
        _q: &SVector<f64, 6>,
        _v: &SVector<f64, 6>,
        _cq: &SVector<f64, 6>,
        _cv: &SVector<f64, 6>,
    ) -> PhaseHessian<6> {
        PhaseHessian::zeros()
    }

    #[inline(always)]
    fn force(&self, _q: &SVector<f64, 6>, v: &SVector<f64, 6>) -> SVector<f64, 3> {
        let c = self.damping();
        SVector::<f64, 3>::new(-c * v[0], -c * v[1], -c * v[2])
    }

    #[inline(always)]
    fn force_jacobian(&self, _q: &SVector<f64, 6>, _v: &SVector<f64, 6>) -> PhaseJacobian<3, 6> {
        let mut dv = SMatrix::<f64, 3, 6>::zeros();
        for i in 0..3 {
            dv[(i, i)] = -self.damping();
        }
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: dv,
        }
    }

    #[inline(always)]
    fn force_jacobian_dynamic(
        &self,
        _q: &SVector<f64, 6>,
        _v: &SVector<f64, 6>,
    ) -> PhaseJacobian<3, 3> {
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::<f64, 3, 3>::from_diagonal_element(-self.damping()),
        }
    }

    #[inline(always)]
    fn force_hessian(
        &self,
        _q: &SVector<f64, 6>,
        _v: &SVector<f64, 6>,
        _w: &SVector<f64, 3>,
    ) -> PhaseHessian<6> {
        PhaseHessian::zeros()
    }

    #[inline(always)]
    fn constraint(&self, q: &SVector<f64, 6>) -> SVector<f64, 1> {
        let dx = q[0] - q[3];
        let dy = q[1] - q[4];
        let dz = q[2] - self.robot_height();
        SVector::<f64, 1>::new(dx * dx + dy * dy + dz * dz - q[5] * q[5])
    }

    #[inline(always)]
    fn constraint_jacobian(&self, q: &SVector<f64, 6>) -> SMatrix<f64, 1, 6> {
        let dx = q[0] - q[3];
        let dy = q[1] - q[4];
        let dz = q[2] - self.robot_height();
        SMatrix::<f64, 1, 6>::new(
            2.0 * dx,
            2.0 * dy,
            2.0 * dz,
            -2.0 * dx,
            -2.0 * dy,
            -2.0 * q[5],
        )
    }

    #[inline(always)]
    fn constraint_hessian(
        &self,
        _q: &SVector<f64, 6>,
        lambda: &SVector<f64, 1>,
    ) -> SMatrix<f64, 6, 6> {
        let l2 = 2.0 * lambda[0];
        let mut h = SMatrix::<f64, 6, 6>::zeros();
        // (xm, xr) and (ym, yr) pairs: [[1, −1], [−1, 1]]; zm: 1; r: −1.
        for i in 0..2 {
            h[(i, i)] = l2;
            h[(i + 3, i + 3)] = l2;
            h[(i, i + 3)] = -l2;
            h[(i + 3, i)] = -l2;
        }
        h[(2, 2)] = l2;
        h[(5, 5)] = -l2;
        h
    }

    #[inline(always)]
    fn constraint_hessian_mul<const K: usize>(
        &self,
        _q: &SVector<f64, 6>,
        lambda: &SVector<f64, 1>,
        x: &SMatrix<f64, 6, K>,
    ) -> SMatrix<f64, 6, K> {
        let l2 = 2.0 * lambda[0];
        let mut out = SMatrix::<f64, 6, K>::zeros();
        for j in 0..K {
            // (xm, xr) and (ym, yr) pairs: [[1, −1], [−1, 1]]; zm: 1; r: −1.
            let dx = l2 * (x[(0, j)] - x[(3, j)]);
            let dy = l2 * (x[(1, j)] - x[(4, j)]);
            out[(0, j)] = dx;
            out[(1, j)] = dy;
            out[(2, j)] = l2 * x[(2, j)];
            out[(3, j)] = -dx;
            out[(4, j)] = -dy;
            out[(5, j)] = -l2 * x[(5, j)];
        }
        out
    }

    #[inline(always)]
    fn constraint_hessian_dir(
        &self,
        _q: &SVector<f64, 6>,
        w: &SVector<f64, 6>,
    ) -> SMatrix<f64, 1, 6> {
        let dx = 2.0 * (w[0] - w[3]);
        let dy = 2.0 * (w[1] - w[4]);
        SMatrix::<f64, 1, 6>::new(dx, dy, 2.0 * w[2], -dx, -dy, -2.0 * w[5])
    }

    #[inline(always)]
    fn constraint_third(
        &self,
        _q: &SVector<f64, 6>,
        _lambda: &SVector<f64, 1>,
        _w: &SVector<f64, 6>,
    ) -> SMatrix<f64, 6, 6> {
        SMatrix::zeros()
    }
}
