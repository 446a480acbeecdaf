//! The quadratic tracking cost of MODEL_SPEC §4:
//!
//! `J(X, U) = Σ_{k<N} ½(x_k − x̄_k)ᵀQ(x_k − x̄_k) + ½(u_k − ū_k)ᵀR(u_k − ū_k)
//! + ½(x_N − x̄_N)ᵀQ_f(x_N − x̄_N)`,
//!
//! with per-stage references `x̄_0..x̄_N` and `ū_0..ū_{N−1}`. Derivatives:
//! `l_x = Q(x − x̄_k)`, `l_u = R(u − ū_k)`, `l_xx = Q`, `l_uu = R`, `l_xu = 0`,
//! `m_x = Q_f(x_N − x̄_N)`, `m_xx = Q_f`.
//!
//! The optimizer sees a cost through [`Objective`]: [`TrackingCost`] on the system's state,
//! or [`OutputCost`], the same tracking cost on a nonlinear output `y(x)` of the state (for
//! an integrator whose state is not the tracking output, such as the explicit integrators
//! in minimal coordinates), with its exact gradient and Hessian.

mod output;

use nalgebra::allocator::Allocator;
use nalgebra::{Cholesky, DefaultAllocator, Dim, OMatrix, SMatrix, SVector};

use crate::error::InputError;

pub use output::{IdentityOutput, OutputCost, OutputMap};

/// Which Hessian of the cost a quadratic model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CostHessian {
    /// The exact Hessian (Newton's model).
    Exact,
    /// The Gauss–Newton approximation: for a cost on an output `y(x)`, `Cᵀ Q C` without the
    /// curvature of `y` (positive semidefinite; the quasi-Newton model). Equal to the exact
    /// one for a cost on the state.
    GaussNewton,
}

/// The stage Hessian blocks `(l_xx, l_xu, l_uu)` of an [`Objective`].
pub type StageHessian<const NX: usize, const NU: usize> = (
    SMatrix<f64, NX, NX>,
    SMatrix<f64, NX, NU>,
    SMatrix<f64, NU, NU>,
);

/// A stage-wise cost `J(X, U) = Σ_{k<N} l_k(x_k, u_k) + m(x_N)` with references, as the
/// optimizer ([`crate::pronto::Pronto`]) sees it: values, gradients and Hessians per stage.
/// Implementations must not allocate in any method but [`Objective::set_reference`]'s
/// error path.
pub trait Objective<const NX: usize, const NU: usize>: Sync {
    /// A reference row of the state term (the state for [`TrackingCost`], the output for
    /// [`OutputCost`]).
    type Row: Copy + Send + Sync;

    /// Horizon `N`.
    fn horizon(&self) -> usize;

    /// Copies new references (`N + 1` rows, `N` inputs). No allocation.
    ///
    /// # Errors
    /// [`InputError::Dimension`] on wrong lengths, [`InputError::NonFinite`] on NaN/inf.
    fn set_reference(
        &mut self,
        x_ref: &[Self::Row],
        u_ref: &[SVector<f64, NU>],
    ) -> Result<(), InputError>;

    /// Stage cost `l_k(x, u)`.
    fn stage(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64;

    /// Terminal cost `m(x_N)`.
    fn terminal(&self, x: &SVector<f64, NX>) -> f64;

    /// Stage gradients `(l_x, l_u)`.
    fn stage_gradient(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SVector<f64, NU>);

    /// Terminal gradient `m_x`.
    fn terminal_gradient(&self, x: &SVector<f64, NX>) -> SVector<f64, NX>;

    /// Stage Hessians `(l_xx, l_xu, l_uu)` of the requested `model`.
    fn stage_hessian(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        model: CostHessian,
    ) -> StageHessian<NX, NU>;

    /// Terminal Hessian `m_xx` of the requested `model`.
    fn terminal_hessian(&self, x: &SVector<f64, NX>, model: CostHessian) -> SMatrix<f64, NX, NX>;

    /// `J(X, U)` for `N + 1` states and `N` inputs.
    ///
    /// # Panics
    /// When the lengths do not match the horizon.
    fn value(&self, xs: &[SVector<f64, NX>], us: &[SVector<f64, NU>]) -> f64 {
        let n = self.horizon();
        assert!(
            xs.len() == n + 1 && us.len() == n,
            "Objective::value: lengths"
        );
        let mut j = self.terminal(&xs[n]);
        for k in 0..n {
            j += self.stage(k, &xs[k], &us[k]);
        }
        j
    }

    /// Directional derivative `DJ(X, U)·(dX, dU) = Σ_k [l_xᵀdX_k + l_uᵀdU_k] + m_xᵀdX_N`.
    ///
    /// # Panics
    /// When the lengths do not match the horizon.
    fn directional_derivative(
        &self,
        xs: &[SVector<f64, NX>],
        us: &[SVector<f64, NU>],
        dx: &[SVector<f64, NX>],
        du: &[SVector<f64, NU>],
    ) -> f64 {
        let n = self.horizon();
        assert!(
            xs.len() == n + 1 && us.len() == n && dx.len() == n + 1 && du.len() == n,
            "Objective::directional_derivative: lengths"
        );
        let mut d = self.terminal_gradient(&xs[n]).dot(&dx[n]);
        for k in 0..n {
            let (lx, lu) = self.stage_gradient(k, &xs[k], &us[k]);
            d += lx.dot(&dx[k]) + lu.dot(&du[k]);
        }
        d
    }
}

/// Relative tolerance of the symmetry check on the weights.
pub const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// What a weight matrix must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Definiteness {
    /// Positive semidefinite (to round-off): state weights.
    Semidefinite,
    /// Positive definite: input weights.
    Definite,
}

/// Why a matrix is not a weight of the required [`Definiteness`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WeightDefect {
    /// An entry is NaN or infinite.
    NonFinite,
    /// Not symmetric to [`SYMMETRY_TOLERANCE`] relative: the largest `|M - Mᵀ|`.
    Asymmetric(f64),
    /// Symmetric, but not positive (semi)definite.
    NotDefinite,
}

/// The one check of a weight matrix, for any size: the core's fixed-size weights and the
/// bindings' user arrays (`DMatrix`) both come here. `None` if `m` is finite, symmetric to
/// [`SYMMETRY_TOLERANCE`] relative to its largest entry, and `½(M + Mᵀ) + s·I` has a
/// Cholesky factor with a positive diagonal, where `s = 1e-12·max|M|` for
/// [`Definiteness::Semidefinite`] (round-off may leave a PSD matrix's zero eigenvalue
/// slightly negative) and `s = 0` for [`Definiteness::Definite`].
pub fn weight_defect<D: Dim>(m: &OMatrix<f64, D, D>, kind: Definiteness) -> Option<WeightDefect>
where
    DefaultAllocator: Allocator<D, D>,
{
    if !m.iter().all(|v| v.is_finite()) {
        return Some(WeightDefect::NonFinite);
    }
    let asym = (m - m.transpose()).amax();
    if asym > SYMMETRY_TOLERANCE * m.amax() {
        return Some(WeightDefect::Asymmetric(asym));
    }
    let shift = match kind {
        Definiteness::Semidefinite => 1e-12 * m.amax().max(f64::MIN_POSITIVE),
        Definiteness::Definite => 0.0,
    };
    let (rows, cols) = m.shape_generic();
    let ms = (m + m.transpose()) * 0.5 + OMatrix::<f64, D, D>::identity_generic(rows, cols) * shift;
    let n = m.nrows();
    let ok = Cholesky::new(ms).is_some_and(|c| (0..n).all(|i| c.l_dirty()[(i, i)] > 0.0));
    (!ok).then_some(WeightDefect::NotDefinite)
}

/// [`weight_defect`] as the core's [`InputError`] naming `name`.
fn check_weight<const N: usize>(
    name: &'static str,
    m: &SMatrix<f64, N, N>,
    kind: Definiteness,
) -> Result<(), InputError> {
    let (expected, got) = match kind {
        Definiteness::Semidefinite => (
            "a positive semidefinite matrix",
            "a matrix with a negative eigenvalue",
        ),
        Definiteness::Definite => (
            "a positive definite matrix",
            "a matrix that is not positive definite",
        ),
    };
    match weight_defect(m, kind) {
        None => Ok(()),
        Some(WeightDefect::NonFinite) => Err(InputError::NonFinite(name)),
        Some(WeightDefect::Asymmetric(asym)) => Err(InputError::Invalid {
            name,
            expected: "a symmetric matrix (to 1e-12 relative)",
            got: format!("max |M - M'| = {asym:e}"),
        }),
        Some(WeightDefect::NotDefinite) => Err(InputError::Invalid {
            name,
            expected,
            got: got.into(),
        }),
    }
}

/// Checks that `m` is symmetric positive semidefinite (to round-off).
pub(crate) fn check_psd<const N: usize>(
    name: &'static str,
    m: &SMatrix<f64, N, N>,
) -> Result<(), InputError> {
    check_weight(name, m, Definiteness::Semidefinite)
}

/// Checks that `m` is symmetric positive definite.
pub(crate) fn check_pd<const N: usize>(
    name: &'static str,
    m: &SMatrix<f64, N, N>,
) -> Result<(), InputError> {
    check_weight(name, m, Definiteness::Definite)
}

pub(crate) fn check_len(name: &'static str, expected: usize, got: usize) -> Result<(), InputError> {
    if expected == got {
        Ok(())
    } else {
        Err(InputError::Dimension {
            name,
            expected,
            got,
        })
    }
}

pub(crate) fn check_finite<const R: usize>(
    name: &'static str,
    v: &[SVector<f64, R>],
) -> Result<(), InputError> {
    if v.iter().all(|x| x.iter().all(|e| e.is_finite())) {
        Ok(())
    } else {
        Err(InputError::NonFinite(name))
    }
}

/// The largest horizon `N` (stages) of a [`TrackingCost`] and so of an optimizer or a
/// receding-horizon controller: about 2 GB of optimizer workspace for the crane.
pub const MAX_HORIZON: usize = 1_000_000;

/// `n` copies of `value`, or [`InputError::OutOfMemory`] naming `name` when the storage
/// cannot be allocated (instead of aborting the process).
pub fn try_vec<T: Clone>(name: &'static str, n: usize, value: T) -> Result<Vec<T>, InputError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| InputError::OutOfMemory {
            name,
            bytes: n.saturating_mul(std::mem::size_of::<T>()),
        })?;
    v.resize(n, value);
    Ok(v)
}

/// Quadratic tracking cost over a horizon of `N` stages. The reference storage is allocated
/// once by [`TrackingCost::new`]; [`TrackingCost::set_reference`] copies into it.
#[derive(Debug, Clone)]
pub struct TrackingCost<const NX: usize, const NU: usize> {
    q: SMatrix<f64, NX, NX>,
    r: SMatrix<f64, NU, NU>,
    qf: SMatrix<f64, NX, NX>,
    x_ref: Vec<SVector<f64, NX>>,
    u_ref: Vec<SVector<f64, NU>>,
}

impl<const NX: usize, const NU: usize> TrackingCost<NX, NU> {
    /// A cost for horizon `n` with weights `Q`, `R`, `Q_f` and zero references.
    ///
    /// # Errors
    /// [`InputError`] unless `Q`, `Q_f` are symmetric positive semidefinite, `R` is
    /// symmetric positive definite (symmetry to 1e-12 relative), all finite, and
    /// `1 ≤ n ≤` [`MAX_HORIZON`]; [`InputError::OutOfMemory`] when the references cannot be
    /// allocated.
    pub fn new(
        q: SMatrix<f64, NX, NX>,
        r: SMatrix<f64, NU, NU>,
        qf: SMatrix<f64, NX, NX>,
        n: usize,
    ) -> Result<Self, InputError> {
        check_psd("Q", &q)?;
        check_pd("R", &r)?;
        check_psd("Qf", &qf)?;
        if n == 0 {
            return Err(InputError::Invalid {
                name: "horizon",
                expected: "at least 1 stage",
                got: "0".into(),
            });
        }
        if n > MAX_HORIZON {
            return Err(InputError::TooLarge {
                name: "horizon",
                limit: MAX_HORIZON,
                got: n,
            });
        }
        Ok(Self {
            q,
            r,
            qf,
            x_ref: try_vec("horizon", n + 1, SVector::zeros())?,
            u_ref: try_vec("horizon", n, SVector::zeros())?,
        })
    }

    /// Copies new references (`x_ref`: `N + 1` states, `u_ref`: `N` inputs). No allocation.
    ///
    /// # Errors
    /// [`InputError::Dimension`] on wrong lengths, [`InputError::NonFinite`] on NaN/inf.
    pub fn set_reference(
        &mut self,
        x_ref: &[SVector<f64, NX>],
        u_ref: &[SVector<f64, NU>],
    ) -> Result<(), InputError> {
        check_len("X_ref", self.x_ref.len(), x_ref.len())?;
        check_len("U_ref", self.u_ref.len(), u_ref.len())?;
        check_finite("X_ref", x_ref)?;
        check_finite("U_ref", u_ref)?;
        self.x_ref.copy_from_slice(x_ref);
        self.u_ref.copy_from_slice(u_ref);
        Ok(())
    }

    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.u_ref.len()
    }
    /// Stage state weight `Q` (= `l_xx`).
    pub fn q(&self) -> &SMatrix<f64, NX, NX> {
        &self.q
    }
    /// Stage input weight `R` (= `l_uu`).
    pub fn r(&self) -> &SMatrix<f64, NU, NU> {
        &self.r
    }
    /// Terminal weight `Q_f` (= `m_xx`).
    pub fn qf(&self) -> &SMatrix<f64, NX, NX> {
        &self.qf
    }
    /// State references `x̄_0..x̄_N`.
    pub fn x_ref(&self) -> &[SVector<f64, NX>] {
        &self.x_ref
    }
    /// Input references `ū_0..ū_{N−1}`.
    pub fn u_ref(&self) -> &[SVector<f64, NU>] {
        &self.u_ref
    }

    /// The state error `x − x̄_k` at stage `k` (`k = N`: the terminal one).
    #[inline(always)]
    pub(crate) fn state_error(&self, k: usize, x: &SVector<f64, NX>) -> SVector<f64, NX> {
        x - self.x_ref[k]
    }

    /// The input error `u − ū_k` at stage `k`.
    #[inline(always)]
    fn input_error(&self, k: usize, u: &SVector<f64, NU>) -> SVector<f64, NU> {
        u - self.u_ref[k]
    }

    /// Stage cost `l(x, u, k)`.
    #[inline(always)]
    pub fn stage(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        let ex = self.state_error(k, x);
        let eu = self.input_error(k, u);
        0.5 * ex.dot(&(self.q * ex)) + 0.5 * eu.dot(&(self.r * eu))
    }

    /// Terminal cost `m(x_N)`.
    #[inline(always)]
    pub fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        let ex = self.state_error(self.horizon(), x);
        0.5 * ex.dot(&(self.qf * ex))
    }

    /// `J(X, U)` for `N + 1` states and `N` inputs ([`Objective::value`]).
    ///
    /// # Panics
    /// When the lengths do not match the horizon.
    #[inline]
    pub fn value(&self, xs: &[SVector<f64, NX>], us: &[SVector<f64, NU>]) -> f64 {
        Objective::value(self, xs, us)
    }

    /// Stage gradients `(l_x, l_u)` at `(x, u)`.
    #[inline(always)]
    pub fn stage_gradient(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SVector<f64, NU>) {
        (
            self.q * self.state_error(k, x),
            self.r * self.input_error(k, u),
        )
    }

    /// Terminal gradient `m_x` at `x_N`.
    #[inline(always)]
    pub fn terminal_gradient(&self, x: &SVector<f64, NX>) -> SVector<f64, NX> {
        self.qf * self.state_error(self.horizon(), x)
    }

    /// Directional derivative `DJ(X, U)·(dX, dU) = Σ_k [l_xᵀdX_k + l_uᵀdU_k] + m_xᵀdX_N`
    /// ([`Objective::directional_derivative`]).
    ///
    /// # Panics
    /// When the lengths do not match the horizon.
    #[inline]
    pub fn directional_derivative(
        &self,
        xs: &[SVector<f64, NX>],
        us: &[SVector<f64, NU>],
        dx: &[SVector<f64, NX>],
        du: &[SVector<f64, NU>],
    ) -> f64 {
        Objective::directional_derivative(self, xs, us, dx, du)
    }
}

impl<const NX: usize, const NU: usize> Objective<NX, NU> for TrackingCost<NX, NU> {
    type Row = SVector<f64, NX>;

    #[inline(always)]
    fn horizon(&self) -> usize {
        TrackingCost::horizon(self)
    }
    fn set_reference(
        &mut self,
        x_ref: &[SVector<f64, NX>],
        u_ref: &[SVector<f64, NU>],
    ) -> Result<(), InputError> {
        TrackingCost::set_reference(self, x_ref, u_ref)
    }
    #[inline(always)]
    fn stage(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        TrackingCost::stage(self, k, x, u)
    }
    #[inline(always)]
    fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        TrackingCost::terminal(self, x)
    }
    #[inline(always)]
    fn stage_gradient(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SVector<f64, NU>) {
        TrackingCost::stage_gradient(self, k, x, u)
    }
    #[inline(always)]
    fn terminal_gradient(&self, x: &SVector<f64, NX>) -> SVector<f64, NX> {
        TrackingCost::terminal_gradient(self, x)
    }
    #[inline(always)]
    fn stage_hessian(
        &self,
        _k: usize,
        _x: &SVector<f64, NX>,
        _u: &SVector<f64, NU>,
        _model: CostHessian,
    ) -> StageHessian<NX, NU> {
        (self.q, SMatrix::zeros(), self.r)
    }
    #[inline(always)]
    fn terminal_hessian(&self, _x: &SVector<f64, NX>, _model: CostHessian) -> SMatrix<f64, NX, NX> {
        self.qf
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn value_gradient_and_validation() {
        let q = Matrix2::new(2.0, 0.5, 0.5, 1.0);
        let r = SMatrix::<f64, 1, 1>::new(0.3);
        let qf = Matrix2::new(4.0, 0.0, 0.0, 0.0);
        let mut c = TrackingCost::new(q, r, qf, 2).unwrap();
        let xr = [
            Vector2::new(1.0, 0.0),
            Vector2::new(0.0, 1.0),
            Vector2::new(1.0, 1.0),
        ];
        let ur = [SVector::<f64, 1>::new(0.5), SVector::<f64, 1>::new(-0.5)];
        c.set_reference(&xr, &ur).unwrap();
        let xs = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 2.0),
            Vector2::new(3.0, -1.0),
        ];
        let us = [SVector::<f64, 1>::new(1.0), SVector::<f64, 1>::new(0.0)];
        let e0 = xs[0] - xr[0];
        let e1 = xs[1] - xr[1];
        let e2 = xs[2] - xr[2];
        let expect = 0.5 * e0.dot(&(q * e0))
            + 0.5 * 0.3 * 0.25
            + 0.5 * e1.dot(&(q * e1))
            + 0.5 * 0.3 * 0.25
            + 0.5 * e2.dot(&(qf * e2));
        assert!((c.value(&xs, &us) - expect).abs() < 1e-14);
        // Directional derivative vs central difference.
        let dx = [
            Vector2::new(0.1, -0.2),
            Vector2::new(0.3, 0.4),
            Vector2::new(-0.5, 0.6),
        ];
        let du = [SVector::<f64, 1>::new(0.7), SVector::<f64, 1>::new(-0.8)];
        let h = 1e-6;
        let shift = |s: f64| {
            let x2: Vec<_> = xs.iter().zip(&dx).map(|(a, b)| a + b * s).collect();
            let u2: Vec<_> = us.iter().zip(&du).map(|(a, b)| a + b * s).collect();
            c.value(&x2, &u2)
        };
        let fd = (shift(h) - shift(-h)) / (2.0 * h);
        assert!((fd - c.directional_derivative(&xs, &us, &dx, &du)).abs() < 1e-8);
        // Validation.
        assert!(TrackingCost::new(Matrix2::new(1.0, 0.1, 0.0, 1.0), r, qf, 2).is_err());
        assert!(TrackingCost::new(Matrix2::new(-1.0, 0.0, 0.0, 1.0), r, qf, 2).is_err());
        assert!(TrackingCost::new(q, SMatrix::<f64, 1, 1>::new(0.0), qf, 2).is_err());
        assert!(TrackingCost::new(q, r, qf, 0).is_err());
        assert!(matches!(
            c.set_reference(&xr[..2], &ur),
            Err(InputError::Dimension { name: "X_ref", .. })
        ));
    }
}
