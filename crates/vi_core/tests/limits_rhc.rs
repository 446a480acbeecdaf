//! The receding-horizon controller keeps the limits across periods (issue 10): on the crane
//! following the 30 Hz reference of `tests/data/window_opt.json` (rail to −0.48 m) with a
//! rail box of ±0.3 m, a string range and a rate limit, every input it returns satisfies
//! the input limits from the state it is applied in (the plant is the VI itself), warm
//! started or not.
mod common;

use common::data::{load, vecn, vecs};
use common::max_diff;
use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::limits::{BarrierSchedule, KinematicMap, Limits};
use vi_core::pronto::{Budget, InitialGuess, Pronto, Settings, SolveStatus};
use vi_core::rhc::{RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

type V8 = SVector<f64, 8>;
type V2 = SVector<f64, 2>;

/// The 30 Hz window of `tests/data/window_opt.json` (`w30_N60`, the rail to −0.48 m): its
/// weights, references and start, and the seed crane at its rate.
struct Case {
    q: SMatrix<f64, 8, 8>,
    r: SMatrix<f64, 2, 2>,
    xr: Vec<V8>,
    ur: Vec<V2>,
    x0: V8,
    vi: CraneVI,
}

fn case() -> Case {
    let d = load("window_opt.json");
    let c = d["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "w30_N60")
        .unwrap();
    Case {
        q: SMatrix::from_diagonal(&vecn::<8>(&d["Q_diag"])),
        r: SMatrix::from_diagonal(&vecn::<2>(&d["R_diag"])),
        xr: vecs(&c["Xref"]),
        ur: vecs(&c["Uref"]),
        x0: vecn(&c["X0"]),
        vi: CraneVI::new(PlanarCrane::SEED, c["dt"].as_f64().unwrap()).unwrap(),
    }
}

/// The rail in ±`rail` m, the string in [0.95, `string_max`] m, rates 1.0 m/s (rail) and
/// 0.5 m/s (string).
fn rail_string_rate(vi: &CraneVI, rail: f64, string_max: f64) -> Limits<8, 2> {
    Limits::new(
        Some(V2::new(-rail, 0.95)),
        Some(V2::new(rail, string_max)),
        Some(V2::new(1.0, 0.5)),
        None,
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(vi))
    .unwrap()
}

#[test]
fn every_returned_input_satisfies_the_limits() {
    let Case {
        q,
        r,
        xr,
        ur,
        x0,
        vi,
    } = case();
    let n = 20;
    let limits = rail_string_rate(&vi, 0.3, 1.05);
    for warm in [true, false] {
        let cfg = RhcConfig {
            horizon: n,
            budget: None,
            warm_start: warm,
            settings: Settings::default(),
            ..RhcConfig::default()
        };
        let mut ctrl = RecedingHorizonController::new(vi, q, r, q, cfg).unwrap();
        ctrl.set_limits(Some(limits)).unwrap();
        let mut x = x0;
        let mut u = ur[0];
        let mut d = Default::default();
        let mut rail_min = f64::INFINITY;
        for k in 0..ur.len() - n - 1 {
            let u_next = ctrl
                .step(&x, &xr[k + 1..k + 2 + n], &ur[k + 1..k + 1 + n], Some(&u))
                .unwrap();
            x = vi.step(&x, &u, &mut d).unwrap();
            assert_eq!(
                limits.input_violation(&x, &u_next),
                0.0,
                "period {k}: {u_next:?}"
            );
            assert!(ctrl.last_fallback().is_none(), "period {k}");
            rail_min = rail_min.min(u_next[0]);
            u = u_next;
        }
        // The rail limit binds: the plan goes to it and no further.
        assert!(rail_min < -0.29 && rail_min > -0.3, "{rail_min}");
    }
}

/// The warm barrier (issue 10): a warm-started controller under limits starts each
/// period's barrier continuation at the weight the previous period ended at instead of
/// running the whole schedule again. Over 30 periods with the rail, string and rate limits
/// binding, each of its solves reaches the optimum of an independent cold solve of the
/// same window (same predicted state, same references, the reference rollout as the start
/// and the full continuation): the same cost to 1e-7 relative and the same inputs to 1e-6,
/// with every input inside its limits.
#[test]
fn the_warm_barrier_reaches_the_optimum_of_the_full_continuation() {
    let Case {
        q,
        r,
        xr,
        ur,
        x0,
        vi,
    } = case();
    let n = 20;
    let limits = rail_string_rate(&vi, 0.2, 1.02);
    let settings = Settings {
        tolerance: 1e-10,
        max_iterations: 500,
        ..Settings::default()
    };
    let cfg = RhcConfig {
        horizon: n,
        budget: None,
        warm_start: true,
        settings: settings.clone(),
        ..RhcConfig::default()
    };
    let mut ctrl = RecedingHorizonController::new(vi, q, r, q, cfg).unwrap();
    ctrl.set_limits(Some(limits)).unwrap();
    let mut cold = Pronto::new(vi, TrackingCost::new(q, r, q, n).unwrap(), settings).unwrap();
    cold.set_limits(Some(limits)).unwrap();
    let full = BarrierSchedule::default();
    let mut x = x0;
    let mut u = ur[0];
    let mut sd = Default::default();
    let (mut worst_cost, mut worst_u) = (0.0f64, 0.0f64);
    let (mut warm_dirs, mut cold_dirs, mut bound) = (0, 0, 0);
    for k in 0..30 {
        let (xw, uw) = (&xr[k + 1..k + 2 + n], &ur[k + 1..k + 1 + n]);
        let u_next = ctrl.step(&x, xw, uw, Some(&u)).unwrap();
        let info = *ctrl.last_solution().unwrap();
        assert_eq!(info.status, SolveStatus::Converged, "period {k}: {info:?}");
        assert!(ctrl.last_fallback().is_none(), "period {k}");
        let p = ctrl.optimizer();
        assert_eq!(p.barrier_weight(), full.final_weight);
        if k > 0 {
            assert!(!ctrl.last_start_was_cold(), "period {k}");
            warm_dirs += info.directions;
        }
        // The independent cold solve from the same predicted state.
        let x_pred = *ctrl.predicted_state();
        cold.set_reference(xw, uw).unwrap();
        let ci = cold
            .solve(&x_pred, InitialGuess::Inputs(uw), Budget::Unlimited)
            .unwrap();
        assert_eq!(ci.status, SolveStatus::Converged, "period {k}: {ci:?}");
        if k > 0 {
            cold_dirs += ci.directions;
        }
        worst_cost = worst_cost.max((info.cost - ci.cost).abs() / ci.cost);
        worst_u = worst_u.max(max_diff(p.u(), cold.u()));
        for (j, (xs, us)) in p.x().iter().zip(p.u()).enumerate() {
            assert_eq!(limits.input_violation(xs, us), 0.0, "period {k} stage {j}");
        }
        // How many plans press on a limit (within 1e-3 of a bound).
        if p.u()
            .iter()
            .any(|us| (us[0].abs() > 0.2 - 1e-3) || us[1] < 0.95 + 1e-3 || us[1] > 1.02 - 1e-3)
        {
            bound += 1;
        }
        x = vi.step(&x, &u, &mut sd).unwrap();
        assert_eq!(limits.input_violation(&x, &u_next), 0.0, "period {k}");
        u = u_next;
    }
    eprintln!(
        "warm barrier: worst relative cost {worst_cost:e}, worst |dU| {worst_u:e}, \
         directions warm {warm_dirs} cold {cold_dirs}, plans at a limit {bound}/30"
    );
    assert!(bound >= 10, "the limits must bind: {bound}");
    assert!(worst_cost < 1e-7, "{worst_cost:e}");
    assert!(worst_u < 1e-6, "{worst_u:e}");
    // The point of the warm barrier: fewer directions than the full continuation.
    assert!(warm_dirs < cold_dirs, "{warm_dirs} vs {cold_dirs}");
}

/// A controller restored from a snapshot continues the barrier continuation where the
/// original would (its next step is the same, bit for bit).
#[test]
fn a_restored_controller_keeps_the_warm_barrier() {
    let Case {
        q,
        r,
        xr,
        ur,
        x0,
        vi,
    } = case();
    let n = 20;
    let limits = Limits::new(
        Some(V2::new(-0.3, 0.95)),
        Some(V2::new(0.3, 1.05)),
        None,
        None,
        None,
    )
    .unwrap();
    let cfg = RhcConfig {
        horizon: n,
        budget: None,
        settings: Settings::default(),
        ..RhcConfig::default()
    };
    let mut a = RecedingHorizonController::new(vi, q, r, q, cfg.clone()).unwrap();
    a.set_limits(Some(limits)).unwrap();
    let mut x = x0;
    let mut u = ur[0];
    let mut sd = Default::default();
    for k in 0..25 {
        let u_next = a
            .step(&x, &xr[k + 1..k + 2 + n], &ur[k + 1..k + 1 + n], Some(&u))
            .unwrap();
        x = vi.step(&x, &u, &mut sd).unwrap();
        u = u_next;
    }
    let snap = a.snapshot();
    assert_eq!(snap.barrier_weight, Some(a.optimizer().barrier_weight()));
    let mut b = RecedingHorizonController::new(vi, q, r, q, cfg).unwrap();
    b.set_limits(Some(limits)).unwrap();
    b.restore(&snap).unwrap();
    let (xw, uw) = (&xr[26..27 + n], &ur[26..26 + n]);
    let ua = a.step(&x, xw, uw, Some(&u)).unwrap();
    let ub = b.step(&x, xw, uw, Some(&u)).unwrap();
    assert_eq!(ua, ub);
    assert_eq!(
        a.last_solution().unwrap().cost,
        b.last_solution().unwrap().cost
    );
    assert_eq!(
        a.last_solution().unwrap().directions,
        b.last_solution().unwrap().directions
    );
    // A bad weight is refused.
    let mut bad = snap.clone();
    bad.barrier_weight = Some(-1.0);
    assert!(b.restore(&bad).is_err());
}
