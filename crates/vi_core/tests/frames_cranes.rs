//! The planar and the spatial crane built from frames (the issue's frame definitions) are
//! the built-in cranes: step, linearization and second-order derivatives agree with
//! `CraneVI` / `SpatialCraneVI` to round-off at random states (fixed seed), for
//! parameters other than the seed's, and the state layouts and names match.

mod common;
mod frames_support;

use common::{crane_step_in_newton_domain, proptest_config};
use frames_support::*;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use vi_core::mechanics::frames::{FramesMechanicsSmall, FramesVISmall, SizeClass};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane, SpatialCrane, SpatialCraneVI};

const M: f64 = 0.3;
const G: f64 = 9.7;
const C: f64 = 0.1;
const H0: f64 = 1.2;

/// Every output of one step of both systems, the frames one gathered to the user layout.
struct Outputs {
    f: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    fxx: Vec<Vec<f64>>,
    fxu: Vec<Vec<f64>>,
    fuu: Vec<Vec<f64>>,
}

fn builtin<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    s: &S,
    x: &[f64],
    u: &[f64],
    z: &[f64],
) -> Outputs {
    let ident = |n: usize| (0..n).collect::<Vec<_>>();
    padded(s, x, u, z, &ident(NX), &ident(NU))
}

fn padded<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    s: &S,
    x: &[f64],
    u: &[f64],
    z: &[f64],
    st: &[usize],
    inp: &[usize],
) -> Outputs {
    let xp: SVector<f64, NX> = scatter(st, x);
    let up: SVector<f64, NU> = scatter(inp, u);
    let zp: SVector<f64, NX> = scatter(st, z);
    let mut d = S::StageData::default();
    let f = s.step(&xp, &up, &mut d).expect("step");
    let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
    s.linearize(&xp, &up, &d, &mut a, &mut b).unwrap();
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    s.second_order(&xp, &up, &d, &zp, &mut fxx, &mut fxu, &mut fuu)
        .unwrap();
    Outputs {
        f: gather(st, &f),
        a: block(&a, st, st),
        b: block(&b, st, inp),
        fxx: block(&fxx, st, st),
        fxu: block(&fxu, st, inp),
        fuu: block(&fuu, inp, inp),
    }
}

/// Largest relative difference of each output (scaled by max(1, max |built-in|)).
fn compare(a: &Outputs, b: &Outputs) -> [f64; 6] {
    let scale2 = |m: &[Vec<f64>]| m.iter().flatten().fold(1.0f64, |s, x| s.max(x.abs()));
    let scale1 = |v: &[f64]| v.iter().fold(1.0f64, |s, x| s.max(x.abs()));
    [
        max_abs_diff1(&a.f, &b.f) / scale1(&b.f),
        max_abs_diff(&a.a, &b.a) / scale2(&b.a),
        max_abs_diff(&a.b, &b.b) / scale2(&b.b),
        max_abs_diff(&a.fxx, &b.fxx) / scale2(&b.fxx),
        max_abs_diff(&a.fxu, &b.fxu) / scale2(&b.fxu),
        max_abs_diff(&a.fuu, &b.fuu) / scale2(&b.fuu),
    ]
}

#[test]
fn layouts_and_names_match_the_builtins() {
    let p = planar_crane(M, G, C, H0);
    assert_eq!(p.config_names(), ["xm", "ym", "xr", "r"]);
    assert_eq!(
        p.state_names(),
        ["xm", "ym", "xr", "r", "p_xm", "p_ym", "v_xr", "v_r"]
    );
    assert_eq!(p.input_names(), ["xr", "r"]);
    assert_eq!((p.nx(), p.nu(), p.nc()), (8, 2, 1));
    assert_eq!(p.size_class(), Some(SizeClass::Small));
    let s = spatial_crane(M, G, C, H0);
    assert_eq!(s.config_names(), ["xm", "ym", "zm", "xr", "yr", "r"]);
    assert_eq!(s.input_names(), ["xr", "yr", "r"]);
    assert_eq!((s.nx(), s.nu()), (12, 3));
    assert_eq!(s.size_class(), Some(SizeClass::Small));
    // The frame positions: the mass and the robot where the crane puts them.
    let pos = p.frame_positions(&[0.3, -0.4, 0.1, 1.5]).unwrap();
    assert_eq!(pos[1], [0.3, -0.4, 0.0]);
    assert_eq!(pos[3], [0.1, H0, 0.0]);
}

fn check_planar(th: f64, r: f64, xr: f64, p: [f64; 2], du: [f64; 2], dt: f64) -> [f64; 6] {
    check_planar_mass(M, th, r, xr, p, du, dt)
}

/// As `check_planar`, with the built-in crane's mass `m_builtin`.
fn check_planar_mass(
    m_builtin: f64,
    th: f64,
    r: f64,
    xr: f64,
    p: [f64; 2],
    du: [f64; 2],
    dt: f64,
) -> [f64; 6] {
    let crane = CraneVI::new(PlanarCrane::new(m_builtin, G, C, H0).unwrap(), dt).unwrap();
    let fm = FramesMechanicsSmall::new(planar_crane(M, G, C, H0)).unwrap();
    let emb = fm.embedding().clone();
    let frames = FramesVISmall::new(fm, dt).unwrap();
    let x = [
        xr + r * th.sin(),
        H0 - r * th.cos(),
        xr,
        r,
        p[0],
        p[1],
        0.1,
        -0.2,
    ];
    let u = [xr + du[0], r + du[1]];
    let z = [0.7, -0.3, 0.5, 0.2, -0.9, 0.4, 0.6, -0.8];
    let want = builtin(&crane, &x, &u, &z);
    let got = padded(&frames, &x, &u, &z, &emb.states, &emb.inputs);
    compare(&got, &want)
}

fn check_spatial(
    th: f64,
    az: f64,
    r: f64,
    xy: [f64; 2],
    p: [f64; 3],
    du: [f64; 3],
    dt: f64,
) -> [f64; 6] {
    let crane = SpatialCraneVI::new(SpatialCrane::new(M, G, C, H0).unwrap(), dt).unwrap();
    let fm = FramesMechanicsSmall::new(spatial_crane(M, G, C, H0)).unwrap();
    let emb = fm.embedding().clone();
    let frames = FramesVISmall::new(fm, dt).unwrap();
    let x = [
        xy[0] + r * th.sin() * az.cos(),
        xy[1] + r * th.sin() * az.sin(),
        H0 - r * th.cos(),
        xy[0],
        xy[1],
        r,
        p[0],
        p[1],
        p[2],
        0.1,
        -0.2,
        0.3,
    ];
    let u = [xy[0] + du[0], xy[1] + du[1], r + du[2]];
    let z = [
        0.7, -0.3, 0.25, 0.5, 0.2, -0.1, -0.9, 0.4, 0.35, 0.6, -0.8, 0.45,
    ];
    let want = builtin(&crane, &x, &u, &z);
    let got = padded(&frames, &x, &u, &z, &emb.states, &emb.inputs);
    compare(&got, &want)
}

const TOL: [f64; 6] = [1e-13, 1e-12, 1e-12, 1e-10, 1e-10, 1e-10];

proptest! {
    #![proptest_config(proptest_config(48, 200))]

    #[test]
    fn planar_crane_from_frames_is_crane_vi(
        th in -1.2f64..1.2, r in 0.4f64..1.6, xr in -1.0f64..1.0,
        px in -0.3f64..0.3, py in -0.3f64..0.3,
        dx in -0.1f64..0.1, dr in -0.1f64..0.1, dt in prop::sample::select(vec![0.02, 0.05, 0.1]),
    ) {
        let speed = (px * px + py * py).sqrt() / M;
        prop_assume!(crane_step_in_newton_domain(speed, dx.abs() + dr.abs(), dt, r));
        let e = check_planar(th, r, xr, [px, py], [dx, dr], dt);
        for (k, (ek, tol)) in e.iter().zip(TOL).enumerate() {
            prop_assert!(*ek < tol, "output {} (f, A, B, fxx, fxu, fuu): {:e}", k, ek);
        }
    }

    #[test]
    fn spatial_crane_from_frames_is_spatial_crane_vi(
        th in -1.2f64..1.2, az in -3.0f64..3.0, r in 0.4f64..1.6,
        x0 in -1.0f64..1.0, y0 in -1.0f64..1.0,
        p in prop::array::uniform3(-0.3f64..0.3), du in prop::array::uniform3(-0.1f64..0.1),
        dt in prop::sample::select(vec![0.02, 0.05, 0.1]),
    ) {
        let speed = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() / M;
        prop_assume!(crane_step_in_newton_domain(speed, du.iter().map(|d| d.abs()).sum(), dt, r));
        let e = check_spatial(th, az, r, [x0, y0], p, du, dt);
        for (k, (ek, tol)) in e.iter().zip(TOL).enumerate() {
            prop_assert!(*ek < tol, "output {} (f, A, B, fxx, fxu, fuu): {:e}", k, ek);
        }
    }
}

/// The worst differences over a fixed grid, printed for the report.
#[test]
fn report_worst_differences() {
    let mut worst = [0.0f64; 6];
    for (i, th) in [-0.9, -0.2, 0.4, 1.0].into_iter().enumerate() {
        let r = 0.6 + 0.2 * i as f64;
        let e1 = check_planar(th, r, 0.3, [0.1, -0.05], [0.03, -0.02], 0.1);
        let e2 = check_spatial(
            th,
            0.7 * th,
            r,
            [0.2, -0.1],
            [0.1, 0.05, -0.1],
            [0.02, 0.01, -0.03],
            0.05,
        );
        for k in 0..6 {
            worst[k] = worst[k].max(e1[k]).max(e2[k]);
        }
    }
    let shown: Vec<String> = worst.iter().map(|e| format!("{e:.1e}")).collect();
    println!(
        "frames crane vs built-in, worst relative difference (f, A, B, fxx, fxu, fuu): {shown:?}"
    );
    for (k, (ek, tol)) in worst.iter().zip(TOL).enumerate() {
        assert!(*ek < tol, "output {k}: {ek:e}");
    }
}

/// The comparison sees a model difference: a built-in crane heavier by one part in 10⁶
/// fails every tolerance but the inputs' (B's kinematic rows are exact in both).
#[test]
fn comparison_is_not_vacuous() {
    let e = check_planar_mass(
        M * (1.0 + 1e-6),
        0.4,
        0.9,
        0.2,
        [0.1, -0.05],
        [0.03, -0.02],
        0.1,
    );
    assert!(e[0] > TOL[0] && e[1] > TOL[1] && e[3] > TOL[3], "{e:?}");
}
