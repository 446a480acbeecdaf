//! Hardening: documented size limits are refused before anything is allocated, budgets
//! never overflow, and a controller's warm-start state survives snapshot/restore bit for
//! bit (the Python bindings pickle it this way).

mod common;

use common::{PendulumChain, reference};
use nalgebra::SMatrix;
use vi_core::InputError;
use vi_core::cost::{MAX_HORIZON, TrackingCost, try_vec};
use vi_core::pronto::{Budget, MAX_ITERATIONS, MAX_WORKSPACE_BYTES, Pronto, Settings};
use vi_core::rhc::{RecedingHorizonController, RhcConfig};

const NX: usize = 8;
const NU: usize = 2;
type Sys = PendulumChain<NX, NU>;
const H: f64 = 0.05;

fn weights() -> (SMatrix<f64, NX, NX>, SMatrix<f64, NU, NU>) {
    (
        SMatrix::<f64, NX, NX>::identity() * 5.0,
        SMatrix::identity() * 0.1,
    )
}

#[test]
fn absurd_horizons_and_caps_are_refused_by_name() {
    let (q, r) = weights();
    for n in [MAX_HORIZON + 1, 1_000_000_000, usize::MAX] {
        match TrackingCost::new(q, r, q, n) {
            Err(InputError::TooLarge { name, limit, got }) => {
                assert_eq!((name, limit, got), ("horizon", MAX_HORIZON, n));
            }
            other => panic!("{n}: {other:?}"),
        }
    }
    let cost = TrackingCost::new(q, r, q, 4).unwrap();
    for m in [MAX_ITERATIONS + 1, 1 << 62, usize::MAX] {
        let s = Settings::<NX, NU> {
            max_iterations: m,
            ..Settings::default()
        };
        match Pronto::new(Sys::new(H), cost.clone(), s) {
            Err(InputError::Invalid { name, .. }) => assert_eq!(name, "max_iterations"),
            Err(e) => panic!("{m}: {e:?}"),
            Ok(_) => panic!("{m}: accepted"),
        }
    }
    // At the cap the history is reserved (about 50 MB), not refused.
    let s = Settings::<NX, NU> {
        max_iterations: MAX_ITERATIONS,
        ..Settings::default()
    };
    assert!(Pronto::new(Sys::new(H), cost, s).is_ok());
    // The horizon cap keeps the crane-sized workspace within the byte budget.
    const { assert!(MAX_HORIZON * 2048 < MAX_WORKSPACE_BYTES) };
}

#[test]
fn allocation_failure_is_an_error_not_an_abort() {
    match try_vec("horizon", usize::MAX / 8, 0u64) {
        Err(InputError::OutOfMemory { name, bytes }) => {
            assert_eq!(name, "horizon");
            assert!(bytes > 1 << 60);
        }
        other => panic!("{:?}", other.map(|v| v.len())),
    }
    assert_eq!(try_vec("x", 3, 7u8).unwrap(), vec![7, 7, 7]);
}

#[test]
fn budgets_from_absurd_seconds_are_refused() {
    for s in [1.85e19, 1e300, f64::INFINITY, f64::NAN, -0.5, 1.000_001e9] {
        assert_eq!(Budget::from_secs(Some(s)), None, "{s}");
    }
    assert!(Budget::from_secs(Some(1e9)).is_some());
}

#[test]
fn controller_snapshot_restores_the_next_step_bit_for_bit() {
    let n = 12;
    let (q, r) = weights();
    let (xr, ur) = reference::<NX, NU>(80, H);
    let config = RhcConfig {
        horizon: n,
        budget: None,
        warm_start: true,
        settings: Settings {
            tolerance: 1e-12,
            max_iterations: 3,
            ..Settings::default()
        },
        ..RhcConfig::default()
    };
    let mut a = RecedingHorizonController::new(Sys::new(H), q, r, q, config.clone()).unwrap();
    let sys = Sys::new(H);
    let mut x = xr[0];
    let mut u = ur[0];
    let win = |k: usize| (&xr[k + 1..k + 2 + n], &ur[k + 1..k + 1 + n]);
    for k in 0..4 {
        let (xw, uw) = win(k);
        let un = a.step(&x, xw, uw, Some(&u)).unwrap();
        x = vi_core::DiscreteSystem::step(&sys, &x, &u, &mut Default::default()).unwrap();
        u = un;
    }
    assert!(!a.last_start_was_cold());
    let snap = a.snapshot();
    let mut b = RecedingHorizonController::new(Sys::new(H), q, r, q, a.config()).unwrap();
    assert_eq!(a.config(), config);
    b.restore(&snap).unwrap();
    assert_eq!(b.snapshot(), snap);
    // A controller without the state takes a different (cold) step.
    let mut cold = RecedingHorizonController::new(Sys::new(H), q, r, q, config).unwrap();
    for k in 4..8 {
        let (xw, uw) = win(k);
        let ua = a.step(&x, xw, uw, None).unwrap();
        let ub = b.step(&x, xw, uw, None).unwrap();
        assert_eq!(ua, ub, "step {k}");
        assert_eq!(a.optimizer().x(), b.optimizer().x());
        assert_eq!(a.optimizer().gains(), b.optimizer().gains());
        if k == 4 {
            let uc = cold.step(&x, xw, uw, Some(&u)).unwrap();
            assert_ne!(uc, ua);
        }
        x = vi_core::DiscreteSystem::step(&sys, &x, &u, &mut Default::default()).unwrap();
        u = ua;
    }
    // A state of another horizon is refused and leaves the controller unchanged.
    let mut short = RecedingHorizonController::new(
        Sys::new(H),
        q,
        r,
        q,
        RhcConfig {
            horizon: n - 1,
            ..a.config()
        },
    )
    .unwrap();
    let before = short.snapshot();
    assert!(matches!(
        short.restore(&a.snapshot()),
        Err(InputError::Dimension { .. })
    ));
    assert_eq!(short.snapshot(), before);
}

#[test]
fn a_cancellation_hook_stops_the_riccati_loops_and_the_solve() {
    use vi_core::cancel::with_hook;
    use vi_core::error::LqrError;
    use vi_core::lqr::{dare, tv_lqr};
    use vi_core::pronto::{InitialGuess, SolveStatus};
    let n = 1000;
    let a = vec![SMatrix::<f64, NX, NX>::identity(); n];
    let b = vec![SMatrix::<f64, NX, NU>::zeros(); n];
    let (q, r) = weights();
    let mut k = vec![SMatrix::zeros(); n];
    let mut p = vec![SMatrix::zeros(); n + 1];
    assert!(tv_lqr(&a, &b, &q, &r, &q, &mut k, &mut p).is_ok());
    let stop = || true;
    assert_eq!(
        with_hook(stop, || tv_lqr(&a, &b, &q, &r, &q, &mut k, &mut p)),
        Err(LqrError::Interrupted)
    );
    assert_eq!(
        with_hook(stop, || dare(&a[0], &b[0], &q, &r, 1e-12, 10)).map(|s| s.iterations),
        Err(LqrError::Interrupted)
    );
    // The optimizer ends the solve after the interrupted direction, with a feasible iterate.
    let (xr, ur) = reference::<NX, NU>(n + 1, H);
    let mut cost = TrackingCost::new(q, r, q, n).unwrap();
    cost.set_reference(&xr[..=n], &ur[..n]).unwrap();
    let mut pr = Pronto::new(Sys::new(H), cost, Settings::default()).unwrap();
    let info = with_hook(stop, || {
        pr.solve(&xr[0], InitialGuess::Inputs(&ur[..n]), Budget::Unlimited)
    })
    .unwrap();
    assert_eq!(info.status, SolveStatus::LineSearchFailed);
    assert_eq!((info.iterations, info.has_gains), (0, false));
    assert_eq!(pr.x().len(), n + 1);
}
