//! The optimizer under limits (issue 10) on the crane windows of `tests/data/window_opt.json`,
//! where the reference's rail position reaches −0.48 m and its string 1.076 m: a rail box
//! of −0.42 m, a string range and a rate limit bind. Checked against independent facts:
//! a fresh rollout of each returned input sequence, the limits themselves, the KKT
//! conditions of the constrained discrete problem with the tracking gradient computed by
//! the adjoint of `linearize`, and the unconstrained solve when the limits do not bind.
mod common;

use std::time::Duration;

use common::data::{load, vecn, vecs};
use common::{max_diff, reroll};
use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::limits::{BarrierSchedule, KinematicMap, Limits};
use vi_core::pronto::{
    Budget, FakeClock, InitialGuess, Method, Pronto, ProntoError, Settings, SolveStatus,
};
use vi_core::{CraneVI, DiscreteSystem, InputError, PlanarCrane};

type V8 = SVector<f64, 8>;
type V2 = SVector<f64, 2>;

struct Window {
    vi: CraneVI,
    x0: V8,
    cost: TrackingCost<8, 2>,
    uinit: Vec<V2>,
}

fn window(name: &str) -> Window {
    let d = load("window_opt.json");
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&vecn::<8>(&d["Q_diag"]));
    let r = SMatrix::<f64, 2, 2>::from_diagonal(&vecn::<2>(&d["R_diag"]));
    let c = d["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap();
    let uref: Vec<V2> = vecs(&c["Uref"]);
    let mut cost = TrackingCost::new(q, r, q, uref.len()).unwrap();
    cost.set_reference(&vecs(&c["Xref"]), &uref).unwrap();
    Window {
        vi: CraneVI::new(PlanarCrane::SEED, c["dt"].as_f64().unwrap()).unwrap(),
        x0: vecn(&c["X0"]),
        cost,
        uinit: vecs(&c["U_init"]),
    }
}

fn settings(max_iterations: usize) -> Settings<8, 2> {
    Settings {
        max_iterations,
        first_method: Method::Steepest,
        first_method_iterations: 1,
        method: Method::Newton,
        ..Settings::default()
    }
}

/// Rail `xr ≥ −0.42`, string `r ∈ [0.9, 1.05]`.
fn box_limits() -> Limits<8, 2> {
    Limits::new(
        Some(V2::new(-0.42, 0.9)),
        Some(V2::new(0.42, 1.05)),
        None,
        None,
        None,
    )
    .unwrap()
}

/// Box, a rate limit of 0.6 m/s on both drives and a floor under the mass.
fn all_limits(w: &Window) -> Limits<8, 2> {
    let mut xl = V8::repeat(f64::NEG_INFINITY);
    xl[1] = -0.06;
    Limits::new(
        Some(V2::new(-0.42, 0.9)),
        Some(V2::new(0.42, 1.05)),
        Some(V2::new(0.6, 0.6)),
        Some(xl),
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&w.vi))
    .unwrap()
}

fn optimizer(w: &Window, limits: Option<Limits<8, 2>>, it: usize) -> Pronto<CraneVI, 8, 2> {
    let mut p = Pronto::new(w.vi, w.cost.clone(), settings(it)).unwrap();
    p.set_limits(limits).unwrap();
    p
}

/// The trajectory is a rollout of its inputs and satisfies `limits` (inputs always).
fn assert_feasible(w: &Window, l: &Limits<8, 2>, xs: &[V8], us: &[V2], states: bool) {
    let xr = reroll(&w.vi, &w.x0, us);
    assert!(
        max_diff(&xr, xs) < 1e-9,
        "not a trajectory: {}",
        max_diff(&xr, xs)
    );
    for k in 0..us.len() {
        assert_eq!(
            l.input_violation(&xs[k], &us[k]),
            0.0,
            "input limits at stage {k}"
        );
    }
    if states {
        assert_eq!(l.max_violation(xs, us), 0.0);
    }
}

#[test]
fn every_iterate_is_a_trajectory_inside_the_limits() {
    let w = window("w10_N20");
    for limits in [box_limits(), all_limits(&w)] {
        let mut last = f64::INFINITY;
        for it in 1..=8 {
            let mut p = optimizer(&w, Some(limits), it);
            let info = p
                .solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
                .unwrap();
            assert_feasible(&w, &limits, p.x(), p.u(), true);
            assert_eq!(p.max_violation(), 0.0);
            // The tracking cost is reported without barrier terms.
            assert!((info.cost - w.cost.value(p.x(), p.u())).abs() < 1e-12);
            last = info.cost;
        }
        assert!(last.is_finite());
    }
}

/// `∇_U J` of the tracking cost along a trajectory by the adjoint of the linearization.
fn tracking_gradient(w: &Window, xs: &[V8], us: &[V2]) -> Vec<V2> {
    let n = us.len();
    let mut lam = w.cost.terminal_gradient(&xs[n]);
    let mut g = vec![V2::zeros(); n];
    let mut d = Default::default();
    let (mut a, mut b) = (SMatrix::<f64, 8, 8>::zeros(), SMatrix::<f64, 8, 2>::zeros());
    for k in (0..n).rev() {
        w.vi.step(&xs[k], &us[k], &mut d).unwrap();
        w.vi.linearize(&xs[k], &us[k], &d, &mut a, &mut b).unwrap();
        let (lx, lu) = w.cost.stage_gradient(k, &xs[k], &us[k]);
        g[k] = lu + b.transpose() * lam;
        lam = lx + a.transpose() * lam;
    }
    g
}

/// KKT residuals of the box-constrained solve ending at barrier weight `final_weight`:
/// `(active bounds, max |∇J| on free inputs, worst multiplier of the wrong sign, scale)`.
fn kkt(final_weight: f64) -> (usize, f64, f64, f64) {
    let w = window("w10_N20");
    let l = box_limits();
    let g0 = tracking_gradient(&w, &reroll(&w.vi, &w.x0, &w.uinit), &w.uinit);
    let scale = g0.iter().map(|g| g.amax()).fold(0.0, f64::max);
    let mut p = optimizer(&w, Some(l), 200);
    p.set_barrier_schedule(BarrierSchedule {
        final_weight,
        ..BarrierSchedule::default()
    })
    .unwrap();
    let info = p
        .solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.status, SolveStatus::Converged, "{info:?}");
    let g = tracking_gradient(&w, p.x(), p.u());
    let (mut active, mut worst_free, mut worst_sign) = (0, 0.0f64, 0.0f64);
    for (u, g) in p.u().iter().zip(&g) {
        for i in 0..2 {
            if u[i] - l.u_lower()[i] < 1e-3 {
                // Active lower bound: its multiplier g_i must be ≥ 0.
                active += 1;
                worst_sign = worst_sign.max(-g[i]);
            } else if l.u_upper()[i] - u[i] < 1e-3 {
                active += 1;
                worst_sign = worst_sign.max(g[i]);
            } else {
                worst_free = worst_free.max(g[i].abs());
            }
        }
    }
    eprintln!(
        "mu {final_weight:e}: cost {} active {active} free |g| {worst_free:e} sign {worst_sign:e} scale {scale:e}",
        info.cost
    );
    (active, worst_free, worst_sign, scale)
}

#[test]
fn the_box_constrained_optimum_satisfies_kkt() {
    let (active, free, sign, scale) = kkt(1e-6);
    assert!(active > 0, "the limits must bind in this window");
    assert!(free < 1e-3 * scale, "projected gradient {free:e}");
    assert!(sign < 1e-6 * scale, "multiplier sign {sign:e}");
    // The residual shrinks with the barrier weight.
    let (_, free_coarse, _, _) = kkt(1e-3);
    assert!(free < 0.5 * free_coarse, "{free:e} vs {free_coarse:e}");
}

#[test]
fn limits_that_do_not_bind_give_the_unconstrained_optimum() {
    let w = window("w10_N20");
    let wide = Limits::new(
        Some(V2::new(-5.0, 0.2)),
        Some(V2::new(5.0, 5.0)),
        Some(V2::new(50.0, 50.0)),
        None,
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&w.vi))
    .unwrap();
    let mut free = optimizer(&w, None, 200);
    let a = free
        .solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
        .unwrap();
    let mut lim = optimizer(&w, Some(wide), 200);
    let b = lim
        .solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(b.status, SolveStatus::Converged);
    let du = max_diff(free.u(), lim.u());
    eprintln!("costs {} {} |dU| {du:e}", a.cost, b.cost);
    assert!(du < 1e-4, "{du:e}");
    assert!((a.cost - b.cost).abs() < 1e-6 * a.cost);
}

#[test]
fn anytime_under_limits_every_status_keeps_the_limits() {
    let w = window("w10_N20");
    let l = all_limits(&w);
    let mut seen = Vec::new();
    let cases: [(usize, Option<u64>, f64, usize); 5] = [
        (50, Some(0), 1e-5, 30),
        (50, Some(40), 1e-5, 30),
        (3, None, 1e-5, 30),
        (500, None, 1e-5, 30),
        (50, None, 0.999, 1),
    ];
    for (it, ticks, alpha, steps) in cases {
        let clock = FakeClock::new(Duration::from_millis(1));
        let s = Settings {
            armijo_alpha: alpha,
            armijo_max_steps: steps,
            ..settings(it)
        };
        let mut p = Pronto::with_clock(w.vi, w.cost.clone(), s, clock).unwrap();
        p.set_limits(Some(l)).unwrap();
        let budget = match ticks {
            Some(t) => Budget::Time(Duration::from_millis(t)),
            None => Budget::Unlimited,
        };
        let info = p
            .solve(&w.x0, InitialGuess::Inputs(&w.uinit), budget)
            .unwrap();
        assert_feasible(&w, &l, p.x(), p.u(), true);
        seen.push(info.status);
    }
    for st in [
        SolveStatus::TimeLimit,
        SolveStatus::MaxIterations,
        SolveStatus::Converged,
        SolveStatus::LineSearchFailed,
    ] {
        assert!(seen.contains(&st), "{st:?} not reached: {seen:?}");
    }
}

#[test]
fn a_start_outside_the_state_limits_keeps_the_inputs_hard_and_reports_it() {
    let w = window("w10_N20");
    let mut xl = V8::repeat(f64::NEG_INFINITY);
    xl[1] = 0.5; // the mass hangs at y ≈ 0: the floor is above it
    let l = Limits::new(Some(V2::new(-0.42, 0.9)), None, None, Some(xl), None).unwrap();
    let mut p = optimizer(&w, Some(l), 20);
    p.solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
        .unwrap();
    assert_feasible(&w, &l, p.x(), p.u(), false);
    assert!(p.max_violation() >= 0.5 - 1e-12, "{}", p.max_violation());
}

#[test]
fn bad_limits_are_errors_naming_the_argument() {
    let name = |e: InputError| match e {
        InputError::Invalid { name, .. } => name,
        InputError::NonFinite(name) => name,
        e => panic!("{e:?}"),
    };
    let lo = Some(V2::new(0.0, 1.0));
    let hi = Some(V2::new(1.0, 0.5));
    let err = |r: Result<Limits<8, 2>, InputError>| name(r.unwrap_err());
    assert_eq!(err(Limits::new(lo, hi, None, None, None)), "u_lower");
    assert_eq!(
        err(Limits::new(
            Some(V2::new(f64::NAN, 0.0)),
            None,
            None,
            None,
            None
        )),
        "u_lower"
    );
    assert_eq!(
        err(Limits::new(
            None,
            Some(V2::new(f64::NEG_INFINITY, 0.0)),
            None,
            None,
            None
        )),
        "u_upper"
    );
    for r in [0.0, -1.0, f64::NAN] {
        assert_eq!(
            err(Limits::new(None, None, Some(V2::new(1.0, r)), None, None)),
            "rate_max"
        );
    }
    let mut x = V8::zeros();
    x[3] = f64::NAN;
    assert_eq!(err(Limits::new(None, None, None, Some(x), None)), "x_lower");
    assert_eq!(
        err(Limits::new(
            None,
            None,
            None,
            Some(V8::repeat(1.0)),
            Some(V8::zeros())
        )),
        "x_lower"
    );

    let w = window("w10_N20");
    let solve_err = |l: Limits<8, 2>| {
        let mut p = optimizer(&w, Some(l), 5);
        match p.solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited) {
            Err(ProntoError::Input(e)) => name(e),
            other => panic!("{other:?}"),
        }
    };
    // A rate limit needs the system's kinematic map.
    let rate = Limits::new(None, None, Some(V2::new(1.0, 1.0)), None, None).unwrap();
    assert_eq!(solve_err(rate), "rate_max");
    // The rail box starts at 0.5 m, but x0's rail is at 0 and moves at most 1 m/s · 0.1 s.
    let far = Limits::new(
        Some(V2::new(0.5, 0.5)),
        None,
        Some(V2::new(1.0, 1.0)),
        None,
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&w.vi))
    .unwrap();
    assert_eq!(solve_err(far), "u_lower");
}

/// `set_warm_barrier` starts one solve's continuation at the given weight: from the
/// converged box-constrained optimum, a solve started at the last weight converges at its
/// first direction with the same answer, and the next solve (without it) runs the full
/// schedule again.
#[test]
fn a_warm_barrier_starts_one_solve_at_the_given_weight() {
    let w = window("w10_N20");
    let l = box_limits();
    let mut p = optimizer(&w, Some(l), 200);
    let full = BarrierSchedule::default();
    let a = p
        .solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
        .unwrap();
    assert_eq!(a.status, SolveStatus::Converged);
    assert_eq!(p.barrier_weight(), full.final_weight);
    let u_a = p.u().to_vec();
    p.set_warm_barrier(Some(p.barrier_weight()));
    let b = p
        .solve(
            &w.x0,
            InitialGuess::Previous { shift: 0 },
            Budget::Unlimited,
        )
        .unwrap();
    assert_eq!(b.status, SolveStatus::Converged);
    assert!(b.directions <= 2, "{b:?}");
    assert!(max_diff(&u_a, p.u()) < 1e-6);
    assert!((a.cost - b.cost).abs() < 1e-9 * a.cost);
    // One solve only: the next one runs every weight of the schedule (a direction that
    // converges per weight at least).
    let c = p
        .solve(
            &w.x0,
            InitialGuess::Previous { shift: 0 },
            Budget::Unlimited,
        )
        .unwrap();
    assert_eq!(c.status, SolveStatus::Converged);
    assert!(c.directions > full.reductions(), "{c:?}");
    assert_eq!(p.barrier_weight(), full.final_weight);
    // Without limits the weight is NaN.
    let mut free = optimizer(&w, None, 50);
    free.solve(&w.x0, InitialGuess::Inputs(&w.uinit), Budget::Unlimited)
        .unwrap();
    assert!(free.barrier_weight().is_nan());
}
