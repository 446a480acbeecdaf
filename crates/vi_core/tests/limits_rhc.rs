//! The receding-horizon controller keeps the limits across periods (issue 10): on the crane
//! following the 30 Hz reference of `tests/data/window_opt.json` (rail to −0.48 m) with a
//! rail box of ±0.3 m, a string range and a rate limit, every input it returns satisfies
//! the input limits from the state it is applied in (the plant is the VI itself), warm
//! started or not.
mod common;

use common::data::{load, vecn, vecs};
use nalgebra::{SMatrix, SVector};
use vi_core::limits::{KinematicMap, Limits};
use vi_core::pronto::Settings;
use vi_core::rhc::{RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

type V8 = SVector<f64, 8>;
type V2 = SVector<f64, 2>;

#[test]
fn every_returned_input_satisfies_the_limits() {
    let d = load("window_opt.json");
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&vecn::<8>(&d["Q_diag"]));
    let r = SMatrix::<f64, 2, 2>::from_diagonal(&vecn::<2>(&d["R_diag"]));
    let c = d["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "w30_N60")
        .unwrap();
    let xr: Vec<V8> = vecs(&c["Xref"]);
    let ur: Vec<V2> = vecs(&c["Uref"]);
    let vi = CraneVI::new(PlanarCrane::SEED, c["dt"].as_f64().unwrap()).unwrap();
    let n = 20;
    let limits = Limits::new(
        Some(V2::new(-0.3, 0.95)),
        Some(V2::new(0.3, 1.05)),
        Some(V2::new(1.0, 0.5)),
        None,
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&vi))
    .unwrap();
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
        let mut x: V8 = vecn(&c["X0"]);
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
