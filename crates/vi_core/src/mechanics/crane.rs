//! The cranes: a point mass hanging on a string from a massless robot, in the plane
//! ([`PlanarCrane`], the paper's) and in space ([`SpatialCrane`]). One model of dimension
//! `D` (2 or 3), written once (the private macro `string_crane!`):
//!
//! * configurations `q = (mass position (D, dynamic, the last one vertical: up),
//!   robot position (D − 1, kinematic, in the horizontal plane at the fixed height h0 =
//!   robot_height), r (kinematic, the string length))`: planar `(xm, ym, xr, r)`, spatial
//!   `(xm, ym, zm, xr, yr, r)`;
//! * Lagrangian `L = ½ m |ṗ|² − m g p_vertical` (`p` the mass position);
//! * damping `F = −c ṗ` on the dynamic configurations only;
//! * squared distance constraint `h = |p_horizontal − robot|² + (p_vertical − h0)² − r²`.
//!
//! Restricted to the vertical plane `ym = yr = 0` the spatial crane is the planar one with
//! `(xm, zm)` in the roles of the planar `(xm, ym)`.

use nalgebra::{SMatrix, SVector};

use super::{InvalidParameter, Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian};

/// The physical parameters of a crane, validated: shared by [`PlanarCrane`] and
/// [`SpatialCrane`], which read them through `Deref` (`crane.mass()`).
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

/// The crane of dimension `$d` with `$nq = 2 $d` configurations: the type, its
/// constructors and its [`Mechanics`]. (A macro, not a type generic over `D`: stable Rust
/// cannot write the trait's `NQ = 2 D` from `D`.) Index map: mass coordinates `0..D`
/// (vertical `D − 1`), the robot's horizontal coordinate `D + i` pairs with the mass's
/// `i < D − 1`, the string length is `2 D − 1`.
macro_rules! string_crane {
    ($(#[$doc:meta])* $name:ident, dimension = $d:literal, configurations = $nq:literal) => {
        const _: () = assert!($nq == 2 * $d, "a crane has 2 D configurations");

        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name(CraneParameters);

        impl $name {
            /// The seed's parameters ([`CraneParameters::SEED`]).
            pub const SEED: $name = $name(CraneParameters::SEED);

            /// The mass's vertical coordinate.
            const VERTICAL: usize = $d - 1;
            /// The string length.
            const LENGTH: usize = $nq - 1;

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

        impl std::ops::Deref for $name {
            type Target = CraneParameters;

            #[inline(always)]
            fn deref(&self) -> &CraneParameters {
                &self.0
            }
        }

        impl Default for $name {
            fn default() -> Self {
                Self::SEED
            }
        }

        impl Mechanics<$nq, $d, $d, 1> for $name {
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
            fn kinematic_in_domain(&self, qk: &SVector<f64, $d>) -> bool {
                qk[$d - 1] > 0.0
            }

            #[inline(always)]
            fn lagrangian(&self, q: &SVector<f64, $nq>, v: &SVector<f64, $nq>) -> f64 {
                let mut speed2 = 0.0;
                for i in 0..$d {
                    speed2 += v[i] * v[i];
                }
                0.5 * self.mass() * speed2 - self.mass() * self.gravity() * q[Self::VERTICAL]
            }

            #[inline(always)]
            fn lagrangian_gradient(
                &self,
                _q: &SVector<f64, $nq>,
                v: &SVector<f64, $nq>,
            ) -> PhaseGradient<$nq> {
                let mut q = SVector::<f64, $nq>::zeros();
                q[Self::VERTICAL] = -self.mass() * self.gravity();
                let v = SVector::<f64, $nq>::from_fn(|i, _| {
                    if i < $d {
                        self.mass() * v[i]
                    } else {
                        0.0
                    }
                });
                PhaseGradient { q, v }
            }

            #[inline(always)]
            fn lagrangian_hessian(
                &self,
                _q: &SVector<f64, $nq>,
                _v: &SVector<f64, $nq>,
            ) -> PhaseHessian<$nq> {
                let mut h = PhaseHessian::zeros();
                for i in 0..$d {
                    h.vv[(i, i)] = self.mass();
                }
                h
            }

            #[inline(always)]
            fn lagrangian_hessian_dynamic(
                &self,
                _q: &SVector<f64, $nq>,
                _v: &SVector<f64, $nq>,
            ) -> PhaseHessian<$d> {
                PhaseHessian {
                    qq: SMatrix::zeros(),
                    qv: SMatrix::zeros(),
                    vv: SMatrix::<f64, $d, $d>::from_diagonal_element(self.mass()),
                }
            }

            #[inline(always)]
            fn lagrangian_third(
                &self,
                _q: &SVector<f64, $nq>,
                _v: &SVector<f64, $nq>,
                _cq: &SVector<f64, $nq>,
                _cv: &SVector<f64, $nq>,
            ) -> PhaseHessian<$nq> {
                PhaseHessian::zeros()
            }

            #[inline(always)]
            fn force(&self, _q: &SVector<f64, $nq>, v: &SVector<f64, $nq>) -> SVector<f64, $d> {
                SVector::<f64, $d>::from_fn(|i, _| -self.damping() * v[i])
            }

            #[inline(always)]
            fn force_jacobian(
                &self,
                _q: &SVector<f64, $nq>,
                _v: &SVector<f64, $nq>,
            ) -> PhaseJacobian<$d, $nq> {
                let mut dv = SMatrix::<f64, $d, $nq>::zeros();
                for i in 0..$d {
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
                _q: &SVector<f64, $nq>,
                _v: &SVector<f64, $nq>,
            ) -> PhaseJacobian<$d, $d> {
                PhaseJacobian {
                    q: SMatrix::zeros(),
                    v: SMatrix::<f64, $d, $d>::from_diagonal_element(-self.damping()),
                }
            }

            #[inline(always)]
            fn force_hessian(
                &self,
                _q: &SVector<f64, $nq>,
                _v: &SVector<f64, $nq>,
                _w: &SVector<f64, $d>,
            ) -> PhaseHessian<$nq> {
                PhaseHessian::zeros()
            }

            #[inline(always)]
            fn constraint(&self, q: &SVector<f64, $nq>) -> SVector<f64, 1> {
                let mut h = 0.0;
                for i in 0..$d - 1 {
                    let d = q[i] - q[$d + i];
                    h += d * d;
                }
                let dv = q[Self::VERTICAL] - self.robot_height();
                let r = q[Self::LENGTH];
                SVector::<f64, 1>::new(h + dv * dv - r * r)
            }

            #[inline(always)]
            fn constraint_jacobian(&self, q: &SVector<f64, $nq>) -> SMatrix<f64, 1, $nq> {
                let mut j = SMatrix::<f64, 1, $nq>::zeros();
                for i in 0..$d - 1 {
                    let d = q[i] - q[$d + i];
                    j[i] = 2.0 * d;
                    j[$d + i] = -2.0 * d;
                }
                j[Self::VERTICAL] = 2.0 * (q[Self::VERTICAL] - self.robot_height());
                j[Self::LENGTH] = -2.0 * q[Self::LENGTH];
                j
            }

            // ∂²h: [[1, −1], [−1, 1]] on each (mass, robot) horizontal pair, 1 on the
            // vertical, −1 on the length.
            #[inline(always)]
            fn constraint_hessian(
                &self,
                _q: &SVector<f64, $nq>,
                lambda: &SVector<f64, 1>,
            ) -> SMatrix<f64, $nq, $nq> {
                let l2 = 2.0 * lambda[0];
                let mut h = SMatrix::<f64, $nq, $nq>::zeros();
                for i in 0..$d - 1 {
                    h[(i, i)] = l2;
                    h[($d + i, $d + i)] = l2;
                    h[(i, $d + i)] = -l2;
                    h[($d + i, i)] = -l2;
                }
                h[(Self::VERTICAL, Self::VERTICAL)] = l2;
                h[(Self::LENGTH, Self::LENGTH)] = -l2;
                h
            }

            #[inline(always)]
            fn constraint_hessian_mul<const K: usize>(
                &self,
                _q: &SVector<f64, $nq>,
                lambda: &SVector<f64, 1>,
                x: &SMatrix<f64, $nq, K>,
            ) -> SMatrix<f64, $nq, K> {
                let l2 = 2.0 * lambda[0];
                let mut out = SMatrix::<f64, $nq, K>::zeros();
                for j in 0..K {
                    for i in 0..$d - 1 {
                        let d = l2 * (x[(i, j)] - x[($d + i, j)]);
                        out[(i, j)] = d;
                        out[($d + i, j)] = -d;
                    }
                    out[(Self::VERTICAL, j)] = l2 * x[(Self::VERTICAL, j)];
                    out[(Self::LENGTH, j)] = -l2 * x[(Self::LENGTH, j)];
                }
                out
            }

            #[inline(always)]
            fn constraint_hessian_dir(
                &self,
                _q: &SVector<f64, $nq>,
                w: &SVector<f64, $nq>,
            ) -> SMatrix<f64, 1, $nq> {
                let mut out = SMatrix::<f64, 1, $nq>::zeros();
                for i in 0..$d - 1 {
                    let d = 2.0 * (w[i] - w[$d + i]);
                    out[i] = d;
                    out[$d + i] = -d;
                }
                out[Self::VERTICAL] = 2.0 * w[Self::VERTICAL];
                out[Self::LENGTH] = -2.0 * w[Self::LENGTH];
                out
            }

            #[inline(always)]
            fn constraint_third(
                &self,
                _q: &SVector<f64, $nq>,
                _lambda: &SVector<f64, 1>,
                _w: &SVector<f64, $nq>,
            ) -> SMatrix<f64, $nq, $nq> {
                SMatrix::zeros()
            }
        }
    };
}

string_crane!(
    /// The planar crane of the paper: `q = (xm, ym, xr, r)`, the robot on a horizontal
    /// line at height `h0`; `L = ½ m (ẋm² + ẏm²) − m g ym`, `F = −c (ẋm, ẏm)`,
    /// `h = (xm − xr)² + (ym − h0)² − r²` (the module documentation has the family). Its
    /// parameters are read through `Deref` to [`CraneParameters`] (`crane.mass()`).
    PlanarCrane,
    dimension = 2,
    configurations = 4
);

string_crane!(
    /// The spatial (3-D) crane: `q = (xm, ym, zm, xr, yr, r)`, `z` up, the robot in the
    /// horizontal plane at height `h0`; `L = ½ m (ẋm² + ẏm² + żm²) − m g zm`,
    /// `F = −c (ẋm, ẏm, żm)`, `h = (xm − xr)² + (ym − yr)² + (zm − h0)² − r²`. Its parameters
    /// are read through `Deref` to [`CraneParameters`], as for the planar crane.
    SpatialCrane,
    dimension = 3,
    configurations = 6
);
