//! The explicit integrators against independent facts: the Cartesian equations of motion
//! and the string impulse at a knot, their convergence orders, energy conservation of the
//! undamped crane, agreement with the midpoint VI, and the constructor's validation.

use nalgebra::SVector;
use vi_core::integrators::{ExplicitEuler, OutputMap, Rk4};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane, StepError};

/// Mass velocity of the planar state `[θ, ω, xr, r, vxr, vr]`.
fn mass_velocity(x: &SVector<f64, 6>) -> (f64, f64) {
    let (s, c) = x[0].sin_cos();
    (
        x[4] + x[5] * s + x[3] * c * x[1],
        -x[5] * c + x[3] * s * x[1],
    )
}

/// A fixed list of states and inputs (r > 0 over the period).
fn cases(dt: f64) -> Vec<(SVector<f64, 6>, SVector<f64, 2>)> {
    let mut out = Vec::new();
    for (i, th) in [-1.1, -0.4, 0.0, 0.3, 0.9, 2.5].into_iter().enumerate() {
        let f = i as f64;
        let x = SVector::<f64, 6>::new(
            th,
            0.7 - 0.3 * f,
            -0.5 + 0.2 * f,
            0.4 + 0.15 * f,
            0.8 - 0.35 * f,
            -0.3 + 0.1 * f,
        );
        let u = SVector::<f64, 2>::new(x[2] + dt * (1.2 - 0.5 * f), x[3] + dt * (0.2 * f - 0.4));
        out.push((x, u));
    }
    out
}

/// θ̈ equals the tangential component of the Cartesian Newton equation
/// `m p̈ = −m g ŷ − c ṗ + T e` (tension `T` along the string), with the mass acceleration
/// `p̈·t = 2 ṙ θ̇ + r θ̈` for constant kinematic velocities.
#[test]
fn angular_acceleration_is_the_cartesian_tangential_equation() {
    let crane = PlanarCrane::new(0.3, 9.81, 0.2, 1.0).unwrap();
    let rk = Rk4::new(crane, 0.1, 1).unwrap();
    for (x, _) in cases(0.1) {
        let (th, om, r, vx, vr) = (x[0], x[1], x[3], x[4], x[5]);
        let (s, c) = th.sin_cos();
        let (vmx, vmy) = mass_velocity(&x);
        // Unit tangent t = ∂p/∂θ / r = (cos θ, sin θ).
        let a_t = -9.81 * s - (0.2 / 0.3) * (vmx * c + vmy * s);
        let expect = (a_t - 2.0 * vr * om) / r;
        let got = rk.angular_acceleration(th, om, r, vx, vr);
        assert!((got - expect).abs() < 1e-12, "{got} vs {expect}");
    }
}

/// The jump at a knot is the string impulse: the Cartesian mass velocity changes only along
/// the string, by the amount that makes the string's rate equal the new `ṙ`.
#[test]
fn jump_is_the_string_impulse() {
    let dt = 0.1;
    let rk = Rk4::new(PlanarCrane::SEED, dt, 1).unwrap();
    for (x, u) in cases(dt) {
        let xp = rk.jump(&x, &u);
        assert_eq!((xp[0], xp[2], xp[3]), (x[0], x[2], x[3]));
        assert_eq!(xp[4], (u[0] - x[2]) / dt);
        assert_eq!(xp[5], (u[1] - x[3]) / dt);
        let (s, c) = x[0].sin_cos();
        let e = (s, -c); // from the robot to the mass
        let (vm, vp) = (mass_velocity(&x), mass_velocity(&xp));
        // Normal (tangential-to-the-circle) component continuous.
        let tangential = |v: (f64, f64)| v.0 * c + v.1 * s;
        assert!(
            (tangential(vp) - tangential(vm)).abs() < 1e-13,
            "normal velocity jumped: {} -> {}",
            tangential(vm),
            tangential(vp)
        );
        // Independently: v⁺ = v⁻ + λ e with (v⁺ − v_robot⁺)·e = ṙ⁺.
        let lambda = xp[5] - ((vm.0 - xp[4]) * e.0 + vm.1 * e.1);
        let cart = (vm.0 + lambda * e.0, vm.1 + lambda * e.1);
        assert!(
            (cart.0 - vp.0).abs() < 1e-13 && (cart.1 - vp.1).abs() < 1e-13,
            "{cart:?} vs {vp:?}"
        );
        // After the jump the mass moves along the string at the string rate.
        let along = (vp.0 - xp[4]) * e.0 + vp.1 * e.1;
        assert!((along - xp[5]).abs() < 1e-13);
    }
}

/// A smooth input sequence of `n` periods from `x0`'s kinematic configuration.
fn inputs(x0: &SVector<f64, 6>, dt: f64, n: usize) -> Vec<SVector<f64, 2>> {
    (1..=n)
        .map(|k| {
            let t = k as f64 * dt;
            SVector::<f64, 2>::new(x0[2] + 0.3 * (2.0 * t).sin(), x0[3] - 0.2 * (1.5 * t).sin())
        })
        .collect()
}

fn rollout<S: DiscreteSystem<6, 2>>(
    s: &S,
    x0: &SVector<f64, 6>,
    us: &[SVector<f64, 2>],
) -> Vec<SVector<f64, 6>> {
    let mut xs = vec![*x0];
    let mut d = S::StageData::default();
    for u in us {
        let xn = s.step(xs.last().unwrap(), u, &mut d).unwrap();
        xs.push(xn);
    }
    xs
}

fn max_dist(a: &[SVector<f64, 6>], b: &[SVector<f64, 6>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

/// Observed orders log2(e(n)/e(2n)) for substep counts `ns` against a fine RK4 reference,
/// for the same 10 periods of inputs (the discrete problem does not change with `n`).
fn orders(make: impl Fn(usize) -> Vec<SVector<f64, 6>>, ns: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let reference = Rk4::new(PlanarCrane::SEED, 0.1, 2048).unwrap();
    let x0 = SVector::<f64, 6>::new(0.4, -0.5, 0.0, 0.8, 0.2, 0.0);
    let us = inputs(&x0, 0.1, 10);
    let xr = rollout(&reference, &x0, &us);
    let errs: Vec<f64> = ns.iter().map(|&n| max_dist(&make(n), &xr)).collect();
    let slopes = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (errs, slopes)
}

fn sci(v: &[f64]) -> String {
    v.iter()
        .map(|e| format!("{e:.3e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn rk4_converges_with_order_four() {
    let x0 = SVector::<f64, 6>::new(0.4, -0.5, 0.0, 0.8, 0.2, 0.0);
    let us = inputs(&x0, 0.1, 10);
    let (errs, slopes) = orders(
        |n| rollout(&Rk4::new(PlanarCrane::SEED, 0.1, n).unwrap(), &x0, &us),
        &[1, 2, 4, 8, 16],
    );
    println!("RK4 errors {}, observed orders {slopes:.3?}", sci(&errs));
    assert!(errs[4] < 1e-7 && errs[4] > 1e-13, "{errs:?}");
    for s in &slopes[1..] {
        assert!((3.7..4.3).contains(s), "order {s}");
    }
}

#[test]
fn euler_converges_with_order_one() {
    let x0 = SVector::<f64, 6>::new(0.4, -0.5, 0.0, 0.8, 0.2, 0.0);
    let us = inputs(&x0, 0.1, 10);
    let (errs, slopes) = orders(
        |n| {
            rollout(
                &ExplicitEuler::new(PlanarCrane::SEED, 0.1, n).unwrap(),
                &x0,
                &us,
            )
        },
        &[16, 32, 64, 128, 256],
    );
    println!("Euler errors {}, observed orders {slopes:.3?}", sci(&errs));
    for s in &slopes[1..] {
        assert!((0.9..1.1).contains(s), "order {s}");
    }
}

/// Undamped crane, robot at rest: the energy `½ m r² ω² + m g (h − r cos θ)` drifts over
/// 20 s by an amount that is small and falls at least like Δt⁴. (Observed: like Δt⁵, the
/// secular drift of RK4 on an oscillation, whose amplitude error per step is O(Δt⁶) as for
/// the harmonic oscillator, `|R(iωΔt)|² = 1 − (ωΔt)⁶/72 + …`.)
#[test]
fn rk4_energy_drift_is_small_and_fourth_order() {
    let (m, g, h) = (0.1244, 9.81, 1.0);
    let crane = PlanarCrane::new(m, g, 0.0, h).unwrap();
    let energy =
        |x: &SVector<f64, 6>| 0.5 * m * x[3] * x[3] * x[1] * x[1] + m * g * (h - x[3] * x[0].cos());
    let x0 = SVector::<f64, 6>::new(0.8, 0.0, 0.1, 0.7, 0.0, 0.0);
    // Scale: the swing's energy above the rest position.
    let swing = energy(&x0) - m * g * (h - x0[3]);
    let drift = |dt: f64| {
        let rk = Rk4::new(crane, dt, 1).unwrap();
        let n = (20.0 / dt).round() as usize;
        let u = SVector::<f64, 2>::new(x0[2], x0[3]);
        let xs = rollout(&rk, &x0, &vec![u; n]);
        xs.iter()
            .map(|x| (energy(x) - energy(&x0)).abs())
            .fold(0.0, f64::max)
            / swing
    };
    let (d1, d2, d3) = (drift(0.1), drift(0.05), drift(0.025));
    println!("relative energy drift over 20 s: dt 0.1 {d1:.3e}, 0.05 {d2:.3e}, 0.025 {d3:.3e}");
    assert!(d1 < 1e-2, "{d1:e}");
    for ratio in [d1 / d2, d2 / d3] {
        let order = ratio.log2();
        assert!((3.8..5.3).contains(&order), "drift order {order}");
    }
}

/// For small Δt the RK4 trajectory (through the output map) and the midpoint VI's of the
/// same inputs agree to O(Δt²) in the mass positions and the momentum normal to the string,
/// undamped (with damping the VI is first order). RK4's own error is O(Δt⁴), so the
/// difference is the VI's second-order global error; no constant is assumed: it is checked
/// by its ratio on halving Δt (4 for order 2) and by its size at the finest step. The
/// kinematic rows agree to round-off.
#[test]
fn rk4_and_vi_agree_to_second_order() {
    let crane = PlanarCrane::new(0.1244, 9.81, 0.0, 1.0).unwrap();
    let x0 = SVector::<f64, 6>::new(0.3, 0.0, 0.1, 0.8, 0.0, 0.0);
    let horizon = 2.0;
    let diffs = |dt: f64| {
        let n = (horizon / dt).round() as usize;
        let us: Vec<SVector<f64, 2>> = (1..=n)
            .map(|k| {
                let t = k as f64 * dt;
                SVector::<f64, 2>::new(0.1 + 0.3 * (2.0 * t).sin(), 0.8 - 0.2 * (1.5 * t).sin())
            })
            .collect();
        let rk = Rk4::new(crane, dt, 1).unwrap();
        let vi = CraneVI::new(crane, dt).unwrap();
        let xs = rollout(&rk, &x0, &us);
        // At rest at t₀⁻, the VI's state is exactly the output of the minimal state.
        let mut xv = rk.output(&x0);
        let mut d = MidpointStageData::default();
        let (mut pos, mut mom, mut mom_full) = (0.0f64, 0.0f64, 0.0f64);
        for (k, u) in us.iter().enumerate() {
            xv = vi.step(&xv, u, &mut d).unwrap();
            let y = rk.output(&xs[k + 1]);
            pos = pos.max((y[0] - xv[0]).abs().max((y[1] - xv[1]).abs()));
            // Momentum normal to the string, each at its own configuration.
            let normal = |p: &SVector<f64, 8>| ((p[0] - p[2]) * p[5] - (p[1] - 1.0) * p[4]) / p[3];
            mom = mom.max((normal(&y) - normal(&xv)).abs());
            mom_full = mom_full.max((y[4] - xv[4]).abs().max((y[5] - xv[5]).abs()));
            assert!((y.fixed_rows::<2>(2) - xv.fixed_rows::<2>(2)).amax() < 1e-12);
            assert!((y.fixed_rows::<2>(6) - xv.fixed_rows::<2>(6)).amax() < 1e-9);
        }
        (pos, mom, mom_full)
    };
    let (p1, m1, f1) = diffs(0.02);
    let (p2, m2, f2) = diffs(0.01);
    let (p3, m3, f3) = diffs(0.005);
    println!("RK4 vs VI, max |Δ position|: {p1:.3e} {p2:.3e} {p3:.3e}");
    println!("RK4 vs VI, max |Δ normal momentum|: {m1:.3e} {m2:.3e} {m3:.3e}");
    println!("RK4 vs VI, max |Δ momentum|: {f1:.3e} {f2:.3e} {f3:.3e}");
    for ratio in [p1 / p2, p2 / p3] {
        assert!((3.5..4.5).contains(&ratio), "position ratio {ratio}");
    }
    for ratio in [m1 / m2, m2 / m3] {
        assert!((3.5..4.5).contains(&ratio), "normal momentum ratio {ratio}");
    }
    // The VI's full momentum is first order: the string's tension impulse acts at the left
    // end of its step (the multiplier is at q_k), so p_{k+1} lacks about Δt/2 times the
    // tension along the string, which the next step's constraint impulse overrides.
    for ratio in [f1 / f2, f2 / f3] {
        assert!((1.8..2.2).contains(&ratio), "momentum ratio {ratio}");
    }
    let tension_half_impulse = 0.5 * 0.005 * 0.1244 * 9.81;
    assert!(f3 < 3.0 * tension_half_impulse, "{f3:e}");
    assert!(p3 < 1e-4 && m3 < 1e-4, "{p3:e} {m3:e}");
}

#[test]
fn invalid_settings_are_rejected() {
    let c = PlanarCrane::SEED;
    for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let e = Rk4::new(c, dt, 1).unwrap_err();
        assert_eq!(e.name, "dt");
        assert_eq!(ExplicitEuler::new(c, dt, 1).unwrap_err().name, "dt");
    }
    let e = Rk4::new(c, 0.1, 0).unwrap_err();
    assert_eq!((e.name, e.value), ("substeps", 0.0));
    assert_eq!(ExplicitEuler::new(c, 0.1, 0).unwrap_err().name, "substeps");
    // The crane's parameters are validated by its constructor.
    assert_eq!(
        PlanarCrane::new(f64::NAN, 9.81, 0.0, 1.0).unwrap_err().name,
        "mass"
    );
    assert_eq!(
        PlanarCrane::new(1.0, f64::INFINITY, 0.0, 1.0)
            .unwrap_err()
            .name,
        "gravity"
    );
    assert_eq!(
        PlanarCrane::new(1.0, 9.81, f64::NAN, 1.0).unwrap_err().name,
        "damping"
    );
    assert_eq!(
        PlanarCrane::new(1.0, 9.81, 0.0, f64::NAN).unwrap_err().name,
        "robot_height"
    );
    let rk = Rk4::new(c, 0.1, 3).unwrap();
    assert_eq!((rk.dt(), rk.substeps(), rk.scheme_name()), (0.1, 3, "rk4"));
}

/// A string length `r ≤ 0` at either end of the period (or NaN) is outside the declared
/// domain and refused by the step and the derivatives; a rollout stops there.
#[test]
fn string_length_must_stay_positive() {
    let rk = Rk4::new(PlanarCrane::SEED, 0.1, 1).unwrap();
    let good = SVector::<f64, 6>::new(0.1, 0.0, 0.0, 0.5, 0.0, 0.0);
    let u_good = SVector::<f64, 2>::new(0.0, 0.5);
    let mut bad_x = good;
    bad_x[3] = 0.0;
    let mut nan_x = good;
    nan_x[3] = f64::NAN;
    let bad_u = SVector::<f64, 2>::new(0.0, -0.1);
    assert!(!rk.state_in_domain(&bad_x) && !rk.state_in_domain(&nan_x));
    assert!(
        !rk.input_in_domain(&bad_u) && !rk.input_in_domain(&SVector::<f64, 2>::new(0.0, f64::NAN))
    );
    assert!(rk.state_in_domain(&good) && rk.input_in_domain(&u_good));
    assert_eq!(
        <Rk4 as DiscreteSystem<6, 2>>::DOMAIN,
        "a string length r > 0"
    );
    for (x, u, what) in [
        (bad_x, u_good, "state"),
        (nan_x, u_good, "state"),
        (good, bad_u, "input"),
    ] {
        assert_eq!(rk.step(&x, &u, &mut ()), Err(StepError::OutOfDomain(what)));
        let (mut a, mut b) = (Default::default(), Default::default());
        assert!(rk.linearize(&x, &u, &(), &mut a, &mut b).is_err());
        let (mut fxx, mut fxu, mut fuu) =
            (Default::default(), Default::default(), Default::default());
        let z = SVector::<f64, 6>::repeat(1.0);
        assert!(
            rk.second_order(&x, &u, &(), &z, &mut fxx, &mut fxu, &mut fuu)
                .is_err()
        );
    }
    assert!(rk.step(&good, &u_good, &mut ()).is_ok());
    // The generic rollout refuses the input before stepping.
    let mut xs = [good; 3];
    let us = [u_good, bad_u];
    assert_eq!(
        vi_core::system::rollout(&rk, &good, &us, &mut xs, &mut [(), ()]),
        Err((1, StepError::OutOfDomain("input")))
    );
    // A non-finite angle gives a non-finite state, refused too.
    let mut nan_th = good;
    nan_th[0] = f64::NAN;
    assert_eq!(
        rk.step(&nan_th, &u_good, &mut ()),
        Err(StepError::NonFinite("state"))
    );
}
