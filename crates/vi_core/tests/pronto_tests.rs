//! Optimizer tests on the analytic pendulum-chain test system.

mod common;

use common::{amax, worst};

use std::time::Duration;

use common::{PendulumChain, max_diff, reference, reroll};
use nalgebra::{SMatrix, SVector};
use vi_core::DiscreteSystem;
use vi_core::cost::TrackingCost;
use vi_core::lqr::tv_lqr_gains;
use vi_core::pronto::{
    Budget, FakeClock, InitialGuess, Method, Predictor, Pronto, ProntoError, Settings, SolveStatus,
};

const NX: usize = 8;
const NU: usize = 2;
type Sys = PendulumChain<NX, NU>;
const H: f64 = 0.05;

fn weights() -> (SMatrix<f64, NX, NX>, SMatrix<f64, NU, NU>) {
    let q = SMatrix::<f64, NX, NX>::from_diagonal(&SVector::from_fn(|i, _| {
        if i < NX / 2 { 20.0 } else { 0.5 }
    }));
    (q, SMatrix::identity() * 0.1)
}

fn cost(n: usize) -> TrackingCost<NX, NU> {
    let (q, r) = weights();
    let mut c = TrackingCost::new(q, r, q, n).unwrap();
    let (xr, ur) = reference::<NX, NU>(n, H);
    c.set_reference(&xr, &ur).unwrap();
    c
}

fn x0() -> SVector<f64, NX> {
    SVector::from_fn(|i, _| if i < NX / 2 { 0.2 * i as f64 } else { 0.0 })
}

fn settings() -> Settings<NX, NU> {
    Settings {
        tolerance: 1e-10,
        ..Settings::default()
    }
}

fn assert_feasible<C: vi_core::pronto::Clock>(p: &Pronto<Sys, NX, NU, C>, x0: &SVector<f64, NX>) {
    let xs = reroll(p.system(), x0, p.u());
    let d = max_diff(&xs, p.x());
    assert!(
        d <= 1e-10,
        "returned trajectory is not a rollout of its inputs: {d:e}"
    );
    let j = p.cost().value(p.x(), p.u());
    let info = p.info().unwrap();
    assert!(
        (j - info.cost).abs() <= 1e-12 * j.max(1.0),
        "info.cost mismatch"
    );
}

/// The optimizer's gains are the projection gains (TV-LQR with identity weights) about the
/// trajectory `xs`, `us`, to 1e-12.
fn assert_projection_gains<C: vi_core::pronto::Clock>(
    p: &Pronto<Sys, NX, NU, C>,
    xs: &[SVector<f64, NX>],
    us: &[SVector<f64, NU>],
) {
    let n = us.len();
    let mut a = vec![SMatrix::zeros(); n];
    let mut b = vec![SMatrix::zeros(); n];
    for k in 0..n {
        p.system()
            .linearize(&xs[k], &us[k], &(), &mut a[k], &mut b[k])
            .unwrap();
    }
    let mut k_ref = vec![SMatrix::zeros(); n];
    tv_lqr_gains(
        &a,
        &b,
        &SMatrix::identity(),
        &SMatrix::identity(),
        &SMatrix::identity(),
        &mut k_ref,
    )
    .unwrap();
    for (kr, kg) in k_ref.iter().zip(p.gains()) {
        assert!(amax(&(kr - kg)) < 1e-12);
    }
}

#[test]
fn test_system_derivatives_match_finite_differences() {
    let sys = Sys::new(H);
    let x = SVector::<f64, NX>::from_fn(|i, _| 0.3 * (i as f64 + 1.0).sin());
    let u = SVector::<f64, NU>::new(0.4, -0.7);
    let z = SVector::<f64, NX>::from_fn(|i, _| (i as f64 * 0.7).cos());
    let mut a = SMatrix::zeros();
    let mut b = SMatrix::zeros();
    sys.linearize(&x, &u, &(), &mut a, &mut b).unwrap();
    let eps = 1e-6;
    let f = |x: &SVector<f64, NX>, u: &SVector<f64, NU>| sys.step(x, u, &mut ()).unwrap();
    for j in 0..NX {
        let mut e = SVector::<f64, NX>::zeros();
        e[j] = eps;
        let col = (f(&(x + e), &u) - f(&(x - e), &u)) / (2.0 * eps);
        assert!(amax(&(col - a.column(j))) < 1e-8);
    }
    for j in 0..NU {
        let mut e = SVector::<f64, NU>::zeros();
        e[j] = eps;
        let col = (f(&x, &(u + e)) - f(&x, &(u - e))) / (2.0 * eps);
        assert!(amax(&(col - b.column(j))) < 1e-8);
    }
    // Second order: derivatives of z'A and z'B.
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    sys.second_order(&x, &u, &(), &z, &mut fxx, &mut fxu, &mut fuu)
        .unwrap();
    let lin = |x: &SVector<f64, NX>, u: &SVector<f64, NU>| {
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        sys.linearize(x, u, &(), &mut a, &mut b).unwrap();
        (a.tr_mul(&z), b.tr_mul(&z))
    };
    for j in 0..NX {
        let mut e = SVector::<f64, NX>::zeros();
        e[j] = eps;
        let (ap, bp) = lin(&(x + e), &u);
        let (am, bm) = lin(&(x - e), &u);
        assert!(amax(&((ap - am) / (2.0 * eps) - fxx.column(j))) < 1e-7);
        assert!(amax(&((bp - bm).transpose() / (2.0 * eps) - fxu.row(j))) < 1e-7);
    }
    for j in 0..NU {
        let mut e = SVector::<f64, NU>::zeros();
        e[j] = eps;
        let (_, bp) = lin(&x, &(u + e));
        let (_, bm) = lin(&x, &(u - e));
        assert!(amax(&((bp - bm) / (2.0 * eps) - fuu.column(j))) < 1e-7);
    }
}

#[test]
fn converges_with_monotone_decrease_and_quadratic_newton_tail() {
    let n = 40;
    let c = cost(n);
    let uinit = c.u_ref().to_vec();
    let mut p = Pronto::new(Sys::new(H), c, settings()).unwrap();
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    println!("info: {info:?}");
    for (j, e) in p.history().iter().enumerate() {
        println!(
            "it {j}: cost {:.15e} dcost {:+.3e} method {} (asked {}) armijo {:?}",
            e.cost, e.dcost, e.method, e.requested_method, e.armijo_exponent
        );
    }
    assert_eq!(info.status, SolveStatus::Converged);
    assert!(info.converged());
    let h = p.history();
    assert_eq!(h.len(), info.directions);
    assert_eq!(info.iterations, h.len() - 1);
    assert_eq!(h[0].requested_method, Method::Steepest);
    assert!(h[1..].iter().all(|e| e.requested_method == Method::Newton));
    assert!(h.last().unwrap().armijo_exponent.is_none());
    assert!(h.last().unwrap().dcost.abs() < 1e-10);
    for w in h.windows(2) {
        assert!(w[1].cost < w[0].cost, "cost did not decrease");
        assert_eq!(w[0].cost_after, w[1].cost);
        assert!(w[0].dcost < 0.0);
    }
    assert!(info.cost < info.initial_cost);
    assert_feasible(&p, &x0());
    // Quadratic convergence of Newton: once |dcost| is small, the next |dcost| is of the
    // order of its square (dcost scales like the squared step).
    let d: Vec<f64> = h.iter().map(|e| e.dcost.abs()).collect();
    let mut checked = 0;
    for w in d.windows(2).skip(1) {
        if w[0] < 1e-2 && w[1] > 1e-15 {
            println!(
                "|d_k| = {:e} -> |d_k+1| = {:e}, ratio to |d_k|^2: {:e}",
                w[0],
                w[1],
                w[1] / (w[0] * w[0])
            );
            assert!(
                w[1] <= 100.0 * w[0] * w[0],
                "not quadratic: {} -> {}",
                w[0],
                w[1]
            );
            checked += 1;
        }
    }
    assert!(checked >= 1, "no Newton tail to check: {d:?}");
    // The gains are the projection gains about the returned (converged) trajectory.
    assert!(info.has_gains);
    assert_projection_gains(&p, p.x(), p.u());
}

#[test]
fn all_methods_reach_the_same_optimum() {
    let n = 25;
    let mut costs = vec![];
    for m in [Method::Steepest, Method::Quasi, Method::Newton] {
        let c = cost(n);
        let uinit = c.u_ref().to_vec();
        let s = Settings {
            tolerance: 1e-9,
            max_iterations: 5000,
            first_method: m,
            method: m,
            ..Settings::default()
        };
        let mut p = Pronto::new(Sys::new(H), c, s).unwrap();
        let info = p
            .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
            .unwrap();
        println!(
            "{m}: {:?} after {} iterations, cost {}",
            info.status, info.iterations, info.cost
        );
        assert_eq!(info.status, SolveStatus::Converged);
        assert_feasible(&p, &x0());
        costs.push(info.cost);
    }
    assert!((costs[0] - costs[2]).abs() < 1e-6 * costs[2]);
    assert!((costs[1] - costs[2]).abs() < 1e-6 * costs[2]);
}

#[test]
fn one_iteration_cap_returns_feasible_step_and_gains_before_it() {
    let n = 30;
    let c = cost(n);
    let uinit = c.u_ref().to_vec();
    let s = Settings {
        max_iterations: 1,
        ..settings()
    };
    let mut p = Pronto::new(Sys::new(H), c, s).unwrap();
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.status, SolveStatus::MaxIterations);
    assert_eq!(info.iterations, 1);
    assert_eq!(p.history().len(), 1);
    assert!(p.history()[0].armijo_exponent.is_some());
    assert!(info.cost < info.initial_cost);
    assert_feasible(&p, &x0());
    // sol.K is about the iterate before the last step: the initial rollout.
    let xs0 = reroll(p.system(), &x0(), &uinit);
    assert_projection_gains(&p, &xs0, &uinit);
}

/// A fake clock advanced 1 ms per system step (and 1 µs per clock read): rollout of N
/// stages = N ms.
fn fake_setup(
    n: usize,
    budget_ms: u64,
) -> (
    Pronto<Sys, NX, NU, FakeClock>,
    Vec<SVector<f64, NU>>,
    Budget,
) {
    let clock = FakeClock::new(Duration::from_micros(1));
    let mut sys = Sys::new(H);
    sys.clock = Some((clock.clone(), Duration::from_millis(1)));
    let c = cost(n);
    let uinit = c.u_ref().to_vec();
    let s = Settings {
        first_direction_factor: 2.0,
        ..settings()
    };
    let p = Pronto::with_clock(sys, c, s, clock).unwrap();
    (p, uinit, Budget::Time(Duration::from_millis(budget_ms)))
}

#[test]
fn budget_smaller_than_one_iteration_returns_projected_initial_iterate() {
    let n = 10;
    // Initial rollout = 10 ms; first direction predicted 2 x 10 ms = 20 ms > 25 - 10.
    let (mut p, uinit, budget) = fake_setup(n, 25);
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), budget)
        .unwrap();
    assert_eq!(info.status, SolveStatus::TimeLimit);
    assert_eq!(info.iterations, 0);
    assert_eq!(info.directions, 0);
    assert!(p.history().is_empty());
    assert!(!info.has_gains);
    assert!(
        p.gains()
            .iter()
            .all(|k| *k == SMatrix::<f64, NU, NX>::zeros())
    );
    assert_eq!(info.cost, info.initial_cost);
    assert_eq!(p.u(), &uinit[..]);
    assert_feasible(&p, &x0());
    // Even a zero budget gives the projected initial iterate, not an error.
    let info = p
        .solve(
            &x0(),
            InitialGuess::Inputs(&uinit),
            Budget::Time(Duration::ZERO),
        )
        .unwrap();
    assert_eq!(info.status, SolveStatus::TimeLimit);
    assert_feasible(&p, &x0());
}

#[test]
fn fake_clock_budget_is_deterministic_and_stops_before_overrun() {
    let n = 10;
    let mut results = vec![];
    for budget_ms in [40, 60, 80, 120, 200, 400] {
        let mut runs = vec![];
        for _ in 0..2 {
            let (mut p, uinit, budget) = fake_setup(n, budget_ms);
            let info = p
                .solve(&x0(), InitialGuess::Inputs(&uinit), budget)
                .unwrap();
            assert_feasible(&p, &x0());
            // Units that start are predicted to fit: a direction costs the N re-solve
            // steps of its linearization and a trial N steps, so the overrun is at most one
            // mispredicted unit (none here since both are predicted exactly).
            let limit = Duration::from_millis(budget_ms);
            if info.status == SolveStatus::TimeLimit {
                assert!(
                    info.solve_time <= limit + Duration::from_micros(50),
                    "{budget_ms} ms: overran to {:?}",
                    info.solve_time
                );
            }
            runs.push((
                info.status,
                info.iterations,
                p.history().to_vec(),
                info.solve_time,
            ));
        }
        assert_eq!(runs[0], runs[1], "fake-clock run not deterministic");
        println!(
            "budget {budget_ms} ms: {:?}, {} iterations, {} directions, {:?}",
            runs[0].0,
            runs[0].1,
            runs[0].2.len(),
            runs[0].3
        );
        results.push(runs[0].clone());
    }
    // More budget never gives fewer iterations, and the smallest budgets stop on time.
    for w in results.windows(2) {
        assert!(w[1].1 >= w[0].1);
    }
    assert_eq!(results[0].0, SolveStatus::TimeLimit);
    assert_eq!(results.last().unwrap().0, SolveStatus::Converged);
}

#[test]
fn deadline_budget_and_predictors() {
    let n = 10;
    for pred in [
        Predictor::Zero,
        Predictor::Last,
        Predictor::Max,
        Predictor::Average,
    ] {
        let (mut p, uinit, _) = fake_setup(n, 0);
        let mut s = p.settings().clone();
        s.predictor = pred;
        p.set_settings(s).unwrap();
        let deadline = vi_core::pronto::Clock::now(p.clock()) + Duration::from_millis(45);
        let info = p
            .solve(
                &x0(),
                InitialGuess::Inputs(&uinit),
                Budget::Deadline(deadline),
            )
            .unwrap();
        println!(
            "{pred:?}: {:?} {} it, {:?}",
            info.status, info.iterations, info.solve_time
        );
        assert_eq!(info.status, SolveStatus::TimeLimit);
        if pred != Predictor::Zero {
            // Predictive stop: never past the deadline (trials are predicted exactly).
            assert!(vi_core::pronto::Clock::now(p.clock()) <= deadline + Duration::from_micros(50));
        }
        // (The re-rollout below advances the fake clock through the test system.)
        assert_feasible(&p, &x0());
    }
}

#[test]
fn real_clock_budget_with_generous_slack() {
    // Debug builds are slow: a horizon and budget that give a few iterations either way.
    let n = if cfg!(debug_assertions) { 50 } else { 2000 };
    let c = cost(n);
    let uinit = c.u_ref().to_vec();
    let s = Settings {
        tolerance: 1e-12,
        max_iterations: 100_000,
        first_method: Method::Steepest,
        method: Method::Steepest,
        ..Settings::default()
    };
    let mut p = Pronto::new(Sys::new(H), c, s).unwrap();
    let budget = Duration::from_millis(300);
    let t = std::time::Instant::now();
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Time(budget))
        .unwrap();
    let wall = t.elapsed();
    println!("{info:?}, wall {wall:?}");
    assert_eq!(info.status, SolveStatus::TimeLimit);
    assert!(info.iterations >= 1);
    assert!(info.solve_time <= wall);
    // Overrun is bounded by one unit (a direction, at most ~70 ms in a debug build here);
    // the margin is generous so that a loaded machine cannot fail it.
    assert!(
        wall < budget + Duration::from_millis(1000),
        "overran: {wall:?}"
    );
    assert_feasible(&p, &x0());
}

#[test]
fn fail_then_succeed_reports_own_status() {
    let n = 15;
    // 1. TimeLimit, then an unlimited solve on the same optimizer converges.
    let (mut p, uinit, budget) = fake_setup(n, 40);
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), budget)
        .unwrap();
    assert_eq!(info.status, SolveStatus::TimeLimit);
    let info2 = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(info2.status, SolveStatus::Converged);
    assert_eq!(p.history().len(), info2.directions);
    assert_eq!(p.history()[0].cost, info2.initial_cost);
    assert_eq!(p.history()[0].requested_method, Method::Steepest);
    // 2. Then TimeLimit again reports TimeLimit (no stale predictor or status).
    let info3 = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), budget)
        .unwrap();
    assert_eq!(info3.status, info.status);
    assert_eq!(info3.iterations, info.iterations);
    assert_eq!(info3.directions, info.directions);
    assert_eq!(info3.cost, info.cost);
    assert_eq!(info3.solve_time, info.solve_time);

    // 3. LineSearchFailed: every trial input leaves the region where the system works.
    let c = cost(n);
    let u0 = vec![SVector::<f64, NU>::new(0.5, -0.5); n];
    let mut sys = Sys::new(H);
    sys.fail_above = 0.5 + 1e-12;
    let mut p = Pronto::new(sys, c, settings()).unwrap();
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&u0), Budget::Unlimited)
        .unwrap();
    println!("{info:?} {:?}", p.history());
    assert_eq!(info.status, SolveStatus::LineSearchFailed);
    assert_eq!(info.iterations, 0);
    assert_eq!(p.history()[0].trials, 30);
    assert!(p.history()[0].armijo_exponent.is_none());
    assert_eq!(p.u(), &u0[..]);
    assert_feasible(&p, &x0());
    p.system_mut().fail_above = f64::INFINITY;
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&u0), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.status, SolveStatus::Converged);
    assert_feasible(&p, &x0());
}

#[test]
fn failed_derivatives_end_the_solve_with_the_feasible_iterate() {
    let n = 15;
    let uinit = cost(n).u_ref().to_vec();
    let mut sys = Sys::new(H);
    sys.derivatives_fail = true;
    let mut p = Pronto::new(sys, cost(n), settings()).unwrap();
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.status, SolveStatus::LineSearchFailed);
    assert_eq!((info.iterations, info.directions), (0, 1));
    assert!(p.history()[0].dcost.is_nan());
    assert!(!info.has_gains);
    assert_eq!(p.u(), &uinit[..]);
    assert_feasible(&p, &x0());
    p.system_mut().derivatives_fail = false;
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.status, SolveStatus::Converged);
}

#[test]
fn failed_trials_are_skipped() {
    let n = 20;
    let c = cost(n);
    let uinit = c.u_ref().to_vec();
    let s1 = Settings {
        max_iterations: 1,
        ..settings()
    };
    let mut p = Pronto::new(Sys::new(H), c.clone(), s1).unwrap();
    p.solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    let e0 = p.history()[0].armijo_exponent.unwrap();
    // The accepted trial's inputs: forbid slightly smaller magnitudes, so that exponent fails.
    let umax_acc = p.u().iter().map(|u| u.amax()).fold(0.0, worst);
    let umax0 = uinit.iter().map(|u| u.amax()).fold(0.0, worst);
    assert!(umax_acc > umax0, "test premise");
    let mut sys = Sys::new(H);
    sys.fail_above = umax_acc - 1e-9;
    let mut p2 = Pronto::new(sys, c, settings()).unwrap();
    let info = p2
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    println!(
        "plain exponent {e0}; with failures {:?} {:?}",
        info,
        p2.history()[0]
    );
    let e1 = p2.history()[0].armijo_exponent;
    assert!(e1.is_none_or(|e| e > e0));
    assert!(p2.history()[0].trials > e0 + 1);
    assert_feasible(&p2, &x0());
}

#[test]
fn warm_start_shift_and_projection() {
    let n = 20;
    let c = cost(n);
    let uinit = c.u_ref().to_vec();
    let mut p = Pronto::new(Sys::new(H), c, settings()).unwrap();
    assert_eq!(
        p.solve(
            &x0(),
            InitialGuess::Previous { shift: 1 },
            Budget::Unlimited
        )
        .unwrap_err(),
        ProntoError::NoPreviousSolution
    );
    let info = p
        .solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    assert!(info.converged());
    let (x_prev, u_prev, k_prev) = (p.x().to_vec(), p.u().to_vec(), p.gains().to_vec());
    // Re-projecting the converged solution from the same x0 reproduces it and converges at
    // once.
    let info = p
        .solve(
            &x0(),
            InitialGuess::Previous { shift: 0 },
            Budget::Unlimited,
        )
        .unwrap();
    assert!(info.converged());
    assert_eq!(info.iterations, 0);
    assert!(max_diff(p.x(), &x_prev) < 1e-13);
    // Shift by one from a perturbed start: the initial iterate is the projection of the
    // shifted solution with the shifted gains.
    let x1 = x_prev[1] + SVector::from_fn(|i, _| 1e-3 * (i as f64 + 1.0));
    let s = Settings {
        max_iterations: 1,
        ..settings()
    };
    let mut p1 = Pronto::new(Sys::new(H), cost(n), s.clone()).unwrap();
    let mut xs = x_prev[1..].to_vec();
    xs.push(x_prev[n]);
    let mut us = u_prev[1..].to_vec();
    us.push(u_prev[n - 1]);
    let mut ks = k_prev[1..].to_vec();
    ks.push(k_prev[n - 1]);
    let i1 = p1
        .solve(
            &x1,
            InitialGuess::Project {
                x: &xs,
                u: &us,
                k: &ks,
            },
            Budget::Unlimited,
        )
        .unwrap();
    p.set_settings(s).unwrap();
    p.solve(&x_prev[0], InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    let mut p2 = Pronto::new(Sys::new(H), cost(n), settings()).unwrap();
    p2.solve(&x0(), InitialGuess::Inputs(&uinit), Budget::Unlimited)
        .unwrap();
    let mut s2 = p2.settings().clone();
    s2.max_iterations = 1;
    p2.set_settings(s2).unwrap();
    let i2 = p2
        .solve(&x1, InitialGuess::Previous { shift: 1 }, Budget::Unlimited)
        .unwrap();
    assert_eq!(i1.initial_cost, i2.initial_cost);
    assert_eq!(p1.x(), p2.x());
    assert_eq!(p1.history(), p2.history());
}

#[test]
fn bad_arguments_are_errors() {
    let n = 5;
    let c = cost(n);
    let mut p = Pronto::new(Sys::new(H), c, settings()).unwrap();
    let short = vec![SVector::<f64, NU>::zeros(); n - 1];
    assert!(matches!(
        p.solve(&x0(), InitialGuess::Inputs(&short), Budget::Unlimited),
        Err(ProntoError::Input(vi_core::InputError::Dimension {
            name: "U_init",
            expected: 5,
            got: 4
        }))
    ));
    let mut bad = x0();
    bad[0] = f64::NAN;
    let u = vec![SVector::<f64, NU>::zeros(); n];
    assert!(
        p.solve(&bad, InitialGuess::Inputs(&u), Budget::Unlimited)
            .is_err()
    );
    // Initial rollout failure is the only numerical Err.
    p.system_mut().fail_above = 0.1;
    let u = vec![SVector::<f64, NU>::new(0.2, 0.0); n];
    assert!(matches!(
        p.solve(&x0(), InitialGuess::Inputs(&u), Budget::Unlimited),
        Err(ProntoError::InitialRollout { stage: 0, .. })
    ));
    assert!(p.info().is_none());
    assert!(!p.has_solution());
    let bad_settings = Settings::<NX, NU> {
        armijo_beta: 1.5,
        ..Settings::default()
    };
    assert!(Pronto::new(Sys::new(H), cost(n), bad_settings).is_err());
}
