//! A solve and controller steps on worker threads allocate nothing: every thread's
//! allocations are counted. The binary has no test harness (`harness = false` in
//! Cargo.toml): its only threads are `main` and the pool's workers, so nothing else runs
//! meanwhile.
//! The workers and their board are made with the optimizer; a solve's session, its passes
//! and their claims are atomics, a mutex and a condition variable (`parallel.rs`). The
//! single-thread solve is checked the same way in `pronto_alloc`.
mod common;

use std::f64::consts::PI;

use common::alloc::{Counting, count_all_threads};
use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::parallel::PARALLEL_MIN_STAGES;
use vi_core::pronto::{Budget, InitialGuess, Pronto, Settings, SolveStatus};
use vi_core::rhc::{RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

#[global_allocator]
static GLOBAL: Counting = Counting;

type X = SVector<f64, 8>;
type U = SVector<f64, 2>;

const DT: f64 = 0.05;

fn x_ref(i: usize) -> X {
    let th = 2.0 * PI * i as f64 * DT / 9.0;
    let xm = 0.3 * th.sin();
    X::from_column_slice(&[xm, 0.0, xm, 1.0, 0.0, 0.0, 0.0, 0.0])
}

fn u_ref(i: usize) -> U {
    let x = x_ref(i + 1);
    U::new(x[2], x[3])
}

fn main() {
    threaded_solves_and_controller_steps_allocate_nothing();
    println!("pronto_threads_alloc: threaded solves and controller steps allocate nothing: ok");
}

fn threaded_solves_and_controller_steps_allocate_nothing() {
    let n = 3 * PARALLEL_MIN_STAGES / 2;
    let vi = CraneVI::new(PlanarCrane::SEED, DT).unwrap();
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&X::from_column_slice(&[
        20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
    ]));
    let r = SMatrix::<f64, 2, 2>::identity() * 0.1;
    let xr: Vec<_> = (0..n + 40).map(x_ref).collect();
    let ur: Vec<_> = (0..n + 40).map(u_ref).collect();
    let mut c = TrackingCost::new(q, r, q, n).unwrap();
    c.set_reference(&xr[..=n], &ur[..n]).unwrap();
    let s = Settings {
        tolerance: 1e-8,
        threads: 2,
        ..Settings::default()
    };
    let mut p = Pronto::new(vi, c, s.clone()).unwrap();
    let (info, allocs) = count_all_threads(|| {
        p.solve(&xr[0], InitialGuess::Inputs(&ur[..n]), Budget::Unlimited)
            .unwrap()
    });
    assert_eq!(info.status, SolveStatus::Converged);
    assert!(info.directions >= 3);
    assert_eq!(allocs, 0, "threaded solve allocated {allocs} times");
    let (info, allocs) = count_all_threads(|| {
        p.solve(
            &xr[0],
            InitialGuess::Previous { shift: 0 },
            Budget::Unlimited,
        )
        .unwrap()
    });
    assert_eq!(info.status, SolveStatus::Converged);
    assert_eq!(allocs, 0, "threaded warm solve allocated {allocs} times");

    let cfg = RhcConfig {
        horizon: n,
        budget: None,
        settings: Settings {
            tolerance: 1e-6,
            ..s
        },
        ..RhcConfig::default()
    };
    let mut ctrl = RecedingHorizonController::new(vi, q, r, q, cfg).unwrap();
    let mut x = xr[0];
    let mut u = ur[0];
    let mut total = 0;
    let steps = 6;
    for k in 0..steps {
        let (un, allocs) = count_all_threads(|| {
            ctrl.step(&x, &xr[k + 1..k + 2 + n], &ur[k + 1..k + 1 + n], Some(&u))
                .unwrap()
        });
        total += allocs;
        x = vi.step(&x, &u, &mut Default::default()).unwrap();
        u = un;
    }
    assert_eq!(
        total, 0,
        "threaded controller steps allocated {total} times in {steps} steps"
    );
}
