//! The hot path allocates nothing: the VI's step and derivatives, a solve and a controller
//! step. A counting global allocator (this test binary only) checks the heap is untouched
//! after construction.

mod common;

use std::time::Duration;

use common::alloc::{Counting, count};
use common::crane::{crane_at_rest, crane_lateral_reference, crane_weights};
use common::{PendulumChain, reference};
use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::limits::{KinematicMap, Limits};
use vi_core::pronto::{Budget, InitialGuess, Pronto, Settings, SolveStatus};
use vi_core::rhc::{Fallback, FallbackCause, RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

#[global_allocator]
static GLOBAL: Counting = Counting;

type Sys = PendulumChain<8, 2>;

/// Runs `steps` closed-loop steps of `ctrl` from `x` with the previous input `u` on the
/// windows `k + 1 ..` of `xref`, `uref`; `plant(x, u_applied, u_next)` gives the next
/// state. Returns the allocations of the controller steps (only) and the final `(x, u)`.
fn closed_loop_allocations<S: DiscreteSystem<8, 2>>(
    ctrl: &mut RecedingHorizonController<S, 8, 2>,
    xref: &[SVector<f64, 8>],
    uref: &[SVector<f64, 2>],
    steps: usize,
    mut plant: impl FnMut(&SVector<f64, 8>, &SVector<f64, 2>, &SVector<f64, 2>) -> SVector<f64, 8>,
) -> (usize, SVector<f64, 8>, SVector<f64, 2>) {
    let n = ctrl.horizon();
    let mut x = crane_at_rest();
    let mut u = uref[0];
    let mut total = 0;
    for k in 0..steps {
        let (un, allocs) = count(|| {
            ctrl.step(
                &x,
                &xref[k + 1..k + 2 + n],
                &uref[k + 1..k + 1 + n],
                Some(&u),
            )
            .unwrap()
        });
        total += allocs;
        x = plant(&x, &u, &un);
        u = un;
    }
    (total, x, u)
}

#[test]
fn solves_and_controller_steps_allocate_nothing() {
    // Pendulum chain, every exit path.
    let n = 30;
    let q = SMatrix::<f64, 8, 8>::identity() * 10.0;
    let r = SMatrix::<f64, 2, 2>::identity() * 0.1;
    let (xr, ur) = reference::<8, 2>(n, 0.05);
    let mut c = TrackingCost::new(q, r, q, n).unwrap();
    c.set_reference(&xr, &ur).unwrap();
    let s = Settings {
        tolerance: 1e-10,
        ..Settings::default()
    };
    let mut p = Pronto::new(Sys::new(0.05), c, s.clone()).unwrap();
    let x0 = SVector::<f64, 8>::from_element(0.1);
    let (info, allocs) = count(|| {
        p.solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
            .unwrap()
    });
    assert_eq!(info.status, SolveStatus::Converged);
    assert_eq!(allocs, 0, "converged solve allocated");
    let (info, allocs) = count(|| {
        p.solve(
            &x0,
            InitialGuess::Previous { shift: 1 },
            Budget::Time(Duration::from_micros(50)),
        )
        .unwrap()
    });
    println!("budgeted warm solve: {info:?}");
    assert_eq!(allocs, 0, "budgeted warm solve allocated");
    let (_, allocs) = count(|| {
        p.solve(&x0, InitialGuess::Inputs(&ur), Budget::Time(Duration::ZERO))
            .unwrap()
    });
    assert_eq!(allocs, 0, "time-limited solve allocated");
    let mut s1 = s.clone();
    s1.max_iterations = 1;
    p.set_settings(s1).unwrap();
    let (info, allocs) = count(|| {
        p.solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
            .unwrap()
    });
    assert_eq!(info.status, SolveStatus::MaxIterations);
    assert_eq!(allocs, 0, "capped solve allocated");
    p.set_settings(s.clone()).unwrap();
    p.system_mut().fail_above = 0.5 + 1e-12;
    let u_edge = vec![SVector::<f64, 2>::new(0.5, -0.5); n];
    let (info, allocs) = count(|| {
        p.solve(&x0, InitialGuess::Inputs(&u_edge), Budget::Unlimited)
            .unwrap()
    });
    assert_eq!(info.status, SolveStatus::LineSearchFailed);
    assert_eq!(allocs, 0, "failed line search allocated");
    p.system_mut().fail_above = f64::INFINITY;

    // Crane VI: optimizer solves and controller steps.
    let dt = 0.1;
    let vi = CraneVI::new(PlanarCrane::SEED, dt).unwrap();
    let (qc, rc) = crane_weights();
    let n = 20;
    let (xref, uref) = crane_lateral_reference(|t| 0.2 * (0.5 * t).sin(), dt, 80, 80);
    let cfg = RhcConfig {
        horizon: n,
        budget: Some(Duration::from_millis(50)),
        settings: Settings {
            tolerance: 1e-6,
            ..Settings::default()
        },
        ..RhcConfig::default()
    };
    let mut ctrl = RecedingHorizonController::new(vi, qc, rc, qc, cfg).unwrap();
    let (total, x, _) = closed_loop_allocations(&mut ctrl, &xref, &uref, 20, |x, u, _| {
        vi.step_from_guess(
            x,
            u,
            &x.fixed_rows::<2>(0).into_owned(),
            &SVector::zeros(),
            &mut Default::default(),
        )
        .unwrap()
    });
    assert_eq!(total, 0, "controller steps allocated");
    // The degraded paths: a prediction that fails (u_now jumps 50 m: the plan's next
    // input), then a 30 m window (the reference rollout fails, the hold is optimized).
    let far = SVector::<f64, 8>::from_column_slice(&[30.0, 0.0, 30.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let xfar = vec![far; n + 1];
    let ufar = vec![SVector::<f64, 2>::new(30.0, 1.0); n];
    let jump = SVector::<f64, 2>::new(50.0, 1.0);
    let ((), allocs) = count(|| {
        let un = ctrl.step(&x, &xfar, &ufar, Some(&jump)).unwrap();
        assert_eq!(
            ctrl.last_fallback(),
            Some(Fallback::ShiftedPlan(FallbackCause::Prediction))
        );
        // The next start is cold, from the reference rollout, which fails.
        ctrl.step(&x, &xfar, &ufar, Some(&un)).unwrap();
        assert_eq!(ctrl.last_fallback(), Some(Fallback::OptimizedFromHold));
    });
    assert_eq!(allocs, 0, "fallback steps allocated");
}

#[test]
fn vi_step_and_derivatives_allocate_nothing() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let x = SVector::<f64, 8>::from_column_slice(&[0.3, 0.05, 0.1, 0.97, 0.06, 0.02, 0.2, -0.1]);
    let u = SVector::<f64, 2>::new(0.12, 0.96);
    let z = SVector::<f64, 8>::repeat(0.5);
    let mut data = MidpointStageData::default();
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SMatrix::<f64, 8, 2>::zeros();
    let mut fxx = SMatrix::<f64, 8, 8>::zeros();
    let mut fxu = SMatrix::<f64, 8, 2>::zeros();
    let mut fuu = SMatrix::<f64, 2, 2>::zeros();
    let ((), allocs) = count(|| {
        for _ in 0..100 {
            let xn = vi.step(&x, &u, &mut data).unwrap();
            vi.linearize(&x, &u, &data, &mut a, &mut b).unwrap();
            vi.second_order(&x, &u, &data, &z, &mut fxx, &mut fxu, &mut fuu)
                .unwrap();
            std::hint::black_box((&xn, &a, &b, &fxx, &fxu, &fuu));
        }
        // Failure paths do not allocate either.
        let far = SVector::<f64, 2>::new(5.0, 1.0);
        assert!(vi.step(&x, &far, &mut data).is_err());
    });
    assert_eq!(allocs, 0, "heap allocations in the VI hot path");
}

#[test]
fn controller_steps_under_limits_allocate_nothing() {
    let dt = 0.1;
    let vi = CraneVI::new(PlanarCrane::SEED, dt).unwrap();
    let (qc, rc) = crane_weights();
    let n = 20;
    // The rail reference swings ±0.2 m against a ±0.15 m box: the limits bind.
    let (xref, uref) = crane_lateral_reference(|t| 0.2 * (0.5 * t).sin(), dt, 80, 80);
    let mut xl = SVector::<f64, 8>::repeat(f64::NEG_INFINITY);
    xl[1] = -0.1;
    let limits = Limits::new(
        Some(SVector::<f64, 2>::new(-0.15, 0.9)),
        Some(SVector::<f64, 2>::new(0.15, 1.1)),
        Some(SVector::<f64, 2>::new(1.0, 1.0)),
        Some(xl),
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&vi))
    .unwrap();
    let cfg = RhcConfig {
        horizon: n,
        budget: Some(Duration::from_millis(50)),
        ..RhcConfig::default()
    };
    let mut ctrl = RecedingHorizonController::new(vi, qc, rc, qc, cfg).unwrap();
    ctrl.set_limits(Some(limits)).unwrap();
    let (total, _, _) = closed_loop_allocations(&mut ctrl, &xref, &uref, 20, |x, u, un| {
        let xn = vi.step(x, u, &mut Default::default()).unwrap();
        assert_eq!(limits.input_violation(&xn, un), 0.0);
        xn
    });
    assert_eq!(total, 0, "controller steps under limits allocated");
}
