//! The explicit integrators of the spatial crane in minimal coordinates against
//! independent facts: the planar integrator on the vertical plane, a Cartesian integration
//! of the constrained mass (written here, with the string force from the constraint), the
//! schemes' convergence orders, finite differences of the exact derivatives, the energy of
//! the undamped crane, the output map and its inverse, and the domain.

mod common;

use common::fd::fd_errors;
use common::{amax, worst};
use nalgebra::{SMatrix, SVector};
use vi_core::integrators::{ExplicitEuler, OutputMap, Rk4};
use vi_core::{DiscreteSystem, PlanarCrane, SpatialCrane, StepError};

type X = SVector<f64, 10>;
type U = SVector<f64, 3>;
type Y = SVector<f64, 12>;

fn crane() -> SpatialCrane {
    SpatialCrane::new(0.3, 9.81, 0.2, 1.2).unwrap()
}

/// A fixed list of states and inputs away from the chart's singularity (r > 0 over the
/// period).
fn cases(dt: f64) -> Vec<(X, U)> {
    let mut out = Vec::new();
    for (i, (a, b)) in [
        (-1.1, 0.3),
        (-0.4, -0.6),
        (0.0, 0.0),
        (0.3, 0.9),
        (0.9, -0.2),
        (2.5, 0.4),
    ]
    .into_iter()
    .enumerate()
    {
        let f = i as f64;
        let x = X::from([
            a,
            b,
            0.7 - 0.3 * f,
            -0.4 + 0.2 * f,
            -0.5 + 0.2 * f,
            0.3 - 0.1 * f,
            0.4 + 0.15 * f,
            0.8 - 0.35 * f,
            -0.2 + 0.15 * f,
            -0.3 + 0.1 * f,
        ]);
        let u = U::new(
            x[4] + dt * (1.2 - 0.5 * f),
            x[5] + dt * (0.3 * f - 0.6),
            x[6] + dt * (0.2 * f - 0.4),
        );
        out.push((x, u));
    }
    out
}

/// The Cartesian model of the constrained mass over one period with constant kinematic
/// velocities `v` (robot `R(t) = R0 + (vx, vy, 0) t`, string `r(t) = r0 + vr t`):
/// `p̈ = −g ẑ − k ṗ + λ d`, `d = p − R`, with `λ` such that `|d|² = r²` holds to second
/// order (`d·d̈ + |ḋ|² = ṙ²`, `r̈ = 0`): `λ = (ṙ² − |ḋ|² + d·(g ẑ + k ṗ))/|d|²`.
/// Integrated by classical RK4 with `n` steps; returns `(p, ṗ)` at the end.
#[allow(clippy::too_many_arguments)]
fn cartesian(
    c: &SpatialCrane,
    p0: [f64; 3],
    v0: [f64; 3],
    rob0: [f64; 2],
    vel: [f64; 3],
    dt: f64,
    n: usize,
) -> ([f64; 3], [f64; 3]) {
    let (g, k, h0) = (c.gravity(), c.damping() / c.mass(), c.robot_height());
    let f = |t: f64, y: [f64; 6]| -> [f64; 6] {
        let rob = [rob0[0] + vel[0] * t, rob0[1] + vel[1] * t, h0];
        let d = [y[0] - rob[0], y[1] - rob[1], y[2] - rob[2]];
        let dd = [y[3] - vel[0], y[4] - vel[1], y[5]];
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let ddd = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2];
        let dg = d[2] * g + k * (d[0] * y[3] + d[1] * y[4] + d[2] * y[5]);
        let lam = (vel[2] * vel[2] - ddd + dg) / d2;
        [
            y[3],
            y[4],
            y[5],
            -k * y[3] + lam * d[0],
            -k * y[4] + lam * d[1],
            -g - k * y[5] + lam * d[2],
        ]
    };
    let h = dt / n as f64;
    let mut y = [p0[0], p0[1], p0[2], v0[0], v0[1], v0[2]];
    let add =
        |y: &[f64; 6], k: &[f64; 6], s: f64| std::array::from_fn::<f64, 6, _>(|i| y[i] + s * k[i]);
    for m in 0..n {
        let t = m as f64 * h;
        let k1 = f(t, y);
        let k2 = f(t + 0.5 * h, add(&y, &k1, 0.5 * h));
        let k3 = f(t + 0.5 * h, add(&y, &k2, 0.5 * h));
        let k4 = f(t + h, add(&y, &k3, h));
        y = std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    ([y[0], y[1], y[2]], [y[3], y[4], y[5]])
}

/// The Cartesian reference of a period: from the right limit at `t_k` (the jumped state's
/// output) to `t_{k+1}`, as `(p, m ṗ)`.
fn reference_period(rk: &Rk4<SpatialCrane>, x: &X, u: &U) -> ([f64; 3], [f64; 3]) {
    let c = rk.crane();
    let y = rk.output(&rk.jump(x, u));
    let m = c.mass();
    let (p, v) = cartesian(
        c,
        [y[0], y[1], y[2]],
        [y[6] / m, y[7] / m, y[8] / m],
        [y[3], y[4]],
        [y[9], y[10], y[11]],
        rk.dt(),
        20_000,
    );
    (p, [m * v[0], m * v[1], m * v[2]])
}

/// The largest difference of the mass position and momentum of an output from `(p, mv)`.
fn cart_err(y: &Y, (p, mv): ([f64; 3], [f64; 3])) -> f64 {
    (0..3)
        .map(|i| (y[i] - p[i]).abs().max((y[6 + i] - mv[i]).abs()))
        .fold(0.0, worst)
}

/// The angular accelerations are the tangential components of the Cartesian Newton
/// equation `m p̈ = −m g ẑ − c ṗ + T e`: `p̈·e_a = 0 − (g ẑ + k ṗ)·e_a` etc., with
/// `p̈ = 2 ṙ ė + r ë` evaluated by finite differences of the position along the motion.
#[test]
fn angular_accelerations_are_the_cartesian_tangential_equations() {
    let rk = Rk4::new(crane(), 0.1, 1).unwrap();
    let k = 0.2 / 0.3;
    for (x, _) in cases(0.1) {
        let [a, b, wa, wb, xr, yr, r, vx, vy, vr]: [f64; 10] = x.into();
        let (aa, bb) = rk.angular_accelerations(a, b, wa, wb, r, vx, vy, vr);
        // p(t) along the motion with the given second derivatives; p̈ by central
        // differences of the exact position.
        let pos = |t: f64| {
            let (at, bt) = (a + wa * t + 0.5 * aa * t * t, b + wb * t + 0.5 * bb * t * t);
            let rt = r + vr * t;
            [
                xr + vx * t + rt * at.sin() * bt.cos(),
                yr + vy * t + rt * bt.sin(),
                1.2 - rt * at.cos() * bt.cos(),
            ]
        };
        let h = 1e-4;
        let (pp, p0, pm) = (pos(h), pos(0.0), pos(-h));
        let acc: [f64; 3] = std::array::from_fn(|i| (pp[i] - 2.0 * p0[i] + pm[i]) / (h * h));
        let vel: [f64; 3] = std::array::from_fn(|i| (pp[i] - pm[i]) / (2.0 * h));
        let (sa, ca, sb, cb) = (a.sin(), a.cos(), b.sin(), b.cos());
        let ea = [ca * cb, 0.0, sa * cb];
        let eb = [-sa * sb, cb, ca * sb];
        let resid = |e: [f64; 3]| {
            (0..3)
                .map(|i| (acc[i] + k * vel[i] + if i == 2 { 9.81 } else { 0.0 }) * e[i])
                .sum::<f64>()
        };
        assert!(resid(ea).abs() < 1e-5, "{} at {x:?}", resid(ea));
        assert!(resid(eb).abs() < 1e-5, "{} at {x:?}", resid(eb));
    }
}

/// The knot keeps the mass velocity normal to the string and changes it along the string
/// only: the Cartesian mass velocity after the jump minus before is parallel to `e`.
#[test]
fn jump_is_an_impulse_along_the_string() {
    let dt = 0.1;
    let rk = Rk4::new(crane(), dt, 1).unwrap();
    for (x, u) in cases(dt) {
        let before = rk.output(&x);
        let after = rk.output(&rk.jump(&x, &u));
        let dp = [
            after[6] - before[6],
            after[7] - before[7],
            after[8] - before[8],
        ];
        let d = [
            before[0] - before[3],
            before[1] - before[4],
            before[2] - 1.2,
        ];
        let cross = [
            dp[1] * d[2] - dp[2] * d[1],
            dp[2] * d[0] - dp[0] * d[2],
            dp[0] * d[1] - dp[1] * d[0],
        ];
        for c in cross {
            assert!(c.abs() < 1e-13, "{cross:?}");
        }
        // The position does not jump.
        for i in 0..6 {
            assert!((after[i] - before[i]).abs() < 1e-15);
        }
    }
}

/// One step of RK4 against the Cartesian integration at 20 000 steps: the local error of a
/// fourth-order scheme, `O(Δt⁵)`, is below 2e-7 at `Δt = 0.02` (the mass moves ~1 m/s).
#[test]
fn one_step_matches_the_cartesian_integration() {
    let dt = 0.02;
    let rk = Rk4::new(crane(), dt, 1).unwrap();
    let mut worst_err: f64 = 0.0;
    for (x, u) in cases(dt) {
        let xn = rk.step(&x, &u, &mut ()).unwrap();
        let e = cart_err(&rk.output(&xn), reference_period(&rk, &x, &u));
        worst_err = worst(worst_err, e);
    }
    eprintln!("one-step error vs the Cartesian integration: {worst_err:e}");
    assert!(worst_err < 2e-7, "{worst_err}");
}

/// The errors over one long period (0.4 s) of `n` substeps against the Cartesian reference
/// fall like `n^−4` for RK4 (ratio ≈ 16 per halving) and `n^−1` for Euler (≈ 2).
#[test]
fn schemes_converge_at_their_orders() {
    let dt = 0.4;
    let c = crane();
    let (x, u) = cases(dt)[1];
    let reference = reference_period(&Rk4::new(c, dt, 1).unwrap(), &x, &u);
    let rk_err = |n: usize| {
        let rk = Rk4::new(c, dt, n).unwrap();
        cart_err(&rk.output(&rk.step(&x, &u, &mut ()).unwrap()), reference)
    };
    let eu_err = |n: usize| {
        let eu = ExplicitEuler::new(c, dt, n).unwrap();
        cart_err(&eu.output(&eu.step(&x, &u, &mut ()).unwrap()), reference)
    };
    for n in [8, 16, 32] {
        let ratio = rk_err(n) / rk_err(2 * n);
        eprintln!("RK4 error ratio {n} -> {}: {ratio:.2}", 2 * n);
        assert!((13.0..19.0).contains(&ratio), "RK4 {n}: {ratio}");
    }
    for n in [256, 512] {
        let ratio = eu_err(n) / eu_err(2 * n);
        eprintln!("Euler error ratio {n} -> {}: {ratio:.3}", 2 * n);
        assert!((1.8..2.2).contains(&ratio), "Euler {n}: {ratio}");
    }
}

/// On the vertical plane (`b = wb = 0`, `yr = vyr = 0`, no `y` input) the spatial
/// integrators are the planar ones to round-off: the step, its derivatives and the output.
#[test]
fn vertical_plane_is_the_planar_integrator() {
    let dt = 0.05;
    let sc = crane();
    let pc = PlanarCrane::new(0.3, 9.81, 0.2, 1.2).unwrap();
    for n in [1, 3] {
        let s = Rk4::new(sc, dt, n).unwrap();
        let p = Rk4::new(pc, dt, n).unwrap();
        let se = ExplicitEuler::new(sc, dt, n).unwrap();
        let pe = ExplicitEuler::new(pc, dt, n).unwrap();
        for (x, u) in cases(dt) {
            let xp = SVector::<f64, 6>::from([x[0], x[2], x[4], x[6], x[7], x[9]]);
            let up = SVector::<f64, 2>::new(u[0], u[2]);
            let xs = X::from([x[0], 0.0, x[2], 0.0, x[4], 0.0, x[6], x[7], 0.0, x[9]]);
            let us = U::new(u[0], 0.0, u[2]);
            // State indices of the planar components inside the spatial state.
            let ix = [0, 2, 4, 6, 7, 9];
            let iu = [0, 2];
            let check =
                |a: f64, b: f64| assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{a} vs {b}");
            let (sn, pn) = (
                s.step(&xs, &us, &mut ()).unwrap(),
                p.step(&xp, &up, &mut ()).unwrap(),
            );
            let (sen, pen) = (
                se.step(&xs, &us, &mut ()).unwrap(),
                pe.step(&xp, &up, &mut ()).unwrap(),
            );
            for (i, &j) in ix.iter().enumerate() {
                check(sn[j], pn[i]);
                check(sen[j], pen[i]);
            }
            assert!(sn[1].abs() < 1e-15 && sn[3].abs() < 1e-15);
            let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
            s.linearize(&xs, &us, &(), &mut a, &mut b).unwrap();
            let (mut ap, mut bp) = (SMatrix::zeros(), SMatrix::zeros());
            p.linearize(&xp, &up, &(), &mut ap, &mut bp).unwrap();
            let z = X::from_fn(|i, _| 0.3 + 0.1 * i as f64);
            let zp = SVector::<f64, 6>::from_fn(|i, _| z[ix[i]]);
            let (mut fxx, mut fxu, mut fuu) =
                (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
            s.second_order(&xs, &us, &(), &z, &mut fxx, &mut fxu, &mut fuu)
                .unwrap();
            let (mut pxx, mut pxu, mut puu) =
                (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
            // The planar z·f sees only the planar rows; on the plane the b, wb rows of
            // the spatial f have zero curvature in the planar directions (b ↦ −b symmetry).
            p.second_order(&xp, &up, &(), &zp, &mut pxx, &mut pxu, &mut puu)
                .unwrap();
            for (i, &ii) in ix.iter().enumerate() {
                for (j, &jj) in ix.iter().enumerate() {
                    check(a[(ii, jj)], ap[(i, j)]);
                    check(fxx[(ii, jj)], pxx[(i, j)]);
                }
                for (j, &jj) in iu.iter().enumerate() {
                    check(b[(ii, jj)], bp[(i, j)]);
                    check(fxu[(ii, jj)], pxu[(i, j)]);
                }
            }
            for (i, &ii) in iu.iter().enumerate() {
                for (j, &jj) in iu.iter().enumerate() {
                    check(fuu[(ii, jj)], puu[(i, j)]);
                }
            }
            // The output: (xm, zm) of the spatial crane are the planar (xm, ym).
            let (ys, yp) = (s.output(&xs), p.output(&xp));
            let iy = [0, 2, 3, 5, 6, 8, 9, 11];
            for (i, &j) in iy.iter().enumerate() {
                check(ys[j], yp[i]);
            }
            assert!(ys[1].abs() < 1e-15 && ys[7].abs() < 1e-15);
        }
    }
}

/// `A`, `B` against central differences of the step and the Hessians of `z · f` against
/// central differences of `Aᵀ z`, `Bᵀ z`, for both schemes and 1 and 3 substeps.
#[test]
fn derivatives_match_finite_differences() {
    let dt = 0.05;
    let z = X::from([0.3, -0.7, 0.2, 0.5, 0.25, -0.6, 0.4, 0.1, -0.2, 0.7]);
    for n in [1, 3] {
        let rk = Rk4::new(crane(), dt, n).unwrap();
        let eu = ExplicitEuler::new(crane(), dt, n).unwrap();
        for (x, u) in cases(dt) {
            let (e1, e2) = fd_errors(&rk, &x, &u, &z);
            assert!(e1 < 1e-7 && e2 < 1e-6, "RK4 {n}: {e1} {e2} at {x:?}");
            let (e1, e2) = fd_errors(&eu, &x, &u, &z);
            assert!(e1 < 1e-7 && e2 < 1e-6, "Euler {n}: {e1} {e2} at {x:?}");
        }
    }
}

/// The output's Jacobian and contracted Hessian against central differences.
#[test]
fn output_derivatives_match_finite_differences() {
    let rk = Rk4::new(crane(), 0.05, 1).unwrap();
    let w = Y::from_fn(|i, _| 0.5 - 0.1 * i as f64);
    for (x, _) in cases(0.05) {
        let j = rk.output_jacobian(&x);
        let h = rk.output_hessian_contracted(&x, &w);
        let mut j_fd = SMatrix::<f64, 12, 10>::zeros();
        let mut h_fd = SMatrix::<f64, 10, 10>::zeros();
        for c in 0..10 {
            let mut e = X::zeros();
            e[c] = 1e-6;
            j_fd.set_column(c, &((rk.output(&(x + e)) - rk.output(&(x - e))) / 2e-6));
            e[c] = 1e-5;
            let g = (rk.output_jacobian(&(x + e)) - rk.output_jacobian(&(x - e))).transpose() * w
                / 2e-5;
            h_fd.set_column(c, &g);
        }
        assert!(amax(&(j - j_fd)) < 1e-8, "{}", amax(&(j - j_fd)));
        assert!(amax(&(h - h_fd)) < 1e-7, "{}", amax(&(h - h_fd)));
    }
}

/// `state_from_output` inverts `output` (on the chart) and the output lies on the
/// constraint `|p − R| = r`.
#[test]
fn state_from_output_inverts_the_output() {
    let rk = Rk4::new(crane(), 0.05, 1).unwrap();
    for (x, _) in cases(0.05) {
        let y = rk.output(&x);
        let d = (y[0] - y[3]).hypot(y[1] - y[4]).hypot(y[2] - 1.2);
        assert!((d - y[5]).abs() < 1e-14);
        let back = rk.state_from_output(&y);
        assert!(amax(&(back - x)) < 1e-12, "{back:?} vs {x:?}");
    }
}

/// With the kinematic configuration held (`u` = its value, zero kinematic velocities) and
/// no damping the crane's energy `|p|²/2m + m g zm` is conserved; RK4's drift over 2 s
/// falls like `Δt⁴` (ratio ≈ 16 per halving; 18–20 at these steps, pre-asymptotic) and is
/// below 1e-6 of the swing's energy at `Δt = 0.01`.
#[test]
fn undamped_energy_is_conserved_to_the_schemes_order() {
    let c = SpatialCrane::new(0.3, 9.81, 0.0, 1.2).unwrap();
    let x0 = X::from([0.6, -0.4, 0.5, 1.1, 0.2, -0.1, 0.8, 0.0, 0.0, 0.0]);
    let u = U::new(0.2, -0.1, 0.8);
    let drift = |dt: f64| {
        let rk = Rk4::new(c, dt, 1).unwrap();
        let energy = |x: &X| {
            let y = rk.output(x);
            (y[6] * y[6] + y[7] * y[7] + y[8] * y[8]) / (2.0 * 0.3) + 0.3 * 9.81 * y[2]
        };
        let e0 = energy(&x0);
        let mut x = x0;
        let mut worst_drift: f64 = 0.0;
        for _ in 0..(2.0 / dt).round() as usize {
            x = rk.step(&x, &u, &mut ()).unwrap();
            worst_drift = worst(worst_drift, (energy(&x) - e0).abs());
        }
        worst_drift
    };
    let swing = 0.3 * 9.81 * 0.8; // the scale of the potential energy of the swing (J)
    // Measured: 8.2e-9, 4.1e-10, 2.2e-11 (ratios 20.1, 18.4, approaching 16 from above).
    let (d1, d2, d3) = (drift(0.01), drift(0.005), drift(0.0025));
    assert!(d1 < 1e-6 * swing, "{d1}");
    assert!((14.0..24.0).contains(&(d1 / d2)), "{}", d1 / d2);
    assert!((14.0..24.0).contains(&(d2 / d3)), "{}", d2 / d3);
}

/// The domain: `r ≤ 0` in the state or the input, `|b| ≥ π/2` in the state, and a step
/// that carries `b` past `π/2` are refused; the constructor validates `dt`, `substeps`.
#[test]
fn domain_and_validation() {
    let rk = Rk4::new(crane(), 0.05, 1).unwrap();
    let (x, u) = cases(0.05)[0];
    let mut bad = x;
    bad[6] = 0.0;
    assert!(matches!(
        rk.step(&bad, &u, &mut ()),
        Err(StepError::OutOfDomain("state"))
    ));
    let mut bad = x;
    bad[1] = 1.6;
    assert!(!rk.state_in_domain(&bad));
    assert!(matches!(
        rk.step(&bad, &u, &mut ()),
        Err(StepError::OutOfDomain("state"))
    ));
    let mut bu = u;
    bu[2] = -0.1;
    assert!(matches!(
        rk.step(&x, &bu, &mut ()),
        Err(StepError::OutOfDomain("input"))
    ));
    // Near the pole with a fast rate towards it.
    let mut near = x;
    near[1] = 1.55;
    near[3] = 5.0;
    assert!(rk.step(&near, &u, &mut ()).is_err());
    assert_eq!(Rk4::new(crane(), 0.0, 1).unwrap_err().name, "dt");
    assert_eq!(Rk4::new(crane(), f64::NAN, 1).unwrap_err().name, "dt");
    assert_eq!(Rk4::new(crane(), 0.1, 0).unwrap_err().name, "substeps");
}
