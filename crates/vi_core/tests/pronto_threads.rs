//! Worker threads (issue 15): any `threads` gives bit-identical solves and controller
//! steps, and the chunked, pipelined newton direction equals the direction assembled
//! independently from the public kernels (`linearize`, `tv_lqr_gains`, `second_order`,
//! `solve_tv_lq`, `lq_forward`) at the same iterate, on horizons of several chunks.
mod common;

use std::f64::consts::PI;

use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::limits::{KinematicMap, Limits};
use vi_core::lqr::{LqProblem, lq_forward, solve_tv_lq, tv_lqr_gains};
use vi_core::parallel::{MAX_THREADS, PARALLEL_MIN_STAGES, StagePool};
use vi_core::pronto::{Budget, InitialGuess, Method, Pronto, Settings, SolveStatus, rollout};
use vi_core::rhc::{RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, InputError, MidpointStageData, PlanarCrane};

type X = SVector<f64, 8>;
type U = SVector<f64, 2>;

const DT: f64 = 1.0 / 30.0;

/// A superellipse-like closed path (period 7 s, not the benchmark's).
fn x_ref(i: usize) -> X {
    let th = 2.0 * PI * i as f64 * DT / 7.0;
    let (xm, ym) = (0.4 * th.cos(), -0.1 + 0.08 * (2.0 * th).sin());
    X::from_column_slice(&[xm, ym, xm, 1.0 - ym, 0.0, 0.0, 0.0, 0.0])
}

fn u_ref(i: usize) -> U {
    let x = x_ref(i + 1);
    U::new(x[2], x[3])
}

fn weights() -> (SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    (
        SMatrix::from_diagonal(&X::from_column_slice(&[
            15.0, 25.0, 0.2, 0.1, 0.1, 0.3, 1.0, 0.5,
        ])),
        SMatrix::identity() * 0.2,
    )
}

fn cost(n: usize, offset: usize) -> TrackingCost<8, 2> {
    let (q, r) = weights();
    let mut c = TrackingCost::new(q, r, q, n).unwrap();
    let xr: Vec<_> = (offset..=offset + n).map(x_ref).collect();
    let ur: Vec<_> = (offset..offset + n).map(u_ref).collect();
    c.set_reference(&xr, &ur).unwrap();
    c
}

fn vi() -> CraneVI {
    CraneVI::new(PlanarCrane::SEED, DT).unwrap()
}

fn settings(threads: usize, resolve: bool) -> Settings<8, 2> {
    Settings {
        tolerance: 1e-9,
        max_iterations: 30,
        threads,
        resolve_stages: resolve,
        ..Settings::default()
    }
}

/// Everything a solve returns, for exact comparison (the solve time aside), with the last
/// direction's linearizations (with worker threads, most directions take theirs from the
/// workers, who linearized the accepted trial behind its projection).
fn outcome(p: &Pronto<CraneVI, 8, 2>) -> (Vec<X>, Vec<U>, Vec<SMatrix<f64, 2, 8>>, String) {
    let mut info = *p.info().unwrap();
    info.solve_time = Default::default();
    let d = p.last_direction();
    let hist = format!("{info:?} {:?} {:?} {:?}", p.history(), d.a, d.b);
    (p.x().to_vec(), p.u().to_vec(), p.gains().to_vec(), hist)
}

#[test]
fn any_thread_count_gives_the_same_bits() {
    // 517 stages: above the threshold, 9 pipeline chunks, the last one partial.
    let n = 517;
    assert!(n > PARALLEL_MIN_STAGES);
    let ur: Vec<_> = (0..n).map(u_ref).collect();
    let x0 = X::from_column_slice(&[0.35, -0.02, 0.4, 1.0, 0.05, 0.0, 0.0, 0.0]);
    for resolve in [false, true] {
        let mut runs = Vec::new();
        for threads in [1, 2, 3] {
            let mut p = Pronto::new(vi(), cost(n, 0), settings(threads, resolve)).unwrap();
            let info = p
                .solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
                .unwrap();
            assert_eq!(info.status, SolveStatus::Converged, "threads {threads}");
            assert!(info.iterations >= 3);
            // A warm start of the next window as well.
            p.set_reference(
                &(1..=n + 1).map(x_ref).collect::<Vec<_>>(),
                &(1..=n).map(u_ref).collect::<Vec<_>>(),
            )
            .unwrap();
            let first = outcome(&p);
            let x1 = p.x()[1];
            p.solve(&x1, InitialGuess::Previous { shift: 1 }, Budget::Unlimited)
                .unwrap();
            runs.push((first, outcome(&p)));
        }
        assert!(runs[1] == runs[0], "threads 2 vs 1 (resolve {resolve})");
        assert!(runs[2] == runs[0], "threads 3 vs 1 (resolve {resolve})");
    }
}

#[test]
fn threads_with_limits_give_the_same_bits() {
    let n = 400;
    let ur: Vec<_> = (0..n).map(u_ref).collect();
    let x0 = X::from_column_slice(&[0.3, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let limits = Limits::new(
        Some(U::new(-0.36, 0.9)),
        Some(U::new(0.36, 1.2)),
        Some(U::new(0.8, 0.8)),
        None,
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&vi()))
    .unwrap();
    let mut runs = Vec::new();
    for threads in [1, 2, 3] {
        let mut p = Pronto::new(vi(), cost(n, 0), settings(threads, false)).unwrap();
        p.set_limits(Some(limits)).unwrap();
        let info = p
            .solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
            .unwrap();
        assert!(info.iterations >= 3, "threads {threads}: {info:?}");
        // The rail box holds although the reference goes to ±0.4 m.
        assert!(p.u().iter().all(|u| u[0].abs() <= 0.36));
        assert!(ur.iter().any(|u| u[0].abs() > 0.39));
        runs.push(outcome(&p));
    }
    assert!(runs[1] == runs[0] && runs[2] == runs[0]);
}

#[test]
fn controller_steps_are_the_same_for_any_thread_count() {
    let n = 300;
    let (q, r) = weights();
    let plant = vi();
    let mut plans = Vec::new();
    for threads in [1, 2, 3] {
        let cfg = RhcConfig {
            horizon: n,
            budget: None,
            settings: Settings {
                tolerance: 1e-6,
                threads,
                ..Settings::default()
            },
            ..RhcConfig::default()
        };
        let mut ctrl = RecedingHorizonController::new(vi(), q, r, q, cfg).unwrap();
        assert_eq!(ctrl.optimizer().settings().threads, threads);
        let xr: Vec<_> = (0..n + 20).map(x_ref).collect();
        let ur: Vec<_> = (0..n + 20).map(u_ref).collect();
        let mut x = xr[0];
        let mut u = ur[0];
        let mut plan = Vec::new();
        for k in 0..12 {
            let un = ctrl
                .step(&x, &xr[k + 1..k + 2 + n], &ur[k + 1..k + 1 + n], Some(&u))
                .unwrap();
            assert_eq!(ctrl.last_solution().unwrap().status, SolveStatus::Converged);
            plan.push((un, ctrl.optimizer().u().to_vec()));
            x = plant.step(&x, &u, &mut Default::default()).unwrap();
            u = un;
        }
        plans.push(plan);
    }
    assert!(plans[1] == plans[0] && plans[2] == plans[0]);
}

/// The newton direction of a multi-chunk horizon, assembled from the public kernels in one
/// straight pass each, equals the optimizer's chunked (and, with 2 threads, pipelined) one.
#[test]
fn pipelined_newton_direction_equals_the_straight_passes() {
    let n = 333;
    let vi = vi();
    let c = cost(n, 3);
    // An iterate away from the optimum: the reference inputs, perturbed.
    let u0: Vec<U> = (0..n)
        .map(|k| u_ref(k + 3) + U::new(0.02 * (0.1 * k as f64).sin(), 0.01))
        .collect();
    let x0 = x_ref(3);
    let mut x = vec![X::zeros(); n + 1];
    let mut data = vec![MidpointStageData::default(); n];
    rollout(&vi, &x0, &u0, &mut x, &mut data).unwrap();
    // The straight passes.
    let mut a = vec![SMatrix::<f64, 8, 8>::zeros(); n];
    let mut b = vec![SMatrix::<f64, 8, 2>::zeros(); n];
    for k in 0..n {
        vi.linearize(&x[k], &u0[k], &data[k], &mut a[k], &mut b[k])
            .unwrap();
    }
    let (id8, id2) = (
        SMatrix::<f64, 8, 8>::identity(),
        SMatrix::<f64, 2, 2>::identity(),
    );
    let mut kp = vec![SMatrix::<f64, 2, 8>::zeros(); n];
    tv_lqr_gains(&a, &b, &id8, &id2, &id8, &mut kp).unwrap();
    let mut qx = vec![X::zeros(); n + 1];
    let mut ru = vec![U::zeros(); n];
    for k in 0..n {
        (qx[k], ru[k]) = c.stage_gradient(k, &x[k], &u0[k]);
    }
    qx[n] = c.terminal_gradient(&x[n]);
    let mut qxx = vec![*c.qf(); n + 1];
    let mut sxu = vec![SMatrix::<f64, 8, 2>::zeros(); n];
    let mut ruu = vec![SMatrix::<f64, 2, 2>::zeros(); n];
    let mut z = qx[n];
    for k in (0..n).rev() {
        let (mut fxx, mut fuu) = (SMatrix::zeros(), SMatrix::zeros());
        vi.second_order(&x[k], &u0[k], &data[k], &z, &mut fxx, &mut sxu[k], &mut fuu)
            .unwrap();
        qxx[k] = c.q() + fxx;
        ruu[k] = c.r() + fuu;
        z = qx[k] - kp[k].tr_mul(&ru[k]) + (a[k] - b[k] * kp[k]).tr_mul(&z);
    }
    let prob = LqProblem {
        a: &a,
        b: &b,
        q_xx: &qxx,
        s_xu: &sxu,
        r_uu: &ruu,
        q_x: &qx,
        r_u: &ru,
    };
    let mut kl = vec![SMatrix::<f64, 2, 8>::zeros(); n];
    let mut cl = vec![U::zeros(); n];
    solve_tv_lq(&prob, &mut kl, &mut cl).unwrap();
    let mut dx = vec![X::zeros(); n + 1];
    let mut du = vec![U::zeros(); n];
    lq_forward(&a, &b, &kl, &cl, &mut dx, &mut du);
    for threads in [1, 2] {
        let s = Settings {
            first_method: Method::Newton,
            max_iterations: 1,
            ..settings(threads, false)
        };
        let mut p = Pronto::new(vi, c.clone(), s).unwrap();
        p.solve(&x0, InitialGuess::Inputs(&u0), Budget::Unlimited)
            .unwrap();
        assert_eq!(p.history()[0].method, Method::Newton);
        let v = p.last_direction();
        // Same operations in the same order: equal to the last bit.
        assert!(v.a == &a[..] && v.b == &b[..], "linearizations");
        assert!(v.k_proj == &kp[..], "projection gains");
        assert!(v.q_model == &qxx[..] && v.s_model == &sxu[..] && v.r_model == &ruu[..]);
        assert!(v.dx == &dx[..] && v.du == &du[..], "direction");
    }
}

#[test]
fn bad_thread_counts_are_named() {
    for t in [0, MAX_THREADS + 1] {
        let e = Pronto::new(vi(), cost(10, 0), settings(t, false)).err();
        assert!(
            matches!(
                e,
                Some(InputError::Invalid {
                    name: "threads",
                    ..
                })
            ),
            "{t}: {e:?}"
        );
        assert!(matches!(
            StagePool::new(t),
            Err(InputError::Invalid {
                name: "threads",
                ..
            })
        ));
    }
    let mut p = Pronto::new(vi(), cost(10, 0), settings(2, false)).unwrap();
    assert!(p.set_settings(settings(0, false)).is_err());
    assert_eq!(p.settings().threads, 2);
    p.set_settings(settings(3, false)).unwrap();
    assert_eq!(p.settings().threads, 3);
}
