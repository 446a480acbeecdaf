//! trep's numbers for a frames system: the pendulum on a force-driven cart of
//! `tests/data/frames/trep_forced_cart_pendulum.json` (computed by trep, commit 3a8de0a),
//! built from frames and run in the small size class. Compared against the data's
//! `tight` solutions (solved by trep to 1e-14): the step `f`, `A = ∂f/∂X`, `B = ∂f/∂U`,
//! the second derivatives contracted with the file's `z`, the 100-step rollout and trep's
//! total energy at the rollout's midpoints.

mod frames_support;

use frames_support::*;
use nalgebra::{SMatrix, SVector};
use vi_core::DiscreteSystem;
use vi_core::mechanics::frames::{FramesMechanicsSmall, FramesVISmall};

fn vi(dt: f64) -> FramesVISmall {
    let m = FramesMechanicsSmall::new(forced_cart_pendulum()).unwrap();
    FramesVISmall::with_options(m, dt, 1e-14, 1e-14, 50).unwrap()
}

#[test]
fn layout_matches_the_data() {
    let d = load("trep_forced_cart_pendulum.json");
    let sys = forced_cart_pendulum();
    let names = |v: &serde_json::Value| -> Vec<String> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(sys.config_names(), names(&d["configs"]).as_slice());
    assert_eq!(sys.state_names()[..], names(&d["state_order"])[..]);
    assert_eq!(sys.input_names()[..], names(&d["input_order"])[..]);
    assert_eq!(sys.nc(), 0);
    assert_eq!(
        sys.size_class(),
        Some(vi_core::mechanics::frames::SizeClass::Small)
    );
}

#[test]
fn cases_match_trep_tight() {
    let d = load("trep_forced_cart_pendulum.json");
    let z_user = nums(&d["z"]);
    let cases = d["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 30);
    let (mut ef, mut ea, mut eb, mut exx, mut exu, mut euu) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for c in cases {
        let s = vi(c["dt"].as_f64().unwrap());
        let emb = s.mechanics().embedding().clone();
        let x: SVector<f64, 12> = scatter(&emb.states, &nums(&c["X"]));
        let u: SVector<f64, 4> = scatter(&emb.inputs, &nums(&c["U"]));
        let z: SVector<f64, 12> = scatter(&emb.states, &z_user);
        let mut data = Default::default();
        let f = s.step(&x, &u, &mut data).unwrap();
        let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
        s.linearize(&x, &u, &data, &mut a, &mut b).unwrap();
        let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
        s.second_order(&x, &u, &data, &z, &mut fxx, &mut fxu, &mut fuu)
            .unwrap();
        let t = &c["tight"];
        let (st, inp) = (&emb.states, &emb.inputs);
        ef = ef.max(max_abs_diff1(&gather(st, &f), &nums(&t["f"])));
        ea = ea.max(max_abs_diff(&block(&a, st, st), &rows(&t["A"])));
        eb = eb.max(max_abs_diff(&block(&b, st, inp), &rows(&t["B"])));
        exx = exx.max(max_abs_diff(&block(&fxx, st, st), &rows(&t["fdxdx_z"])));
        exu = exu.max(max_abs_diff(&block(&fxu, st, inp), &rows(&t["fdxdu_z"])));
        euu = euu.max(max_abs_diff(&block(&fuu, inp, inp), &rows(&t["fdudu_z"])));
        // The padding stays inert: a zero-padded state steps to a zero-padded state.
        let mut back: SVector<f64, 12> = scatter(st, &gather(st, &f));
        back -= f;
        assert_eq!(back.amax(), 0.0, "padded slots of f must stay zero");
    }
    println!(
        "max |error| vs trep tight over 30 cases: f {ef:.2e}, A {ea:.2e}, B {eb:.2e}, \
         fxx·z {exx:.2e}, fxu·z {exu:.2e}, fuu·z {euu:.2e}"
    );
    assert!(ef < 1e-13, "f: {ef:e}");
    assert!(ea < 1e-12, "A: {ea:e}");
    assert!(eb < 1e-12, "B: {eb:e}");
    assert!(exx < 1e-12, "fdxdx_z: {exx:e}");
    assert!(exu < 1e-12, "fdxdu_z: {exu:e}");
    assert!(euu < 1e-12, "fdudu_z: {euu:e}");
}

#[test]
fn rollout_and_energy_match_trep() {
    let d = load("trep_forced_cart_pendulum.json");
    let r = &d["rollout"];
    let s = vi(r["dt"].as_f64().unwrap());
    let emb = s.mechanics().embedding().clone();
    let xt = rows(&r["X_tight"]);
    let us: Vec<SVector<f64, 4>> = rows(&r["U"])
        .iter()
        .map(|u| scatter(&emb.inputs, u))
        .collect();
    let x0: SVector<f64, 12> = scatter(&emb.states, &xt[0]);
    let xs = s.rollout(&x0, &us).unwrap();
    assert_eq!(xs.len(), 101);
    let mut err = 0.0f64;
    for (x, x_ref) in xs.iter().zip(&xt) {
        err = err.max(max_abs_diff1(&gather(&emb.states, x), x_ref));
    }
    // trep's total energy at the midpoints, from our configurations.
    let dt = r["dt"].as_f64().unwrap();
    let sys = s.mechanics().system().clone();
    let e_mid = nums(&r["E_trep_total_energy_mid"]);
    let mut eerr = 0.0f64;
    for k in 0..100 {
        let q1 = &gather(&emb.states, &xs[k])[..2];
        let q2 = &gather(&emb.states, &xs[k + 1])[..2];
        let qm: Vec<f64> = q1.iter().zip(q2).map(|(a, b)| 0.5 * (a + b)).collect();
        let vm: Vec<f64> = q1.iter().zip(q2).map(|(a, b)| (b - a) / dt).collect();
        eerr = eerr.max((sys.energy(&qm, &vm).unwrap() - e_mid[k]).abs());
    }
    println!("rollout max |X - X_tight| {err:.2e}; midpoint energy max |E - E_trep| {eerr:.2e}");
    assert!(err < 1e-11, "rollout: {err:e}");
    assert!(eerr < 1e-10, "energy: {eerr:e}");
}
