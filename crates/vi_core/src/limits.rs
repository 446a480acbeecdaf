//! Limits on a trajectory (issue 10): box bounds on the inputs, a bound on each kinematic
//! input's speed over a period, and box bounds on the states.
//!
//! A [`Limits`] is plain data with its validation and everything the optimizer needs of it,
//! per stage `k` (with `z = u_k − q_kin(x_k)` the kinematic displacement over the period):
//!
//! * feasibility: `u_lower ≤ u_k ≤ u_upper`, `|z_i| ≤ rate_max_i · dt`,
//!   `x_lower ≤ x_k ≤ x_upper` (`k ≥ 1`: `x_0` is given);
//! * the log barrier `B = −Σ ln(slack)` over the finite bounds, its gradient and its
//!   (diagonal in `(u, z, x)`) Hessian, for the barrier-function form of the projection
//!   operator method (Hauser and Saccon 2006);
//! * the saturation of an input into the strict interior of the input box ∩ rate window, so
//!   that an input limit holds by construction on every projected trajectory;
//! * the worst violation of a trajectory.
//!
//! Unbounded entries are `±∞` (or `None` for a whole vector).

use nalgebra::{SMatrix, SVector};

use crate::error::InputError;
use crate::vi::MidpointVI;

/// Relative interior margin of a saturated input: `1e-3 ×` the width of its window (at
/// most `1e-3` absolute), so the saturated guess is strictly feasible for the barrier.
pub const INTERIOR_MARGIN: f64 = 1e-3;

/// Where a system's kinematic configuration sits in its state, for rate limits:
/// `q_kin(x)_i = x[index[i]]`, and the period `dt` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicMap<const NU: usize> {
    /// Period `dt` (s), `> 0`.
    pub dt: f64,
    /// State index of each input's kinematic configuration.
    pub index: [usize; NU],
}

impl<const NU: usize> KinematicMap<NU> {
    /// The map of a midpoint VI: state `[q_d; q_k; p; v]`, input `q_k(k + 1)`.
    pub fn of_midpoint<
        M: crate::mechanics::Mechanics<NQ, ND, NU, NC>,
        const NQ: usize,
        const ND: usize,
        const NC: usize,
        const NS: usize,
        const NX: usize,
    >(
        vi: &MidpointVI<M, NQ, ND, NU, NC, NS, NX>,
    ) -> Self {
        Self {
            dt: vi.dt(),
            index: std::array::from_fn(|i| ND + i),
        }
    }
}

/// Box bounds on inputs and states and a rate bound on kinematic inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits<const NX: usize, const NU: usize> {
    u_lower: SVector<f64, NU>,
    u_upper: SVector<f64, NU>,
    /// `rate_max · dt` (∞ when unbounded).
    step_max: SVector<f64, NU>,
    rate_max: SVector<f64, NU>,
    kin: Option<KinematicMap<NU>>,
    x_lower: SVector<f64, NX>,
    x_upper: SVector<f64, NX>,
}

fn check_bounds<const M: usize>(
    lo_name: &'static str,
    hi_name: &'static str,
    lo: Option<SVector<f64, M>>,
    hi: Option<SVector<f64, M>>,
) -> Result<(SVector<f64, M>, SVector<f64, M>), InputError> {
    let lo = lo.unwrap_or(SVector::repeat(f64::NEG_INFINITY));
    let hi = hi.unwrap_or(SVector::repeat(f64::INFINITY));
    if lo.iter().any(|v| v.is_nan() || *v == f64::INFINITY) {
        return Err(InputError::NonFinite(lo_name));
    }
    if hi.iter().any(|v| v.is_nan() || *v == f64::NEG_INFINITY) {
        return Err(InputError::NonFinite(hi_name));
    }
    if let Some(i) = (0..M).find(|&i| lo[i] >= hi[i]) {
        return Err(InputError::Invalid {
            name: lo_name,
            expected: "lower < upper in every entry",
            got: format!("{} >= {} at entry {i}", lo[i], hi[i]),
        });
    }
    Ok((lo, hi))
}

/// `−ln(z − lo) − ln(hi − z)` over the finite bounds with its first and second derivative;
/// `None` outside the open interval.
#[inline(always)]
fn log_barrier(z: f64, lo: f64, hi: f64) -> Option<(f64, f64, f64)> {
    let (mut v, mut g, mut h) = (0.0, 0.0, 0.0);
    if lo.is_finite() {
        let s = z - lo;
        if s.is_nan() || s <= 0.0 {
            return None;
        }
        v -= s.ln();
        g -= 1.0 / s;
        h += 1.0 / (s * s);
    }
    if hi.is_finite() {
        let s = hi - z;
        if s.is_nan() || s <= 0.0 {
            return None;
        }
        v -= s.ln();
        g += 1.0 / s;
        h += 1.0 / (s * s);
    }
    Some((v, g, h))
}

/// How far `z` lies outside `[lo, hi]` (0 inside).
#[inline(always)]
fn excess(z: f64, lo: f64, hi: f64) -> f64 {
    (lo - z).max(z - hi).max(0.0)
}

/// Derivatives of one stage's barrier (`B_k` of [`Limits::stage_barrier`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierDerivatives<const NX: usize, const NU: usize> {
    /// `∂B/∂x`.
    pub lx: SVector<f64, NX>,
    /// `∂B/∂u`.
    pub lu: SVector<f64, NU>,
    /// `∂²B/∂x²`.
    pub lxx: SMatrix<f64, NX, NX>,
    /// `∂²B/∂x∂u`.
    pub lxu: SMatrix<f64, NX, NU>,
    /// `∂²B/∂u²`.
    pub luu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> Limits<NX, NU> {
    /// Limits from optional bounds (`None` or `±∞` entries = unbounded).
    ///
    /// # Errors
    /// [`InputError`] naming the argument: a NaN (or a lower bound of `+∞`, an upper of
    /// `−∞`), `lower ≥ upper` in some entry, `rate_max ≤ 0` or NaN.
    pub fn new(
        u_lower: Option<SVector<f64, NU>>,
        u_upper: Option<SVector<f64, NU>>,
        rate_max: Option<SVector<f64, NU>>,
        x_lower: Option<SVector<f64, NX>>,
        x_upper: Option<SVector<f64, NX>>,
    ) -> Result<Self, InputError> {
        let (u_lower, u_upper) = check_bounds("u_lower", "u_upper", u_lower, u_upper)?;
        let (x_lower, x_upper) = check_bounds("x_lower", "x_upper", x_lower, x_upper)?;
        let rate_max = rate_max.unwrap_or(SVector::repeat(f64::INFINITY));
        if let Some(i) = (0..NU).find(|&i| rate_max[i].is_nan() || rate_max[i] <= 0.0) {
            return Err(InputError::Invalid {
                name: "rate_max",
                expected: "> 0 (or inf for unbounded) in every entry",
                got: format!("{} at entry {i}", rate_max[i]),
            });
        }
        Ok(Self {
            u_lower,
            u_upper,
            step_max: SVector::repeat(f64::INFINITY),
            rate_max,
            kin: None,
            x_lower,
            x_upper,
        })
    }

    /// Binds the rate limits to a system's kinematic map (required when any `rate_max` is
    /// finite).
    ///
    /// # Errors
    /// [`InputError`] on `dt ≤ 0` or an index outside the state.
    pub fn with_kinematics(mut self, map: KinematicMap<NU>) -> Result<Self, InputError> {
        if !(map.dt > 0.0 && map.dt.is_finite()) {
            return Err(InputError::Invalid {
                name: "dt",
                expected: "finite > 0",
                got: map.dt.to_string(),
            });
        }
        if let Some(&i) = map.index.iter().find(|&&i| i >= NX) {
            return Err(InputError::Invalid {
                name: "kinematic index",
                expected: "an index into the state",
                got: i.to_string(),
            });
        }
        self.kin = Some(map);
        self.step_max = self.rate_max * map.dt;
        Ok(self)
    }

    /// Checks that the limits can be used from `x0`: rate limits are bound to a kinematic
    /// map, and the input box meets the rate window of the first period (the initial
    /// kinematic configuration can reach the box).
    ///
    /// # Errors
    /// [`InputError`] naming `rate_max` or `u_lower`.
    pub fn check_start(&self, x0: &SVector<f64, NX>) -> Result<(), InputError> {
        if self.kin.is_none() && self.rate_max.iter().any(|r| r.is_finite()) {
            return Err(InputError::Invalid {
                name: "rate_max",
                expected: "a kinematic map (Limits::with_kinematics) for finite rate limits",
                got: "no map".into(),
            });
        }
        let (lo, hi) = self.input_window(x0);
        if let Some(i) = (0..NU).find(|&i| lo[i] >= hi[i]) {
            return Err(InputError::Invalid {
                name: "u_lower",
                expected: "an input box reachable from x0 within rate_max · dt",
                got: format!("entry {i}: window [{}, {}] is empty", lo[i], hi[i]),
            });
        }
        Ok(())
    }

    /// Lower input bounds.
    pub fn u_lower(&self) -> &SVector<f64, NU> {
        &self.u_lower
    }
    /// Upper input bounds.
    pub fn u_upper(&self) -> &SVector<f64, NU> {
        &self.u_upper
    }
    /// Rate bounds (per second).
    pub fn rate_max(&self) -> &SVector<f64, NU> {
        &self.rate_max
    }
    /// Lower state bounds.
    pub fn x_lower(&self) -> &SVector<f64, NX> {
        &self.x_lower
    }
    /// Upper state bounds.
    pub fn x_upper(&self) -> &SVector<f64, NX> {
        &self.x_upper
    }
    /// Whether any state bound is finite.
    pub fn has_state_limits(&self) -> bool {
        self.x_lower
            .iter()
            .chain(self.x_upper.iter())
            .any(|v| v.is_finite())
    }

    #[inline(always)]
    fn kin_config(&self, x: &SVector<f64, NX>) -> SVector<f64, NU> {
        match &self.kin {
            Some(m) => SVector::from_fn(|i, _| x[m.index[i]]),
            None => SVector::zeros(),
        }
    }

    /// The interval allowed to `u_k` from `x_k`: the input box ∩ the rate window.
    #[inline(always)]
    pub fn input_window(&self, x: &SVector<f64, NX>) -> (SVector<f64, NU>, SVector<f64, NU>) {
        let q = self.kin_config(x);
        let lo = SVector::from_fn(|i, _| self.u_lower[i].max(q[i] - self.step_max[i]));
        let hi = SVector::from_fn(|i, _| self.u_upper[i].min(q[i] + self.step_max[i]));
        (lo, hi)
    }

    /// `u` clamped into the strict interior of [`Limits::input_window`] of `x` (margin
    /// [`INTERIOR_MARGIN`]); entries already strictly inside are kept bit for bit.
    #[inline(always)]
    pub fn saturate(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NU> {
        let (lo, hi) = self.input_window(x);
        SVector::from_fn(|i, _| {
            let m = INTERIOR_MARGIN * (hi[i] - lo[i]).min(1.0);
            let (a, b) = (lo[i] + m, hi[i] - m);
            if u[i] > lo[i] && u[i] < hi[i] {
                u[i]
            } else if u[i] >= hi[i] {
                b
            } else {
                a
            }
        })
    }

    /// Barrier of stage `k` at `(x_k, u_k)`: input box, rate window, and the state box on
    /// `x_k` when `with_state` (`k ≥ 1`). `+∞` outside the strict interior.
    #[inline(always)]
    pub fn stage_barrier(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        with_state: bool,
    ) -> f64 {
        let q = self.kin_config(x);
        let mut v = 0.0;
        for i in 0..NU {
            match (
                log_barrier(u[i], self.u_lower[i], self.u_upper[i]),
                log_barrier(u[i] - q[i], -self.step_max[i], self.step_max[i]),
            ) {
                (Some(a), Some(b)) => v += a.0 + b.0,
                _ => return f64::INFINITY,
            }
        }
        if with_state {
            v += self.state_barrier(x);
        }
        v
    }

    /// Barrier of the state box at `x` (`+∞` outside the strict interior).
    #[inline(always)]
    pub fn state_barrier(&self, x: &SVector<f64, NX>) -> f64 {
        let mut v = 0.0;
        for i in 0..NX {
            match log_barrier(x[i], self.x_lower[i], self.x_upper[i]) {
                Some(a) => v += a.0,
                None => return f64::INFINITY,
            }
        }
        v
    }

    /// Gradient and Hessian of [`Limits::stage_barrier`] (at a strictly feasible point).
    pub fn stage_barrier_derivatives(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        with_state: bool,
    ) -> BarrierDerivatives<NX, NU> {
        let q = self.kin_config(x);
        let mut d = BarrierDerivatives {
            lx: SVector::zeros(),
            lu: SVector::zeros(),
            lxx: SMatrix::zeros(),
            lxu: SMatrix::zeros(),
            luu: SMatrix::zeros(),
        };
        for i in 0..NU {
            if let Some((_, g, h)) = log_barrier(u[i], self.u_lower[i], self.u_upper[i]) {
                d.lu[i] += g;
                d.luu[(i, i)] += h;
            }
            // z = u_i − x[j]: ∂z/∂u_i = 1, ∂z/∂x_j = −1.
            if let (Some(m), Some((_, g, h))) = (
                &self.kin,
                log_barrier(u[i] - q[i], -self.step_max[i], self.step_max[i]),
            ) {
                let j = m.index[i];
                d.lu[i] += g;
                d.luu[(i, i)] += h;
                d.lx[j] -= g;
                d.lxx[(j, j)] += h;
                d.lxu[(j, i)] -= h;
            }
        }
        if with_state {
            let (g, h) = self.state_barrier_derivatives(x);
            d.lx += g;
            for i in 0..NX {
                d.lxx[(i, i)] += h[i];
            }
        }
        d
    }

    /// Gradient and Hessian diagonal of [`Limits::state_barrier`].
    pub fn state_barrier_derivatives(
        &self,
        x: &SVector<f64, NX>,
    ) -> (SVector<f64, NX>, SVector<f64, NX>) {
        let mut g = SVector::zeros();
        let mut h = SVector::zeros();
        for i in 0..NX {
            if let Some((_, gi, hi)) = log_barrier(x[i], self.x_lower[i], self.x_upper[i]) {
                g[i] = gi;
                h[i] = hi;
            }
        }
        (g, h)
    }

    /// Worst input-limit violation of stage `(x_k, u_k)` (box and rate), ≥ 0.
    pub fn input_violation(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        let q = self.kin_config(x);
        (0..NU)
            .map(|i| {
                excess(u[i], self.u_lower[i], self.u_upper[i]).max(excess(
                    u[i] - q[i],
                    -self.step_max[i],
                    self.step_max[i],
                ))
            })
            .fold(0.0, f64::max)
    }

    /// Worst state-limit violation at `x`, ≥ 0.
    pub fn state_violation(&self, x: &SVector<f64, NX>) -> f64 {
        (0..NX)
            .map(|i| excess(x[i], self.x_lower[i], self.x_upper[i]))
            .fold(0.0, f64::max)
    }

    /// Worst violation of any limit along `(xs, us)` (`N + 1`, `N`), ≥ 0; 0.0 when every
    /// limit holds. `xs[0]` counts (a start outside the state limits is reported here).
    pub fn max_violation(&self, xs: &[SVector<f64, NX>], us: &[SVector<f64, NU>]) -> f64 {
        let s = xs
            .iter()
            .map(|x| self.state_violation(x))
            .fold(0.0, f64::max);
        us.iter()
            .zip(xs)
            .map(|(u, x)| self.input_violation(x, u))
            .fold(s, f64::max)
    }
}

/// The limits as one solve of the optimizer uses them: the barrier weight `μ` of the
/// current continuation step and whether the state barrier is on (off when the start
/// leaves no strictly feasible trajectory for the states; inputs are then still hard).
#[derive(Debug, Clone, Copy)]
pub struct Barrier<'a, const NX: usize, const NU: usize> {
    /// The limits.
    pub limits: &'a Limits<NX, NU>,
    /// Barrier weight `μ > 0`.
    pub weight: f64,
    /// Whether the state box enters the barrier (and the feasibility test).
    pub states: bool,
}

impl<const NX: usize, const NU: usize> Barrier<'_, NX, NU> {
    /// Unweighted barrier of stage `k` (`+∞` outside).
    #[inline(always)]
    pub fn stage(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.limits.stage_barrier(x, u, self.states && k > 0)
    }
    /// Unweighted barrier of the terminal state (`+∞` outside).
    #[inline(always)]
    pub fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        if self.states {
            self.limits.state_barrier(x)
        } else {
            0.0
        }
    }
    /// Unweighted barrier of a trajectory.
    pub fn value(&self, xs: &[SVector<f64, NX>], us: &[SVector<f64, NU>]) -> f64 {
        let n = us.len();
        (0..n).map(|k| self.stage(k, &xs[k], &us[k])).sum::<f64>() + self.terminal(&xs[n])
    }
    /// Weighted derivatives `μ ∂B_k` of stage `k`.
    #[inline(always)]
    pub fn stage_derivatives(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> BarrierDerivatives<NX, NU> {
        let d = self
            .limits
            .stage_barrier_derivatives(x, u, self.states && k > 0);
        BarrierDerivatives {
            lx: d.lx * self.weight,
            lu: d.lu * self.weight,
            lxx: d.lxx * self.weight,
            lxu: d.lxu * self.weight,
            luu: d.luu * self.weight,
        }
    }
    /// The fraction-to-the-boundary step of a direction `(dx, du)` at the strictly
    /// feasible `(xs, us)`: the largest `t ≤ 1` such that `t · (dx, du)` keeps every slack
    /// of the barrier at least `1 − tau` of its value, to first order (input box, rate
    /// window and, with `states`, the state box). A Newton step of a barrier with a small
    /// weight overshoots a bound it approaches; starting the line search at `t` instead of
    /// 1 lets the slack shrink by `1 − tau` in one step instead of being halved by the
    /// line search over many trials.
    pub fn max_step(
        &self,
        xs: &[SVector<f64, NX>],
        us: &[SVector<f64, NU>],
        dx: &[SVector<f64, NX>],
        du: &[SVector<f64, NU>],
        tau: f64,
    ) -> f64 {
        // The step t at which the slack s (> 0) moving at ds reaches (1 − tau) s.
        let limit = |t: f64, s: f64, ds: f64| {
            if ds < 0.0 && s > 0.0 {
                t.min(tau * s / -ds)
            } else {
                t
            }
        };
        let l = self.limits;
        let mut t = 1.0f64;
        for k in 0..us.len() {
            let (u, d) = (&us[k], &du[k]);
            for i in 0..NU {
                if l.u_lower[i].is_finite() {
                    t = limit(t, u[i] - l.u_lower[i], d[i]);
                }
                if l.u_upper[i].is_finite() {
                    t = limit(t, l.u_upper[i] - u[i], -d[i]);
                }
                if let Some(m) = &l.kin
                    && l.step_max[i].is_finite()
                {
                    let j = m.index[i];
                    let (z, dz) = (u[i] - xs[k][j], d[i] - dx[k][j]);
                    t = limit(t, z + l.step_max[i], dz);
                    t = limit(t, l.step_max[i] - z, -dz);
                }
            }
        }
        if self.states {
            for (x, d) in xs.iter().zip(dx).skip(1) {
                for i in 0..NX {
                    if l.x_lower[i].is_finite() {
                        t = limit(t, x[i] - l.x_lower[i], d[i]);
                    }
                    if l.x_upper[i].is_finite() {
                        t = limit(t, l.x_upper[i] - x[i], -d[i]);
                    }
                }
            }
        }
        t
    }
    /// Weighted terminal gradient and Hessian diagonal.
    #[inline(always)]
    pub fn terminal_derivatives(
        &self,
        x: &SVector<f64, NX>,
    ) -> (SVector<f64, NX>, SVector<f64, NX>) {
        if self.states {
            let (g, h) = self.limits.state_barrier_derivatives(x);
            (g * self.weight, h * self.weight)
        } else {
            (SVector::zeros(), SVector::zeros())
        }
    }
}

/// The continuation on the barrier weight: a solve starts at `initial_weight`, and each
/// time the barrier problem of weight `μ` converges (`|dcost| < tolerance`) it goes on with
/// `μ · factor` until `final_weight` has converged. The constrained optimum is approached
/// as `μ → 0` (the KKT residual of a barrier optimum is `O(μ)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierSchedule {
    /// First weight `μ₀ > 0`. Default `1e-2`.
    pub initial_weight: f64,
    /// Factor `∈ (0, 1)` between weights. Default `0.1`.
    pub factor: f64,
    /// Last weight, `0 < final_weight ≤ initial_weight`. Default `1e-6`.
    pub final_weight: f64,
}

impl Default for BarrierSchedule {
    fn default() -> Self {
        Self {
            initial_weight: 1e-2,
            factor: 0.1,
            final_weight: 1e-6,
        }
    }
}

impl BarrierSchedule {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`InputError::Invalid`] naming the field.
    pub fn validate(&self) -> Result<(), InputError> {
        let bad = |name, expected, v: f64| InputError::Invalid {
            name,
            expected,
            got: v.to_string(),
        };
        if !(self.initial_weight > 0.0 && self.initial_weight.is_finite()) {
            return Err(bad("initial_weight", "finite > 0", self.initial_weight));
        }
        if !(self.factor > 0.0 && self.factor < 1.0) {
            return Err(bad("factor", "in (0, 1)", self.factor));
        }
        if !(self.final_weight > 0.0 && self.final_weight <= self.initial_weight) {
            return Err(bad(
                "final_weight",
                "in (0, initial_weight]",
                self.final_weight,
            ));
        }
        Ok(())
    }

    /// Number of weight reductions from the first weight to the last.
    pub fn reductions(&self) -> usize {
        let mut mu = self.initial_weight;
        let mut n = 0;
        while mu > self.final_weight && n < 10_000 {
            mu = (mu * self.factor).max(self.final_weight);
            n += 1;
        }
        n
    }
}
