//! Newton's method on the DEL equations.

use nalgebra::{SMatrix, SVector};

use super::del::all_finite;
use super::midpoint::MidpointVI;
use crate::error::StepError;
use crate::mechanics::{Mechanics, PhaseGradient};

/// What Newton's method returns: the root, its multipliers, the updates taken, the squared
/// residual norm and the gradient of `L` at the root's midpoint.
pub(super) struct NewtonRoot<const NQ: usize, const NC: usize> {
    pub(super) q2: SVector<f64, NQ>,
    pub(super) lambda: SVector<f64, NC>,
    pub(super) iterations: usize,
    pub(super) residual_norm2: f64,
    pub(super) grad: PhaseGradient<NQ>,
}

impl<
    M,
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
    const NX: usize,
> MidpointVI<M, NQ, ND, NK, NC, NS, NX>
where
    M: Mechanics<NQ, ND, NK, NC>,
{
    /// Newton's method on the DEL equations from `start = (q_d(k+1), λ)`, with `solve`
    /// giving the update `(δq_d, δλ)` from `J δ = (F_d, h)` at an iterate `q(k+1)`. The
    /// stopping rule is checked before each update (see the module docs).
    #[inline(always)]
    pub(super) fn newton(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        dh1: &SMatrix<f64, NC, NQ>,
        start: (SVector<f64, ND>, SVector<f64, NC>),
        solve: impl Fn(
            &SVector<f64, NQ>,
            &SVector<f64, ND>,
            &SVector<f64, NC>,
        ) -> Option<(SVector<f64, ND>, SVector<f64, NC>)>,
    ) -> Result<NewtonRoot<NQ, NC>, StepError> {
        let (q1, p1) = Self::split_state(x);
        let (mut qd2, mut lambda) = start;
        let mut iterations = 0usize;
        let tol2 = self.tolerance * self.tolerance;
        loop {
            let q2 = Self::join_q(&qd2, u);
            let (fd, h, grad) = self.residual_parts(&q1, &p1, &q2, &lambda, dh1);
            let fd_norm2 = fd.norm_squared();
            let residual_norm2 = fd_norm2 + h.norm_squared();
            if !residual_norm2.is_finite() {
                return Err(StepError::NonFinite(if !all_finite(x.as_slice()) {
                    "state"
                } else if !all_finite(u.as_slice()) {
                    "input"
                } else {
                    "DEL residual"
                }));
            }
            // ‖F_d‖₂ < tol, compared on squares (sqrt is monotone).
            if fd_norm2 < tol2 && h.amax() < self.constraint_tolerance {
                return Ok(NewtonRoot {
                    q2,
                    lambda,
                    iterations,
                    residual_norm2,
                    grad,
                });
            }
            if iterations >= self.max_iterations {
                return Err(StepError::NewtonDidNotConverge {
                    iterations,
                    residual: residual_norm2.sqrt(),
                });
            }
            let Some((dq, dl)) = solve(&q2, &fd, &h) else {
                return Err(StepError::SingularJacobian {
                    residual: residual_norm2.sqrt(),
                });
            };
            qd2 -= dq;
            lambda -= dl;
            iterations += 1;
        }
    }
}
