//! The bare-metal floor the speed targets refer to: the crane's midpoint step
//! written out by hand on plain `[f64; N]` arrays (residual, the 3 × 3 Jacobian solved in
//! closed form by eliminating its constant diagonal block, the same start and stopping
//! rule, the Legendre transform), with no traits and no generic code. Timed in the same
//! run as `step` (criterion) or counted next to it (callgrind), it gives the ratio the
//! targets are stated in (≤ 1.5x), which survives the shared machine's load swings.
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
