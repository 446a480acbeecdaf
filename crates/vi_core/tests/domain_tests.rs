//! The system's domain (the crane: `r > 0`) holds for every returned trajectory and every
//! controller output, and the controller degrades to a fallback instead of failing.

mod common;

use common::PendulumChain;
use std::time::Duration;

use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::error::StepError;
use vi_core::pronto::{Budget, InitialGuess, Pronto, ProntoError, Settings, SolveStatus};
use vi_core::rhc::{Fallback, FallbackCause, RecedingHorizonController, RhcConfig, RhcError};
use vi_core::system::{StepGuess, rollout};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

type X = SVector<f64, 8>;
type U = SVector<f64, 2>;

/// The crane VI without its domain declaration (everything allowed), to show what the
/// declaration prevents.
struct Undeclared(CraneVI);

impl DiscreteSystem<8, 2> for Undeclared {
    type StageData = MidpointStageData<4, 1>;
    fn step(&self, x: &X, u: &U, d: &mut Self::StageData) -> Result<X, StepError> {
        self.0.step(x, u, d)
    }
    fn step_guessed(
        &self,
        x: &X,
        u: &U,
        g: StepGuess<'_, 8, Self::StageData>,
        d: &mut Self::StageData,
    ) -> Result<X, StepError> {
        self.0.step_guessed(x, u, g, d)
    }
    fn linearize(
        &self,
        x: &X,
        u: &U,
        d: &Self::StageData,
        a: &mut SMatrix<f64, 8, 8>,
        b: &mut SMatrix<f64, 8, 2>,
    ) -> Result<(), StepError> {
        self.0.linearize(x, u, d, a, b)
    }
    fn second_order(
        &self,
        x: &X,
        u: &U,
        d: &Self::StageData,
        z: &X,
        fxx: &mut SMatrix<f64, 8, 8>,
        fxu: &mut SMatrix<f64, 8, 2>,
        fuu: &mut SMatrix<f64, 2, 2>,
    ) -> Result<(), StepError> {
        self.0.second_order(x, u, d, z, fxx, fxu, fuu)
    }
}

fn weights() -> (SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    let q = SMatrix::from_diagonal(&X::from_column_slice(&[
        20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
    ]));
    (q, SMatrix::from_diagonal(&U::new(0.1, 0.1)))
}

const REST: [f64; 8] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];

/// A 3 m set-point step: from rest under the robot (xm = xr = 0, r = 1) to the rest point
/// 3 m away, starting from the hold `u = (0, 1)`, with the Python `optimize` defaults but
/// `max_iterations` and `budget`. Returns the solve's status and trajectory on `sys`.
fn set_point<S: DiscreteSystem<8, 2>>(
    sys: S,
    n: usize,
    u_ref: U,
    max_iterations: usize,
    budget: Budget,
) -> (SolveStatus, Vec<X>, Vec<U>) {
    let (q, r) = weights();
    let mut cost = TrackingCost::new(q, r, q, n).unwrap();
    let target = X::from_column_slice(&[3.0, 0.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    cost.set_reference(&vec![target; n + 1], &vec![u_ref; n])
        .unwrap();
    // The reproduction of the undeclared failure follows the reference's Newton starting
    // points exactly (`resolve_stages`), the convention it was found with.
    let settings = Settings {
        max_iterations,
        resolve_stages: true,
        ..Settings::default()
    };
    let mut p = Pronto::new(sys, cost, settings).unwrap();
    let hold = vec![U::new(0.0, 1.0); n];
    let info = p
        .solve(&X::from(REST), InitialGuess::Inputs(&hold), budget)
        .unwrap();
    (info.status, p.x().to_vec(), p.u().to_vec())
}

/// The two set-point cases where the unconstrained line search accepts `r < 0`
/// (dt = 0.1 s, N = 40, U_ref = hold; dt = 0.05 s, N = 40, U_ref = target).
fn set_point_cases() -> [(f64, usize, U); 2] {
    [(0.1, 40, U::new(0.0, 1.0)), (0.05, 40, U::new(3.0, 1.0))]
}

#[test]
fn set_point_step_stays_in_the_domain_for_every_status() {
    for (dt, n, u_ref) in set_point_cases() {
        let vi = CraneVI::new(PlanarCrane::SEED, dt).unwrap();
        // Without the declaration the returned trajectory leaves the domain: the case is a
        // real reproduction of the failure.
        let (status, _, u_free) = set_point(Undeclared(vi), n, u_ref, 50, Budget::Unlimited);
        assert_eq!(status, SolveStatus::LineSearchFailed);
        let r_free = u_free.iter().map(|u| u[1]).fold(f64::INFINITY, f64::min);
        assert!(r_free < 0.0, "dt {dt}: undeclared min r {r_free}");
        // With it, every input and state keeps r > 0 and the trajectory is a rollout,
        // whatever the status (line-search failure, iteration cap, time limit).
        let mut statuses = Vec::new();
        for (iters, budget) in [
            (50, Budget::Unlimited),
            (3, Budget::Unlimited),
            (50, Budget::Time(Duration::from_micros(300))),
        ] {
            let (status, xs, us) = set_point(vi, n, u_ref, iters, budget);
            statuses.push(status);
            let r_min = us.iter().map(|u| u[1]).fold(f64::INFINITY, f64::min);
            assert!(r_min > 0.0, "dt {dt}: {status:?}, min r {r_min}");
            assert!(xs.iter().all(|x| x[3] > 0.0));
            let mut xr = xs.clone();
            let mut data = vec![MidpointStageData::default(); n];
            rollout(&vi, &xs[0], &us, &mut xr, &mut data).unwrap();
            let err = xs
                .iter()
                .zip(&xr)
                .map(|(a, b)| (a - b).amax())
                .fold(0.0, f64::max);
            assert!(err < 1e-9, "dt {dt}: rollout error {err:e}");
        }
        assert_eq!(statuses[1], SolveStatus::MaxIterations);
    }
}

#[test]
fn the_crane_declares_r_positive_and_rollouts_and_solves_check_it() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    assert!(vi.input_in_domain(&U::new(-5.0, 1e-9)));
    assert!(!vi.input_in_domain(&U::new(0.0, 0.0)));
    assert!(!vi.input_in_domain(&U::new(0.0, -1.0)));
    let mut x = X::from(REST);
    assert!(vi.state_in_domain(&x));
    x[3] = -1.0;
    assert!(!vi.state_in_domain(&x));
    assert_eq!(CraneVI::DOMAIN, "a string length r > 0");
    // A rollout stops at the first input outside the domain.
    let us = [U::new(0.0, 1.0), U::new(0.0, -0.5), U::new(0.0, 1.0)];
    let mut xs = vec![X::zeros(); 4];
    let mut data = vec![MidpointStageData::default(); 3];
    let e = rollout(&vi, &X::from(REST), &us, &mut xs, &mut data);
    assert_eq!(e, Err((1, StepError::OutOfDomain("input"))));
    let e = rollout(&vi, &x, &us[..1], &mut xs[..2], &mut data[..1]);
    assert_eq!(e, Err((0, StepError::OutOfDomain("state"))));
    // The optimizer validates x0 and the initial inputs.
    let (q, r) = weights();
    let cost = TrackingCost::new(q, r, q, 3).unwrap();
    let mut p = Pronto::new(vi, cost, Settings::default()).unwrap();
    let e = p.solve(&x, InitialGuess::Inputs(&us), Budget::Unlimited);
    assert!(matches!(e, Err(ProntoError::Input(ref e)) if e.to_string().starts_with("x0")));
    let e = p.solve(&X::from(REST), InitialGuess::Inputs(&us), Budget::Unlimited);
    let msg = e.unwrap_err().to_string();
    assert!(msg.contains("U_init") && msg.contains("stage 1"), "{msg}");
}

type Sys = PendulumChain<4, 2>;

fn chain_controller(warm: bool) -> RecedingHorizonController<Sys, 4, 2> {
    let q = SMatrix::<f64, 4, 4>::identity() * 10.0;
    let r = SMatrix::<f64, 2, 2>::identity() * 0.1;
    let config = RhcConfig {
        horizon: 8,
        budget: None,
        warm_start: warm,
        settings: Settings {
            tolerance: 1e-8,
            ..Settings::default()
        },
        ..RhcConfig::default()
    };
    RecedingHorizonController::new(Sys::new(0.05), q, r, q, config).unwrap()
}

fn window(level: f64) -> (Vec<SVector<f64, 4>>, Vec<SVector<f64, 2>>) {
    let x = SVector::<f64, 4>::new(0.3, -0.2, 0.0, 0.0);
    (vec![x; 9], vec![SVector::from_element(level); 8])
}

#[test]
fn a_failed_prediction_falls_back_to_the_shifted_plan() {
    let mut ctrl = chain_controller(true);
    let (xw, uw) = window(0.1);
    let x = SVector::<f64, 4>::zeros();
    let u1 = ctrl.step(&x, &xw, &uw, Some(&SVector::zeros())).unwrap();
    assert_eq!(ctrl.last_fallback(), None);
    let plan: Vec<_> = ctrl.optimizer().u().to_vec();
    assert_eq!(u1, plan[0]);
    // The input applied now makes the prediction fail: the plan's next input is returned.
    let big = SVector::<f64, 2>::from_element(2.0);
    ctrl.optimizer_mut().system_mut().fail_above = 1.0;
    let u2 = ctrl.step(&x, &xw, &uw, Some(&big)).unwrap();
    assert_eq!(u2, plan[1]);
    assert_eq!(
        ctrl.last_fallback(),
        Some(Fallback::ShiftedPlan(FallbackCause::Prediction))
    );
    assert_eq!(
        ctrl.last_fallback().unwrap().as_str(),
        "prediction_failed:shifted_plan"
    );
    assert!(matches!(
        ctrl.last_fallback_error(),
        Some(StepError::NewtonDidNotConverge { .. })
    ));
    assert!(ctrl.last_solution().is_none());
    assert_eq!(ctrl.previous_input(), Some(&u2));
    // The plan is used up period by period; then the input is held.
    for u in &plan[2..8] {
        assert_eq!(ctrl.step(&x, &xw, &uw, Some(&big)).unwrap(), *u);
    }
    let u_held = ctrl.step(&x, &xw, &uw, Some(&big)).unwrap();
    assert_eq!(u_held, big);
    assert_eq!(
        ctrl.last_fallback(),
        Some(Fallback::Hold(FallbackCause::Prediction))
    );
    // A normal step again: cold, no fallback.
    ctrl.optimizer_mut().system_mut().fail_above = f64::INFINITY;
    ctrl.step(&x, &xw, &uw, Some(&SVector::zeros())).unwrap();
    assert_eq!(ctrl.last_fallback(), None);
    assert!(ctrl.last_start_was_cold());
    assert!(ctrl.last_solution().is_some());
}

#[test]
fn a_failed_reference_rollout_optimizes_from_the_hold() {
    let mut ctrl = chain_controller(false);
    let x = SVector::<f64, 4>::zeros();
    let (xw, uw) = window(0.1);
    let u0 = SVector::<f64, 2>::zeros();
    let u1 = ctrl.step(&x, &xw, &uw, Some(&u0)).unwrap();
    // The reference window cannot be rolled out (its inputs fail), the hold of u_now can.
    ctrl.optimizer_mut().system_mut().fail_above = 1.0;
    let (_, bad) = window(10.0);
    let u = ctrl.step(&x, &xw, &bad, Some(&u1)).unwrap();
    assert_eq!(ctrl.last_fallback(), Some(Fallback::OptimizedFromHold));
    assert_eq!(
        ctrl.last_fallback().unwrap().as_str(),
        "rollout_failed:optimized_from_hold"
    );
    // An optimized input: the solve started from the hold's rollout and improved on it.
    let info = *ctrl.last_solution().unwrap();
    assert_eq!(u, ctrl.optimizer().u()[0]);
    let sys = ctrl.optimizer().system().clone();
    let mut xs = vec![x; 9];
    let hold = vec![u1; 8];
    rollout(&sys, ctrl.predicted_state(), &hold, &mut xs, &mut [(); 8]).unwrap();
    let (q, r) = (
        SMatrix::<f64, 4, 4>::identity() * 10.0,
        SMatrix::identity() * 0.1,
    );
    let mut cost = TrackingCost::new(q, r, q, 8).unwrap();
    cost.set_reference(&xw, &bad).unwrap();
    assert!((info.initial_cost - cost.value(&xs, &hold)).abs() < 1e-9 * info.initial_cost);
    assert!(info.cost < info.initial_cost);
    assert!(ctrl.optimizer().u().iter().all(|u| u.amax() <= 1.0));
    // Bad arguments are still errors.
    let nan = SVector::<f64, 2>::from_element(f64::NAN);
    assert!(matches!(
        ctrl.step(&x, &xw, &uw, Some(&nan)),
        Err(RhcError::Input(_))
    ));
}

#[test]
fn controller_rejects_arguments_outside_the_domain() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let (q, r) = weights();
    let config = RhcConfig {
        horizon: 5,
        budget: None,
        ..RhcConfig::default()
    };
    let mut ctrl = RecedingHorizonController::new(vi, q, r, q, config).unwrap();
    let x = X::from(REST);
    let xw = vec![x; 6];
    let uw = vec![U::new(0.0, 1.0); 5];
    let neg = U::new(0.0, -1.0);
    let name = |e: RhcError| e.to_string().split(':').next().unwrap().to_string();
    assert_eq!(
        name(ctrl.step(&x, &xw, &uw, Some(&neg)).unwrap_err()),
        "u_now"
    );
    let mut bad_x = x;
    bad_x[3] = 0.0;
    assert_eq!(
        name(ctrl.step(&bad_x, &xw, &uw, Some(&uw[0])).unwrap_err()),
        "x_est"
    );
    let mut bad_u = uw.clone();
    bad_u[2] = neg;
    assert_eq!(
        name(ctrl.step(&x, &xw, &bad_u, Some(&uw[0])).unwrap_err()),
        "u_ref"
    );
}

/// The 30 m warm-start jump of the issue: the reference moves 30 m in one period. The
/// controller keeps returning inputs inside the domain, reporting the periods it degraded.
#[test]
fn a_30_m_reference_jump_degrades_but_stays_in_the_domain() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let (q, r) = weights();
    let n = 10;
    let config = RhcConfig {
        horizon: n,
        budget: None,
        ..RhcConfig::default()
    };
    let mut ctrl = RecedingHorizonController::new(vi, q, r, q, config).unwrap();
    let mut x = X::from(REST);
    let mut u = U::new(0.0, 1.0);
    let mut data = MidpointStageData::default();
    let mut fallbacks = 0;
    for k in 0..30 {
        let off = if k < 3 { 0.0 } else { 30.0 };
        let target = X::from_column_slice(&[off, 0.0, off, 1.0, 0.0, 0.0, 0.0, 0.0]);
        let xw = vec![target; n + 1];
        let uw = vec![U::new(off, 1.0); n];
        let u_next = ctrl.step(&x, &xw, &uw, Some(&u)).unwrap();
        assert!(u_next[1] > 0.0 && u_next.iter().all(|v| v.is_finite()));
        fallbacks += usize::from(ctrl.last_fallback().is_some());
        // The plant: the same VI; the controller's inputs must keep it running.
        x = vi.step(&x, &u, &mut data).unwrap();
        u = u_next;
    }
    // Before the fallbacks, this run ended with an error at the jump.
    assert!(
        fallbacks > 0,
        "the jump should overwhelm at least one window"
    );
}
