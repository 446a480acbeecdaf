//! Behaviour of frames systems in the midpoint VI: the padding of the size classes is
//! inert (the same system in two classes gives the same real-slot results, and padded
//! slots stay zero), and an undamped, unforced system keeps its energy error bounded over a
//! long run, with the second-order scaling in the time step of a symplectic method.

mod frames_support;

use frames_support::*;
use nalgebra::{SMatrix, SVector};
use vi_core::mechanics::frames::{
    FramesMechanicsLarge, FramesMechanicsMedium, FramesMechanicsSmall, FramesVILarge,
    FramesVIMedium, FramesVISmall,
};
use vi_core::{DiscreteSystem, Mechanics};

/// (f, A, B, fxx, fxu, fuu) of one step, gathered to the user layout, plus the largest
/// padded entry of f.
type Gathered = (
    Vec<f64>,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    f64,
);

fn run<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    s: &S,
    st: &[usize],
    inp: &[usize],
    x: &[f64],
    u: &[f64],
    z: &[f64],
) -> Gathered {
    let xp: SVector<f64, NX> = scatter(st, x);
    let up: SVector<f64, NU> = scatter(inp, u);
    let zp: SVector<f64, NX> = scatter(st, z);
    let mut d = S::StageData::default();
    let f = s.step(&xp, &up, &mut d).unwrap();
    let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
    s.linearize(&xp, &up, &d, &mut a, &mut b).unwrap();
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    s.second_order(&xp, &up, &d, &zp, &mut fxx, &mut fxu, &mut fuu)
        .unwrap();
    let fu = gather(st, &f);
    let mut pad = f;
    for &i in st {
        pad[i] = 0.0;
    }
    (
        fu,
        block(&a, st, st),
        block(&b, st, inp),
        block(&fxx, st, st),
        block(&fxu, st, inp),
        block(&fuu, inp, inp),
        pad.amax(),
    )
}

/// `run` of the VI `$vi` (time step `$dt`) on `$mech::new($sys)`, in that size class's
/// layout: the user-layout `x`, `u`, `z` scattered in, the results gathered out.
macro_rules! run_in {
    ($mech:ty, $vi:ty, $sys:expr, $dt:expr, $x:expr, $u:expr, $z:expr) => {{
        let m = <$mech>::new($sys.clone()).unwrap();
        let e = m.embedding().clone();
        run(
            &<$vi>::new(m, $dt).unwrap(),
            &e.states,
            &e.inputs,
            $x,
            $u,
            $z,
        )
    }};
}

fn assert_same(a: &Gathered, b: &Gathered, what: &str) {
    let e = [
        max_abs_diff1(&a.0, &b.0),
        max_abs_diff(&a.1, &b.1),
        max_abs_diff(&a.2, &b.2),
        max_abs_diff(&a.3, &b.3),
        max_abs_diff(&a.4, &b.4),
        max_abs_diff(&a.5, &b.5),
    ];
    let shown: Vec<String> = e.iter().map(|x| format!("{x:.1e}")).collect();
    println!("{what}: max |difference| (f, A, B, fxx, fxu, fuu) = {shown:?}");
    for (k, ek) in e.iter().enumerate() {
        assert!(*ek < 1e-12, "{what}: output {k} differs by {ek:e}");
    }
    assert_eq!(a.6, 0.0, "{what}: padded slots of f must stay zero");
    assert_eq!(b.6, 0.0, "{what}: padded slots of f must stay zero");
}

#[test]
fn the_crane_is_the_same_in_every_class() {
    let sys = planar_crane(0.2, 9.81, 0.07, 1.1);
    let x = [0.3, 0.15, 0.1, 1.0, 0.05, -0.02, 0.3, 0.1];
    let u = [0.14, 0.97];
    let z = [0.5, -0.4, 0.3, 0.2, -0.7, 0.9, 0.1, -0.3];
    let gs = run_in!(FramesMechanicsSmall, FramesVISmall, sys, 0.05, &x, &u, &z);
    let gm = run_in!(FramesMechanicsMedium, FramesVIMedium, sys, 0.05, &x, &u, &z);
    let gl = run_in!(FramesMechanicsLarge, FramesVILarge, sys, 0.05, &x, &u, &z);
    assert_same(&gs, &gm, "crane small vs medium");
    assert_same(&gs, &gl, "crane small vs large");
}

#[test]
fn the_rich_tree_is_the_same_in_medium_and_large() {
    let sys = rich_tree(true);
    let q = on_manifold(&sys, 0.4, -0.3, 0.6, 0.1);
    let mut x = q.clone();
    x.extend([0.05, -0.1, 0.02, 0.08, 0.1, -0.2]);
    let u = [0.3, -0.5, q[4] + 0.01, q[5] - 0.01];
    let z: Vec<f64> = (0..x.len())
        .map(|i| ((i * 7 % 5) as f64 - 2.0) * 0.3)
        .collect();
    let gm = run_in!(FramesMechanicsMedium, FramesVIMedium, sys, 0.02, &x, &u, &z);
    let gl = run_in!(FramesMechanicsLarge, FramesVILarge, sys, 0.02, &x, &u, &z);
    assert_same(&gm, &gl, "rich tree medium vs large");
}

/// |E(q_mid, v_mid) − E_0| over `steps` steps of the undamped, unforced rich tree (the
/// kinematic configurations held), E the energy at the step's midpoint.
fn energy_errors(dt: f64, steps: usize) -> Vec<f64> {
    let sys = rich_tree(false);
    let m = FramesMechanicsMedium::new(sys.clone()).unwrap();
    let emb = m.embedding().clone();
    let vi = FramesVIMedium::with_options(m, dt, 1e-12, 1e-12, 50).unwrap();
    let q = on_manifold(&sys, 0.9, -0.6, 0.5, 0.0);
    let mut x = q.clone();
    x.extend([0.0; 6]);
    let mut xp: SVector<f64, 20> = scatter(&emb.states, &x);
    let up: SVector<f64, 6> = scatter(&emb.inputs, &[0.0, 0.0, q[4], q[5]]);
    let mut data = Default::default();
    let mut e = Vec::with_capacity(steps);
    let mut e0 = None;
    for _ in 0..steps {
        let xn = vi.step(&xp, &up, &mut data).unwrap();
        let q1 = gather(&emb.configs, &xp.fixed_rows::<10>(0).into_owned());
        let q2 = gather(&emb.configs, &xn.fixed_rows::<10>(0).into_owned());
        let qm: Vec<f64> = q1.iter().zip(&q2).map(|(a, b)| 0.5 * (a + b)).collect();
        let vm: Vec<f64> = q1.iter().zip(&q2).map(|(a, b)| (b - a) / dt).collect();
        let en = sys.energy(&qm, &vm).unwrap();
        let e0 = *e0.get_or_insert(en);
        e.push((en - e0).abs());
        xp = xn;
    }
    // The Legendre form of the mechanics agrees with T + V.
    let mp = FramesMechanicsMedium::new(sys.clone()).unwrap();
    let qu: Vec<f64> = (0..6).map(|i| 0.1 * i as f64 - 0.2).collect();
    let qv: SVector<f64, 10> = scatter(&emb.configs, &qu);
    assert!((mp.energy(&qv, &qv) - sys.energy(&qu, &qu).unwrap()).abs() < 1e-12);
    e
}

#[test]
fn energy_error_is_bounded_and_second_order() {
    // 200 s at dt = 0.01: no drift (the second half's worst error is not above the first
    // half's by more than a factor of 2).
    let e = energy_errors(0.01, 20_000);
    let max = |s: &[f64]| s.iter().cloned().fold(0.0, f64::max);
    let (first, second) = (max(&e[..10_000]), max(&e[10_000..]));
    // Over the same 10 s span, halving the step divides the error by about 4.
    let e_coarse = max(&energy_errors(0.01, 1000));
    let e_fine = max(&energy_errors(0.005, 2000));
    let ratio = e_coarse / e_fine;
    println!(
        "energy error: max over [0, 100] s {first:.2e} J, over [100, 200] s {second:.2e} J; \
         10 s at dt 0.01 {e_coarse:.2e}, at dt 0.005 {e_fine:.2e} (ratio {ratio:.2})"
    );
    assert!(
        first > 0.0 && second <= 2.0 * first,
        "energy drifts: {first:e} then {second:e}"
    );
    assert!(
        (3.0..5.5).contains(&ratio),
        "energy error ratio {ratio} for a halved step"
    );
}
