//! The midpoint VI against trep's reference data (`tests/data/vi_steps.json`,
//! `tests/data/open_loop.json`).

mod common;

use common::data::{load, matn, vecn};
use common::{rel_err, worst};
use nalgebra::{SMatrix, SVector};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

type Data = MidpointStageData<4, 1>;

#[test]
fn vi_steps_match_trep() {
    let d = load("vi_steps.json");
    let z: SVector<f64, 8> = vecn(&d["z"]);
    let cases = d["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 60);
    let mut worst_seen = [0.0f64; 8];
    let names = ["f", "A", "B", "fxx", "fxu", "fuu", "lambda", "f_default"];
    let mut mismatched_iterations = Vec::new();
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let dt = c["dt"].as_f64().unwrap();
        let x: SVector<f64, 8> = vecn(&c["X"]);
        let u: SVector<f64, 2> = vecn(&c["U"]);
        let t = &c["tight"];
        let vi = CraneVI::new(PlanarCrane::SEED, dt).unwrap();
        let mut data = Data::default();
        let f = vi.step(&x, &u, &mut data).unwrap();
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SMatrix::<f64, 8, 2>::zeros();
        vi.linearize(&x, &u, &data, &mut a, &mut b).unwrap();
        let mut fxx = SMatrix::<f64, 8, 8>::zeros();
        let mut fxu = SMatrix::<f64, 8, 2>::zeros();
        let mut fuu = SMatrix::<f64, 2, 2>::zeros();
        vi.second_order(&x, &u, &data, &z, &mut fxx, &mut fxu, &mut fuu)
            .unwrap();

        let errs = [
            rel_err(&f, &vecn(&t["f"])),
            rel_err(&a, &matn(&t["A"])),
            rel_err(&b, &matn(&t["B"])),
            rel_err(&fxx, &matn(&t["fdxdx_z"])),
            rel_err(&fxu, &matn(&t["fdxdu_z"])),
            rel_err(&fuu, &matn(&t["fdudu_z"])),
            rel_err(data.lambda(), &vecn(&t["lambda1"])),
            rel_err(&f, &vecn(&c["f"])),
        ];
        for (w, e) in worst_seen.iter_mut().zip(errs) {
            *w = worst(*w, e);
        }
        let tols = [1e-9, 1e-8, 1e-8, 1e-7, 1e-7, 1e-7, 1e-9, 1e-9];
        for ((e, tol), n) in errs.iter().zip(tols).zip(names) {
            assert!(e <= &tol, "{name} dt={dt}: {n} error {e:e} > {tol:e}");
        }
        // The DEL residual at the returned root is within the stopping rule.
        let r = vi.del_residual(&x, &u, &f.fixed_rows::<2>(0).into_owned(), data.lambda());
        assert!(r.fixed_rows::<2>(0).norm() < 1e-10 && r[2].abs() < 1e-10);
        let ref_it = c["newton_iterations"].as_u64().unwrap() as usize;
        if data.iterations() != ref_it {
            mismatched_iterations.push(format!(
                "{name} dt={dt}: {} vs trep {ref_it}",
                data.iterations()
            ));
        }
    }
    for (n, w) in names.iter().zip(worst_seen) {
        println!("max relative error {n:>9}: {w:.3e}");
    }
    println!("Newton iteration mismatches: {mismatched_iterations:?}");
    assert!(
        mismatched_iterations.is_empty(),
        "{mismatched_iterations:?}"
    );
}

#[test]
fn open_loop_rollouts_match_trep() {
    let d = load("open_loop.json");
    for run in d["runs"].as_array().unwrap() {
        let freq = run["freq"].as_f64().unwrap();
        let t: Vec<f64> = run["t"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let xs: Vec<SVector<f64, 8>> = run["X"].as_array().unwrap().iter().map(vecn).collect();
        let us: Vec<SVector<f64, 2>> = run["U"].as_array().unwrap().iter().map(vecn).collect();
        let lambdas: Vec<f64> = run["lambda"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                v.as_array()
                    .map_or_else(|| v.as_f64().unwrap(), |a| a[0].as_f64().unwrap())
            })
            .collect();
        assert_eq!(xs.len(), us.len() + 1);
        let base = CraneVI::new(PlanarCrane::SEED, t[1] - t[0]).unwrap();
        let mut data = Data::default();
        let mut x = xs[0];
        let mut worst_x = 0.0f64;
        let mut worst_lambda = 0.0f64;
        let mut worst_h = 0.0f64;
        for k in 0..us.len() {
            let vi = base.with_dt(t[k + 1] - t[k]).unwrap();
            x = vi.step(&x, &us[k], &mut data).unwrap();
            let h = (x[0] - x[2]).powi(2) + (x[1] - 1.0).powi(2) - x[3] * x[3];
            worst_h = worst(worst_h, h.abs());
            worst_x = worst(worst_x, rel_err(&x, &xs[k + 1]));
            worst_lambda = worst(worst_lambda, (data.lambda()[0] - lambdas[k]).abs());
        }
        println!(
            "open loop {freq} Hz: max state error {worst_x:.3e}, max λ error {worst_lambda:.3e}, max |h| {worst_h:.3e}"
        );
        assert!(worst_x < 1e-8, "{freq} Hz: {worst_x:e}");
        assert!(worst_h <= 1e-10);
        // The rollout helper is the same thing with a constant dt.
        let roll = base.rollout(&xs[0], &us).unwrap();
        let worst_roll = roll
            .iter()
            .zip(&xs)
            .map(|(a, b)| rel_err(a, b))
            .fold(0.0, worst);
        assert!(worst_roll < 1e-8, "{freq} Hz rollout: {worst_roll:e}");
    }
}
