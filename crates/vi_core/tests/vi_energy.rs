//! Structural test: the midpoint VI has no secular energy drift on the undamped pendulum
//! (robot at rest), while an explicit RK4 at the same step does.

mod common;

use common::worst;

use nalgebra::SVector;
use vi_core::{CraneVI, DiscreteSystem, Mechanics, MidpointStageData, PlanarCrane};

const STEPS: usize = 100_000;
const DT: f64 = 0.1;
const THETA0: f64 = 0.5;

/// (max |E − E0| over the first 10 %, over the last 10 %) of an energy series.
fn window_errors(e: &[f64], e0: f64) -> (f64, f64) {
    let w = e.len() / 10;
    let max_err = |s: &[f64]| s.iter().map(|v| (v - e0).abs()).fold(0.0, worst);
    (max_err(&e[..w]), max_err(&e[e.len() - w..]))
}

#[test]
fn vi_energy_is_bounded_rk4_drifts() {
    let (m, g, h0, r) = (0.1244, 9.81, 1.0, 1.0);
    let crane = PlanarCrane::new(m, g, 0.0, h0).unwrap();
    let vi = CraneVI::new(crane, DT).unwrap();
    let rho = SVector::<f64, 2>::new(0.0, r);
    let mut x = SVector::<f64, 8>::from_column_slice(&[
        r * THETA0.sin(),
        h0 - r * THETA0.cos(),
        0.0,
        r,
        0.0,
        0.0,
        0.0,
        0.0,
    ]);
    let mut data = MidpointStageData::default();
    let mut e_vi = Vec::with_capacity(STEPS);
    let mut max_h = 0.0f64;
    let mut max_res = 0.0f64;
    for _ in 0..STEPS {
        let xn = vi.step(&x, &rho, &mut data).unwrap();
        let q1 = x.fixed_rows::<4>(0).into_owned();
        let q2 = xn.fixed_rows::<4>(0).into_owned();
        // Energy at the step midpoint with the difference-quotient velocity.
        e_vi.push(crane.energy(&((q1 + q2) * 0.5), &((q2 - q1) / DT)));
        max_h = worst(max_h, crane.constraint(&q2)[0].abs());
        let r = vi.del_residual(&x, &rho, &xn.fixed_rows::<2>(0).into_owned(), data.lambda());
        max_res = worst(max_res, r.fixed_rows::<2>(0).norm());
        x = xn;
    }
    assert!(max_h <= 1e-10, "|h| {max_h:e}");
    assert!(max_res < 1e-10, "DEL residual {max_res:e}");

    // RK4 on the same continuous pendulum, θ'' = −(g/r) sin θ, energy ½ m r² θ̇² + m g y.
    let energy = |th: f64, om: f64| 0.5 * m * r * r * om * om + m * g * (h0 - r * th.cos());
    let rhs = |th: f64, om: f64| (om, -(g / r) * th.sin());
    let (mut th, mut om) = (THETA0, 0.0);
    let mut e_rk = Vec::with_capacity(STEPS);
    for _ in 0..STEPS {
        let k1 = rhs(th, om);
        let k2 = rhs(th + 0.5 * DT * k1.0, om + 0.5 * DT * k1.1);
        let k3 = rhs(th + 0.5 * DT * k2.0, om + 0.5 * DT * k2.1);
        let k4 = rhs(th + DT * k3.0, om + DT * k3.1);
        th += DT / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        om += DT / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        e_rk.push(energy(th, om));
    }

    let e_exact = energy(THETA0, 0.0);
    let (vi_first, vi_last) = window_errors(&e_vi, e_vi[0]);
    let (rk_first, rk_last) = window_errors(&e_rk, e_exact);
    println!("energy E0 = {e_exact:.6} J, {STEPS} steps at dt = {DT}");
    println!("midpoint VI: max |E - E0| first 10% {vi_first:.3e}, last 10% {vi_last:.3e}");
    println!("RK4        : max |E - E0| first 10% {rk_first:.3e}, last 10% {rk_last:.3e}");
    println!("max |h| {max_h:.3e}, max DEL residual {max_res:.3e}");
    // VI: bounded, no growth between the windows, small relative to E0.
    assert!(vi_last <= 1.5 * vi_first + 1e-9, "VI energy error grew");
    assert!(vi_last < 0.1 * e_exact);
    // RK4: clear secular drift, far larger than its early error and than the VI's.
    assert!(rk_last > 3.0 * rk_first, "RK4 did not drift");
    assert!(
        rk_last > 5.0 * vi_last,
        "RK4 drift not clearly larger than the VI error"
    );
}
