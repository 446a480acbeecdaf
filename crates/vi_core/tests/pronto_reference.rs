//! The optimizer on the crane VI against trep's `DOptimizer` runs in
//! `tests/data/window_opt.json` (MODEL_SPEC §6).
mod common;

use common::data::{load, mats, vecn, vecs};
use common::{amax, rel_err, worst};
use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use vi_core::cost::TrackingCost;
use vi_core::pronto::{Budget, InitialGuess, Method, Pronto, Settings, SolveStatus};
use vi_core::{CraneVI, PlanarCrane};

/// max over entries of |a − b| / max(1, |b|), NaN if any is NaN
fn err_mats<const R: usize, const C: usize>(
    a: &[SMatrix<f64, R, C>],
    b: &[SMatrix<f64, R, C>],
) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| rel_err(x, y)).fold(0.0, worst)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

struct Case {
    name: String,
    vi: CraneVI,
    x0: SVector<f64, 8>,
    xref: Vec<SVector<f64, 8>>,
    uref: Vec<SVector<f64, 2>>,
    uinit: Vec<SVector<f64, 2>>,
    c: Value,
}

fn cases() -> (Vec<Case>, SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    let d = load("window_opt.json");
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&vecn::<8>(&d["Q_diag"]));
    let r = SMatrix::<f64, 2, 2>::from_diagonal(&vecn::<2>(&d["R_diag"]));
    let out = d["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| Case {
            name: c["name"].as_str().unwrap().to_string(),
            vi: CraneVI::new(PlanarCrane::SEED, c["dt"].as_f64().unwrap()).unwrap(),
            x0: vecn(&c["X0"]),
            xref: vecs(&c["Xref"]),
            uref: vecs(&c["Uref"]),
            uinit: vecs(&c["U_init"]),
            c: c.clone(),
        })
        .collect();
    (out, q, r)
}

fn optimizer(
    case: &Case,
    q: SMatrix<f64, 8, 8>,
    r: SMatrix<f64, 2, 2>,
    max_iterations: usize,
    resolve_stages: bool,
) -> Pronto<CraneVI, 8, 2> {
    let n = case.uref.len();
    let mut cost = TrackingCost::new(q, r, q, n).unwrap();
    cost.set_reference(&case.xref, &case.uref).unwrap();
    let c = &case.c;
    let s = Settings {
        tolerance: c["descent_tolerance"].as_f64().unwrap(),
        armijo_alpha: c["armijo_alpha"].as_f64().unwrap(),
        armijo_beta: c["armijo_beta"].as_f64().unwrap(),
        armijo_max_steps: c["armijo_max_iterations"].as_u64().unwrap() as usize,
        first_method: Method::Steepest,
        first_method_iterations: 1,
        method: Method::Newton,
        max_iterations,
        resolve_stages,
        ..Settings::default()
    };
    Pronto::new(case.vi, cost, s).unwrap()
}

/// Tolerances of one comparison run.
struct Tol {
    /// Relative tolerance on per-iteration cost and dcost (non-terminal iterations).
    rel: f64,
    /// Absolute tolerance on the terminating dcost (it sits at round-off level).
    final_dcost_abs: f64,
    /// Tolerance on the descent-detail arrays (|a − b| / max(1, |b|)).
    detail: f64,
    /// Re-solve the stages before linearizing (`Settings::resolve_stages`).
    resolve: bool,
}

fn check_history(tol: &Tol) {
    let (cases, q, r) = cases();
    assert_eq!(cases.len(), 4);
    for case in &cases {
        let c = &case.c;
        let mut p = optimizer(case, q, r, 50, tol.resolve);
        let info = p
            .solve(
                &case.x0,
                InitialGuess::Inputs(&case.uinit),
                Budget::Unlimited,
            )
            .unwrap();
        let its = c["iterations"].as_array().unwrap();
        println!("{}: {:?}", case.name, info);
        assert_eq!(info.status, SolveStatus::Converged, "{}", case.name);
        assert_eq!(c["converged"].as_bool(), Some(true));
        assert!(rel(info.initial_cost, c["initial_cost"].as_f64().unwrap()) < 1e-9);
        let h = p.history();
        assert_eq!(
            h.len(),
            its.len(),
            "{}: number of direction computations",
            case.name
        );
        for (e, it) in h.iter().zip(its) {
            let cost_ref = it["cost"].as_f64().unwrap();
            let dcost_ref = it["dcost"].as_f64().unwrap();
            let tried: Vec<&str> = it["methods_tried"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| m.as_str().unwrap())
                .collect();
            let armijo = it["armijo_m"].as_u64().map(|m| m as u32);
            let done = it["done"].as_bool().unwrap();
            println!(
                "  it {}: cost {:e} (rel {:.1e}) dcost {:e} vs {:e} (rel {:.1e}, abs {:.1e}) {}/{:?} armijo {:?}/{:?}",
                it["iteration"],
                e.cost,
                rel(e.cost, cost_ref),
                e.dcost,
                dcost_ref,
                rel(e.dcost, dcost_ref),
                (e.dcost - dcost_ref).abs(),
                e.method,
                tried,
                e.armijo_exponent,
                armijo
            );
            assert!(rel(e.cost, cost_ref) < tol.rel, "{} cost", case.name);
            if done {
                assert!(
                    (e.dcost - dcost_ref).abs() < tol.final_dcost_abs,
                    "{} final dcost",
                    case.name
                );
                assert!(e.dcost.abs() < 1e-6);
            } else {
                assert!(rel(e.dcost, dcost_ref) < tol.rel, "{} dcost", case.name);
                assert!(rel(e.cost_after, it["cost_after"].as_f64().unwrap()) < tol.rel);
            }
            assert_eq!(
                e.requested_method.as_str(),
                it["requested_method"].as_str().unwrap()
            );
            // The tried chain follows newton -> quasi -> steepest.
            let mut chain = vec![e.requested_method];
            while *chain.last().unwrap() != e.method {
                chain.push(chain.last().unwrap().fallback().unwrap());
            }
            let chain: Vec<&str> = chain.iter().map(|m| m.as_str()).collect();
            assert_eq!(chain, tried);
            assert_eq!(e.armijo_exponent, armijo, "{} armijo exponent", case.name);
        }
        let fc = c["final_cost"].as_f64().unwrap();
        println!(
            "  final cost {:e} vs {:e}: rel {:.1e}",
            info.cost,
            fc,
            rel(info.cost, fc)
        );
        assert!(rel(info.cost, fc) < 1e-9, "{} final cost", case.name);
        let xf: Vec<SVector<f64, 8>> = vecs(&c["X_final"]);
        let uf: Vec<SVector<f64, 2>> = vecs(&c["U_final"]);
        let dx = p
            .x()
            .iter()
            .zip(&xf)
            .map(|(a, b)| amax(&(a - b)))
            .fold(0.0, worst);
        let du = p
            .u()
            .iter()
            .zip(&uf)
            .map(|(a, b)| amax(&(a - b)))
            .fold(0.0, worst);
        println!("  |X - X_final| {dx:e}, |U - U_final| {du:e}");
        assert!(dx < 1e-7 && du < 1e-7);
    }
}

fn check_detail(tol: &Tol) {
    let (cases, q, r) = cases();
    let mut checked = 0;
    for case in &cases {
        let Some(details) = case.c["descent_detail"].as_array() else {
            continue;
        };
        for dd in details {
            let it = dd["iteration"].as_u64().unwrap() as usize;
            // With a cap of `it + 1` accepted steps, the direction buffers hold direction `it`.
            let mut p = optimizer(case, q, r, it + 1, tol.resolve);
            let info = p
                .solve(
                    &case.x0,
                    InitialGuess::Inputs(&case.uinit),
                    Budget::Unlimited,
                )
                .unwrap();
            assert_eq!(info.directions, it + 1);
            assert_eq!(
                p.history()[it].method.as_str(),
                dd["method"].as_str().unwrap()
            );
            let v = p.last_direction();
            let e_a = err_mats(v.a, &mats::<8, 8>(&dd["A"]));
            let e_b = err_mats(v.b, &mats::<8, 2>(&dd["B"]));
            let e_k = err_mats(v.k_proj, &mats::<2, 8>(&dd["Kproj"]));
            let dxr: Vec<SMatrix<f64, 8, 1>> = vecs::<8>(&dd["dX"]);
            let dur: Vec<SMatrix<f64, 2, 1>> = vecs::<2>(&dd["dU"]);
            let e_dx = err_mats(v.dx, &dxr);
            let e_du = err_mats(v.du, &dur);
            println!(
                "{} it {it} ({}): A {e_a:.1e} B {e_b:.1e} Kproj {e_k:.1e} dX {e_dx:.1e} dU {e_du:.1e}",
                case.name, dd["method"]
            );
            let t = tol.detail;
            assert!(
                e_a < t && e_b < t && e_k < t && e_dx < t && e_du < t,
                "{}",
                case.name
            );
            if dd["method"] == "newton" {
                let e_q = err_mats(v.q_model, &mats::<8, 8>(&dd["Q_model"]));
                let e_r = err_mats(v.r_model, &mats::<2, 2>(&dd["R_model"]));
                let e_s = err_mats(v.s_model, &mats::<8, 2>(&dd["S_model"]));
                println!("    Q_model {e_q:.1e} R_model {e_r:.1e} S_model {e_s:.1e}");
                assert!(e_q < t && e_r < t && e_s < t, "{}", case.name);
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 6);
}

/// The VI follows the reference's Newton starting points (`StepGuess`: rollouts continue
/// from the previous stage's multiplier, linearizations re-solve from the known next
/// state with `resolve_stages`), so the roots agree to round-off and everything matches to
/// 1e-8 relative.
const STRICT: Tol = Tol {
    rel: 1e-8,
    final_dcost_abs: 1e-10,
    detail: 1e-8,
    resolve: true,
};

/// The default (`resolve_stages = false`) linearizes at the rollout's own roots, which
/// differ from the re-solved ones within the VI's Newton tolerance (residual 1e-10): the
/// same iterations, methods and Armijo exponents; costs to 2e-10 relative, the final
/// trajectory to 3e-10, the linearizations, gains and directions to 3e-10, the newton
/// model (second derivatives) to 5e-8 and the directional derivatives (differences of
/// nearly equal sums) to 2e-8 relative.
const DEFAULT: Tol = Tol {
    rel: 1e-7,
    final_dcost_abs: 1e-10,
    detail: 1e-7,
    resolve: false,
};

#[test]
fn window_opt_history_matches_trep() {
    check_history(&STRICT);
}

#[test]
fn window_opt_descent_detail_matches_trep() {
    check_detail(&STRICT);
}

#[test]
fn window_opt_history_without_resolve_agrees_within_the_newton_tolerance() {
    check_history(&DEFAULT);
}

#[test]
fn window_opt_descent_detail_without_resolve_agrees_within_the_newton_tolerance() {
    check_detail(&DEFAULT);
}
