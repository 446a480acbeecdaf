//! Receding-horizon controller tests (warm vs cold, the u_now rule, cold fallback), on the
//! pendulum-chain test system and on the crane VI.

mod common;

use common::{amax, worst};

use common::{PendulumChain, reference};
use nalgebra::{SMatrix, SVector};
use vi_core::DiscreteSystem;
use vi_core::cost::TrackingCost;
use vi_core::pronto::{Budget, InitialGuess, Pronto, Settings, SolveStatus};
use vi_core::rhc::{RecedingHorizonController, RhcConfig, RhcError};
use vi_core::{CraneVI, PlanarCrane};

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

/// Reference over a long time line; window k covers stages k+1 ..= k+1+N.
struct Line {
    xr: Vec<SVector<f64, NX>>,
    ur: Vec<SVector<f64, NU>>,
}
impl Line {
    fn new(len: usize) -> Self {
        let (xr, ur) = reference::<NX, NU>(len, H);
        Line { xr, ur }
    }
    fn window(&self, k: usize, n: usize) -> (&[SVector<f64, NX>], &[SVector<f64, NU>]) {
        (&self.xr[k + 1..k + 2 + n], &self.ur[k + 1..k + 1 + n])
    }
}

fn config(n: usize, warm: bool) -> RhcConfig<NX, NU> {
    RhcConfig {
        horizon: n,
        budget: None,
        warm_start: warm,
        settings: Settings {
            tolerance: 1e-8,
            ..Settings::default()
        },
        ..RhcConfig::default()
    }
}

#[test]
fn u_now_rule() {
    let n = 10;
    let (q, r) = weights();
    let line = Line::new(60);
    let sys = Sys::new(H);
    let mut ctrl = RecedingHorizonController::new(sys.clone(), q, r, q, config(n, true)).unwrap();
    let x = line.xr[0];
    let (xw, uw) = line.window(0, n);
    assert_eq!(ctrl.step(&x, xw, uw, None), Err(RhcError::MissingInput));
    let u0 = line.ur[0];
    let u1 = ctrl.step(&x, xw, uw, Some(&u0)).unwrap();
    assert_eq!(*ctrl.predicted_state(), sys.step(&x, &u0, &mut ()).unwrap());
    assert_eq!(u1, ctrl.optimizer().u()[0]);
    assert_eq!(ctrl.previous_input(), Some(&u1));
    // The optimizer started from the predicted state.
    assert_eq!(ctrl.optimizer().x()[0], *ctrl.predicted_state());
    // Next call without u_now: the previous output is applied.
    let x1 = *ctrl.predicted_state();
    let (xw, uw) = line.window(1, n);
    let u2 = ctrl.step(&x1, xw, uw, None).unwrap();
    assert_eq!(
        *ctrl.predicted_state(),
        sys.step(&x1, &u1, &mut ()).unwrap()
    );
    // An explicit u_now overrides it.
    let other = u2 + SVector::from_element(0.01);
    ctrl.step(&x1, xw, uw, Some(&other)).unwrap();
    assert_eq!(
        *ctrl.predicted_state(),
        sys.step(&x1, &other, &mut ()).unwrap()
    );
    // Bad window lengths are input errors; reset forgets the previous input.
    assert!(matches!(
        ctrl.step(&x1, &xw[..n], uw, None),
        Err(RhcError::Input(_))
    ));
    ctrl.reset();
    assert_eq!(ctrl.step(&x1, xw, uw, None), Err(RhcError::MissingInput));
}

#[test]
fn cold_start_is_the_reference_rollout_and_warm_start_is_the_shifted_projection() {
    let n = 12;
    let (q, r) = weights();
    let line = Line::new(80);
    let sys = Sys::new(H);
    let x0 = line.xr[0];
    let u0 = line.ur[0];
    // Cold: initial cost = cost of rollout(U_ref window) from the prediction.
    let mut cold = RecedingHorizonController::new(sys.clone(), q, r, q, config(n, false)).unwrap();
    let (xw, uw) = line.window(0, n);
    cold.step(&x0, xw, uw, Some(&u0)).unwrap();
    let xp = *cold.predicted_state();
    let mut manual = Pronto::new(
        sys.clone(),
        {
            let mut c = TrackingCost::new(q, r, q, n).unwrap();
            c.set_reference(xw, uw).unwrap();
            c
        },
        config(n, false).settings,
    )
    .unwrap();
    let mi = manual
        .solve(&xp, InitialGuess::Inputs(uw), Budget::Unlimited)
        .unwrap();
    assert_eq!(cold.last_solution().unwrap().initial_cost, mi.initial_cost);
    assert_eq!(cold.optimizer().u(), manual.u());
    assert!(cold.last_start_was_cold());
    // Warm: the second step starts from the previous solution shifted by one, last input
    // held, projected with the shifted gains.
    let mut warm = RecedingHorizonController::new(sys.clone(), q, r, q, config(n, true)).unwrap();
    let u1 = warm.step(&x0, xw, uw, Some(&u0)).unwrap();
    assert!(warm.last_start_was_cold());
    let (xs, us, ks) = {
        let o = warm.optimizer();
        (o.x().to_vec(), o.u().to_vec(), o.gains().to_vec())
    };
    let x1 = sys.step(&x0, &u0, &mut ()).unwrap() + SVector::from_element(1e-3);
    let (xw1, uw1) = line.window(1, n);
    warm.step(&x1, xw1, uw1, None).unwrap();
    assert!(!warm.last_start_was_cold());
    let xp1 = sys.step(&x1, &u1, &mut ()).unwrap();
    assert_eq!(*warm.predicted_state(), xp1);
    let mut sx = xs[1..].to_vec();
    sx.push(xs[n]);
    let mut su = us[1..].to_vec();
    su.push(us[n - 1]);
    let mut sk = ks[1..].to_vec();
    sk.push(ks[n - 1]);
    manual.set_reference(xw1, uw1).unwrap();
    let mi = manual
        .solve(
            &xp1,
            InitialGuess::Project {
                x: &sx,
                u: &su,
                k: &sk,
            },
            Budget::Unlimited,
        )
        .unwrap();
    assert_eq!(warm.last_solution().unwrap().initial_cost, mi.initial_cost);
    assert_eq!(warm.optimizer().u(), manual.u());
}

/// Closed loop on the test system with an ideal plant; returns (total iterations, costs).
fn closed_loop(warm: bool, steps: usize, n: usize) -> (usize, Vec<SVector<f64, NU>>) {
    let (q, r) = weights();
    let line = Line::new(steps + n + 2);
    let sys = Sys::new(H);
    let mut ctrl = RecedingHorizonController::new(sys.clone(), q, r, q, config(n, warm)).unwrap();
    let mut x = line.xr[0];
    let mut u = line.ur[0];
    let mut total = 0;
    let mut us = vec![];
    for k in 0..steps {
        let (xw, uw) = line.window(k, n);
        let un = ctrl.step(&x, xw, uw, Some(&u)).unwrap();
        let info = ctrl.last_solution().unwrap();
        assert_eq!(info.status, SolveStatus::Converged);
        total += info.iterations;
        x = sys.step(&x, &u, &mut ()).unwrap();
        u = un;
        us.push(un);
    }
    (total, us)
}

#[test]
fn warm_start_needs_fewer_iterations_and_gives_the_same_inputs() {
    let (it_cold, u_cold) = closed_loop(false, 40, 15);
    let (it_warm, u_warm) = closed_loop(true, 40, 15);
    println!("total iterations: cold {it_cold}, warm {it_warm}");
    assert!(it_warm < it_cold);
    // Both converge to 1e-8 on every window: the closed loops agree closely.
    let d = u_cold
        .iter()
        .zip(&u_warm)
        .map(|(a, b)| amax(&(a - b)))
        .fold(0.0, worst);
    println!("max |u_cold - u_warm| = {d:e}");
    assert!(d < 1e-3);
}

#[test]
fn cold_fallback_after_three_line_search_failures() {
    let n = 10;
    let (q, r) = weights();
    let line = Line::new(40);
    // A full step never satisfies a sufficient-decrease constant of almost 1, and only one
    // trial is allowed: every solve ends in LineSearchFailed.
    let cfg = RhcConfig {
        settings: Settings {
            tolerance: 1e-14,
            armijo_alpha: 0.999_999,
            armijo_max_steps: 1,
            ..Settings::default()
        },
        ..config(n, true)
    };
    let mut ctrl = RecedingHorizonController::new(Sys::new(H), q, r, q, cfg).unwrap();
    let mut x = line.xr[0];
    let mut pattern = vec![];
    for k in 0..8 {
        let (xw, uw) = line.window(k, n);
        let u = if k == 0 { Some(line.ur[0]) } else { None };
        ctrl.step(&x, xw, uw, u.as_ref()).unwrap();
        assert_eq!(
            ctrl.last_solution().unwrap().status,
            SolveStatus::LineSearchFailed
        );
        pattern.push(ctrl.last_start_was_cold());
        x = *ctrl.predicted_state();
    }
    assert_eq!(
        pattern,
        [true, false, false, true, false, false, true, false]
    );
    // A solve with another status resets the count.
    let mut s = ctrl.optimizer().settings().clone();
    s.armijo_alpha = 1e-5;
    s.armijo_max_steps = 30;
    s.tolerance = 1e-8;
    ctrl.optimizer_mut().set_settings(s).unwrap();
    let (xw, uw) = line.window(8, n);
    ctrl.step(&x, xw, uw, None).unwrap();
    assert_eq!(ctrl.last_solution().unwrap().status, SolveStatus::Converged);
    assert_eq!(ctrl.consecutive_line_search_failures(), 0);
    assert!(!ctrl.last_start_was_cold());
}

#[test]
fn crane_closed_loop_tracks_the_reference() {
    // Crane at 10 Hz from rest, tracking a slow lateral move; ideal plant = the VI.
    let dt = 0.1;
    let vi = CraneVI::new(PlanarCrane::SEED, dt).unwrap();
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&SVector::from_column_slice(&[
        20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
    ]));
    let r = SMatrix::<f64, 2, 2>::identity() * 0.1;
    let n = 15;
    let total = 40;
    let xm = |t: f64| 0.3 * (1.0 - (-t).exp());
    let xref: Vec<SVector<f64, 8>> = (0..total + n + 3)
        .map(|i| {
            SVector::from_column_slice(&[
                xm(i as f64 * dt),
                0.0,
                xm(i as f64 * dt),
                1.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ])
        })
        .collect();
    let uref: Vec<SVector<f64, 2>> = (0..total + n + 2)
        .map(|i| SVector::<f64, 2>::new(xm((i + 1) as f64 * dt), 1.0))
        .collect();
    for warm in [false, true] {
        let cfg = RhcConfig {
            horizon: n,
            budget: None,
            warm_start: warm,
            settings: Settings {
                tolerance: 1e-6,
                ..Settings::default()
            },
            ..RhcConfig::default()
        };
        let mut ctrl = RecedingHorizonController::new(vi, q, r, q, cfg).unwrap();
        let mut x = SVector::<f64, 8>::from_column_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        let mut u = uref[0];
        let mut iters = 0;
        for k in 0..total {
            let un = ctrl
                .step(
                    &x,
                    &xref[k + 1..k + 2 + n],
                    &uref[k + 1..k + 1 + n],
                    Some(&u),
                )
                .unwrap();
            let info = ctrl.last_solution().unwrap();
            assert!(info.converged(), "{info:?}");
            iters += info.iterations;
            x = vi.step(&x, &u, &mut Default::default()).unwrap();
            u = un;
        }
        let err = (x[0] - xref[total][0]).abs();
        println!("warm {warm}: final |xm - xm_ref| = {err:e}, total iterations {iters}");
        assert!(err < 0.02);
    }
}
