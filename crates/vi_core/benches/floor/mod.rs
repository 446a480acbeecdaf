//! The bare-metal floor the speed targets refer to: the crane's midpoint step
//! written out by hand on plain `[f64; N]` arrays (residual, the 3 × 3 Jacobian solved in
//! closed form by eliminating its constant diagonal block, the same start and stopping
//! rule, the Legendre transform), with no traits and no generic code. Timed in the same
//! run as `step` (criterion) or counted next to it (callgrind), it gives the ratio the
//! targets are stated in (≤ 1.5x), which survives the shared machine's load swings.
//!
//! Also the benchmark states and data shared by `benches/vi.rs`, `benches/riccati.rs` and
//! `examples/hot_path.rs`.
#![allow(dead_code)] // each bench uses part of it

pub mod iteration;

use nalgebra::{SMatrix, SVector};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData};

/// The benchmarks' swinging state at 10 Hz (3 Newton updates), its input and a covector
/// `z` for the second-order terms.
pub fn swinging() -> (SVector<f64, 8>, SVector<f64, 2>, SVector<f64, 8>) {
    let (th, r, xr) = (0.35f64, 0.9, 0.1);
    let x = SVector::<f64, 8>::from_column_slice(&[
        xr + r * th.sin(),
        1.0 - r * th.cos(),
        xr,
        r,
        0.06,
        0.02,
        0.2,
        -0.1,
    ]);
    let u = SVector::<f64, 2>::new(xr + 0.02, r - 0.01);
    let z = SVector::<f64, 8>::from_column_slice(&[0.3, -0.7, 0.2, 0.5, 1.1, -0.4, 0.25, -0.6]);
    (x, u, z)
}

/// The planar swinging state turned by 0.6 rad about the vertical, plus an out-of-plane
/// momentum: a 3-D swing (state, input, covector).
pub fn spatial_swinging() -> (SVector<f64, 12>, SVector<f64, 3>, SVector<f64, 12>) {
    let (x, u, z) = swinging();
    let (s, c) = 0.6f64.sin_cos();
    let x3 = SVector::<f64, 12>::from_column_slice(&[
        c * x[0],
        s * x[0],
        x[1],
        c * x[2],
        s * x[2],
        x[3],
        c * x[4] - s * 0.03,
        s * x[4] + c * 0.03,
        x[5],
        c * x[6],
        s * x[6],
        x[7],
    ]);
    let u3 = SVector::<f64, 3>::new(c * u[0], s * u[0], u[1]);
    let z3 = SVector::<f64, 12>::from_fn(|i, _| z[i % 8] * if i % 2 == 0 { 1.0 } else { -0.8 });
    (x3, u3, z3)
}

/// The crane at rest below the robot, with its input: the step takes a single Newton
/// update (the per-call overhead).
pub fn at_rest() -> (SVector<f64, 8>, SVector<f64, 2>) {
    (
        SVector::from_column_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        SVector::<f64, 2>::new(0.0, 1.0),
    )
}

/// `vi`'s linearizations `(A_k, B_k)` along the rollout of `n` steps of a smooth lateral
/// input from rest: the Riccati benchmarks' data.
#[allow(clippy::type_complexity)]
pub fn lateral_linearizations(
    vi: &CraneVI,
    n: usize,
) -> (Vec<SMatrix<f64, 8, 8>>, Vec<SMatrix<f64, 8, 2>>) {
    let mut x = at_rest().0;
    let mut a = vec![SMatrix::zeros(); n];
    let mut b = vec![SMatrix::zeros(); n];
    for k in 0..n {
        let u = SVector::<f64, 2>::new(0.3 * (0.2 * (k + 1) as f64).sin(), 1.0);
        let mut d = MidpointStageData::default();
        let xn = vi.step(&x, &u, &mut d).unwrap();
        vi.linearize(&x, &u, &d, &mut a[k], &mut b[k]).unwrap();
        x = xn;
    }
    (a, b)
}

/// The floor for `vi`'s crane and time step, after checking that it computes the same step
/// as `vi` from `(x, u)` (the same state to 1e-12 with the same Newton updates): a floor
/// is only a floor if it does the same work.
pub fn matching(vi: &CraneVI, x: &SVector<f64, 8>, u: &SVector<f64, 2>) -> Crane {
    let c = vi.mechanics();
    let cr = Crane {
        m: c.mass(),
        g: c.gravity(),
        c: c.damping(),
        h0: c.robot_height(),
        dt: vi.dt(),
    };
    let mut data = MidpointStageData::default();
    let xn = vi.step(x, u, &mut data).unwrap();
    let (xf, iterations) = step(&cr, &arr(x), &arr(u)).unwrap();
    assert_eq!(iterations, data.iterations());
    assert!(xn.iter().zip(xf).all(|(a, b)| (a - b).abs() < 1e-12));
    cr
}

/// A vector's entries as an array.
pub fn arr<const N: usize>(v: &SVector<f64, N>) -> [f64; N] {
    v.as_slice().try_into().unwrap()
}

/// The crane's parameters and the time step.
pub struct Crane {
    pub m: f64,
    pub g: f64,
    pub c: f64,
    pub h0: f64,
    pub dt: f64,
}

/// Returns the next state and the number of Newton updates. Never inlined, so that a
/// benchmark loop cannot hoist the per-step setup out of its calls.
#[inline(never)]
pub fn step(cr: &Crane, x: &[f64; 8], u: &[f64; 2]) -> Option<([f64; 8], usize)> {
    let (xm1, ym1, xr1, r1, px, py) = (x[0], x[1], x[2], x[3], x[4], x[5]);
    let (xr2, r2) = (u[0], u[1]);
    let (m, c, dt) = (cr.m, cr.c, cr.dt);
    let inv_dt = 1.0 / dt;
    let k = -(m * inv_dt + c);
    let inv_k = 1.0 / k;
    // ∂h/∂q_d at q(k), fixed over the step.
    let (ga, gb) = (2.0 * (xm1 - xr1), 2.0 * (ym1 - cr.h0));
    let (mut xm2, mut ym2, mut lam) = (xm1, ym1, 0.0);
    let mut it = 0;
    loop {
        let (vx, vy) = ((xm2 - xm1) * inv_dt, (ym2 - ym1) * inv_dt);
        let f0 = px - m * vx - dt * c * vx - ga * lam;
        let f1 = py - 0.5 * dt * m * cr.g - m * vy - dt * c * vy - gb * lam;
        let (dx2, dy2) = (xm2 - xr2, ym2 - cr.h0);
        let f2 = dx2 * dx2 + dy2 * dy2 - r2 * r2;
        if f0 * f0 + f1 * f1 < 1e-20 && f2.abs() < 1e-10 {
            break;
        }
        if it >= 50 || !(f0 + f1 + f2).is_finite() {
            return None;
        }
        // J = [[κ, 0, −ga], [0, κ, −gb], [2 dx2, 2 dy2, 0]], κ = −(m/Δt + c):
        // eliminate the two dynamic rows into the constraint row.
        let (c2, e2) = (2.0 * dx2, 2.0 * dy2);
        let s = c2 * ga + e2 * gb;
        if s == 0.0 {
            return None;
        }
        let dl = (k * f2 - c2 * f0 - e2 * f1) / s;
        let d = [(f0 + ga * dl) * inv_k, (f1 + gb * dl) * inv_k, dl];
        xm2 -= d[0];
        ym2 -= d[1];
        lam -= d[2];
        it += 1;
    }
    let (vx, vy) = ((xm2 - xm1) * inv_dt, (ym2 - ym1) * inv_dt);
    let next = [
        xm2,
        ym2,
        xr2,
        r2,
        m * vx,
        m * vy - 0.5 * dt * m * cr.g,
        (xr2 - xr1) * inv_dt,
        (r2 - r1) * inv_dt,
    ];
    Some((next, it))
}
