//! A small nonlinear test system with exact analytic first and second derivatives:
//! a chain of `P = NX/2` damped pendulums coupled by linear springs, integrated by
//! symplectic Euler. Pendulum `i` is driven by input `u_{i mod NU}` through the nonlinear
//! gain `(1 + 0.3 cos θ_i) u + 0.1 u³`.
//!
//! State `x = [θ_0..θ_{P−1}, ω_0..ω_{P−1}]`; `acc_i = −a sin θ_i − c ω_i + κ Σ_nbr (θ_j − θ_i)
//! + (1 + 0.3 cos θ_i) u_j + 0.1 u_j³`; `ω' = ω + h acc`, `θ' = θ + h ω'`.
#![allow(dead_code)]

pub mod alloc;
pub mod crane;
pub mod data;
pub mod fd;

/// The proptest configuration of the crate's randomized tests: a fixed seed (the same
/// cases on every run and machine) and at most `max_rejects` draws rejected by
/// `prop_assume!` (more fails the test, so a generator drifting out of its domain is seen).
pub fn proptest_config(cases: u32, max_rejects: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0c4a_2e0f),
        max_global_rejects: max_rejects,
        ..proptest::test_runner::Config::default()
    }
}

/// Whether a crane step lies where the DEL Newton solve must converge: the mass moves at
/// most half a string length in one step, `(|v|·dt + |Δu|) / r ≤ 1/2` (`v` the mass's
/// speed, `Δu` the kinematic inputs' change). Over 20 000 uniform draws of the proptests'
/// ranges every non-converged solve had a ratio above 0.93, and 7 % of the draws exceed
/// 1/2.
pub fn crane_step_in_newton_domain(speed: f64, du: f64, dt: f64, r: f64) -> bool {
    (speed * dt + du) / r <= 0.5
}

use std::time::Duration;

use nalgebra::{Dim, Matrix, RawStorage, SMatrix, SVector};
use vi_core::DiscreteSystem;
use vi_core::error::StepError;
use vi_core::pronto::FakeClock;

#[derive(Debug, Clone)]
pub struct PendulumChain<const NX: usize, const NU: usize> {
    pub h: f64,
    pub a: f64,
    pub c: f64,
    pub kappa: f64,
    /// `step` fails with `NewtonDidNotConverge` when some `|u_j|` exceeds this.
    pub fail_above: f64,
    /// `linearize` and `second_order` fail (as at a singular root) while this is set.
    pub derivatives_fail: bool,
    /// When set, each `step` advances this fake clock (a unit's fake duration is then
    /// proportional to its work).
    pub clock: Option<(FakeClock, Duration)>,
}

impl<const NX: usize, const NU: usize> PendulumChain<NX, NU> {
    pub fn new(h: f64) -> Self {
        assert!(NX.is_multiple_of(2));
        Self {
            h,
            a: 9.81,
            c: 0.1,
            kappa: 2.0,
            fail_above: f64::INFINITY,
            derivatives_fail: false,
            clock: None,
        }
    }
    fn p(&self) -> usize {
        NX / 2
    }
    fn check_derivatives(&self) -> Result<(), StepError> {
        if self.derivatives_fail {
            Err(StepError::SingularJacobian { residual: 0.0 })
        } else {
            Ok(())
        }
    }
    fn acc_and_derivs(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        // Only the first P rows are used.
        let p = self.p();
        let mut acc = SVector::<f64, NX>::zeros();
        let mut jx = SMatrix::<f64, NX, NX>::zeros();
        let mut ju = SMatrix::<f64, NX, NU>::zeros();
        for i in 0..p {
            let th = x[i];
            let om = x[p + i];
            let j = i % NU;
            let uj = u[j];
            let mut ai =
                -self.a * th.sin() - self.c * om + (1.0 + 0.3 * th.cos()) * uj + 0.1 * uj * uj * uj;
            jx[(i, i)] = -self.a * th.cos() - 0.3 * th.sin() * uj;
            jx[(i, p + i)] = -self.c;
            for nb in [i.wrapping_sub(1), i + 1] {
                if nb < p {
                    ai += self.kappa * (x[nb] - th);
                    jx[(i, nb)] += self.kappa;
                    jx[(i, i)] -= self.kappa;
                }
            }
            ju[(i, j)] = 1.0 + 0.3 * th.cos() + 0.3 * uj * uj;
            acc[i] = ai;
        }
        (acc, jx, ju)
    }
}

impl<const NX: usize, const NU: usize> DiscreteSystem<NX, NU> for PendulumChain<NX, NU> {
    type StageData = ();

    fn step(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _data: &mut (),
    ) -> Result<SVector<f64, NX>, StepError> {
        if let Some((clk, d)) = &self.clock {
            clk.advance(*d);
        }
        if u.iter().any(|v| v.abs() > self.fail_above) {
            return Err(StepError::NewtonDidNotConverge {
                iterations: 0,
                residual: f64::INFINITY,
            });
        }
        let p = self.p();
        let (acc, _, _) = self.acc_and_derivs(x, u);
        let mut xn = *x;
        for i in 0..p {
            let om = x[p + i] + self.h * acc[i];
            xn[p + i] = om;
            xn[i] = x[i] + self.h * om;
        }
        Ok(xn)
    }

    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _data: &(),
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NU>,
    ) -> Result<(), StepError> {
        self.check_derivatives()?;
        let p = self.p();
        let h = self.h;
        let (_, jx, ju) = self.acc_and_derivs(x, u);
        *a = SMatrix::identity();
        b.fill(0.0);
        for i in 0..p {
            a[(i, p + i)] = h;
            for col in 0..NX {
                a[(p + i, col)] += h * jx[(i, col)];
                a[(i, col)] += h * h * jx[(i, col)];
            }
            for col in 0..NU {
                b[(p + i, col)] = h * ju[(i, col)];
                b[(i, col)] = h * h * ju[(i, col)];
            }
        }
        Ok(())
    }

    fn second_order(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _data: &(),
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NU>,
        fuu: &mut SMatrix<f64, NU, NU>,
    ) -> Result<(), StepError> {
        self.check_derivatives()?;
        let p = self.p();
        let h = self.h;
        fxx.fill(0.0);
        fxu.fill(0.0);
        fuu.fill(0.0);
        for i in 0..p {
            let w = z[i] * h * h + z[p + i] * h;
            let th = x[i];
            let j = i % NU;
            let uj = u[j];
            fxx[(i, i)] += w * (self.a * th.sin() - 0.3 * th.cos() * uj);
            fxu[(i, j)] += w * (-0.3 * th.sin());
            fuu[(j, j)] += w * 0.6 * uj;
        }
        Ok(())
    }
}

/// Straightforward rollout with the system (for feasibility checks).
pub fn reroll<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    sys: &S,
    x0: &SVector<f64, NX>,
    us: &[SVector<f64, NU>],
) -> Vec<SVector<f64, NX>> {
    let mut xs = vec![*x0];
    let mut d = S::StageData::default();
    for u in us {
        let xn = sys.step(xs.last().unwrap(), u, &mut d).unwrap();
        xs.push(xn);
    }
    xs
}

/// max_k |a_k - b_k|_inf (NaN if any entry is NaN).
pub fn max_diff<const R: usize>(a: &[SVector<f64, R>], b: &[SVector<f64, R>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| amax(&(x - y)))
        .fold(0.0, worst)
}

/// The larger of two errors, NaN if either is NaN. `f64::max` (and nalgebra's `amax`)
/// drop NaN, so an error bound checked with them passes on NaN output.
pub fn worst(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The largest absolute entry, NaN if any entry is NaN (see [`worst`]).
pub fn amax<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> f64 {
    m.iter().fold(0.0, |acc, v| worst(acc, v.abs()))
}

/// Max over entries of |a − b| / max(1, |b|), NaN if any entry is NaN.
pub fn rel_err<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    b: &SMatrix<f64, R, C>,
) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, worst)
}

/// A swing-up-like tracking problem: references that move the pendulums.
pub fn reference<const NX: usize, const NU: usize>(
    n: usize,
    h: f64,
) -> (Vec<SVector<f64, NX>>, Vec<SVector<f64, NU>>) {
    let p = NX / 2;
    let xr = (0..=n)
        .map(|k| {
            let t = k as f64 * h;
            SVector::<f64, NX>::from_fn(|i, _| {
                if i < p {
                    0.6 * (1.5 * t + i as f64).sin()
                } else {
                    0.0
                }
            })
        })
        .collect();
    let ur = (0..n)
        .map(|k| SVector::<f64, NU>::from_fn(|j, _| 0.2 * (k as f64 * h + j as f64).cos()))
        .collect();
    (xr, ur)
}
