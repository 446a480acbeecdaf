//! Costs on a nonlinear output (`OutputCost`): value, gradient and Hessian against finite
//! differences; the identity output reproduces `TrackingCost` bit for bit inside the
//! optimizer (trep's reference windows); PRONTO with RK4 and Euler on the crane's tracking
//! output converges to a stationary point of the reduced cost (checked by finite
//! differences of `U ↦ J(rollout(U), U)`), close to the VI's optimum of the same cost.
mod common;

use common::data::{load, vecn, vecs};
use nalgebra::{SMatrix, SVector};
use vi_core::cost::{CostHessian, IdentityOutput, Objective, OutputCost, TrackingCost};
use vi_core::integrators::{ExplicitEuler, ExplicitRk, ExplicitScheme, OutputMap, Rk4};
use vi_core::pronto::{Budget, InitialGuess, Method, Pronto, Settings, SolveStatus};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

fn weights() -> (SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&SVector::from([
        30.0, 20.0, 5.0, 5.0, 2.0, 1.5, 0.5, 0.3,
    ]));
    let r = SMatrix::<f64, 2, 2>::new(0.2, 0.05, 0.05, 0.1);
    (q, r)
}

fn rk4(substeps: usize, dt: f64) -> Rk4 {
    let crane = PlanarCrane::new(0.2, 9.81, 0.08, 1.2).unwrap();
    Rk4::new(crane, dt, substeps).unwrap()
}

#[test]
fn output_cost_derivatives_match_finite_differences() {
    let sys = rk4(2, 0.05);
    let (q, r) = weights();
    let qf = q * 3.0;
    let mut c = OutputCost::with_weights(sys, q, r, qf, 2).unwrap();
    let yref = [
        SVector::<f64, 8>::from([0.1, 0.2, 0.0, 1.0, 0.05, -0.02, 0.1, 0.0]),
        SVector::<f64, 8>::from([0.2, 0.3, 0.1, 0.9, 0.0, 0.03, 0.2, -0.1]),
        SVector::<f64, 8>::from([0.3, 0.25, 0.3, 0.95, -0.04, 0.0, 0.0, 0.1]),
    ];
    let uref = [
        SVector::<f64, 2>::new(0.1, 1.0),
        SVector::<f64, 2>::new(0.2, 0.9),
    ];
    c.set_reference(&yref, &uref).unwrap();
    let x = SVector::<f64, 6>::from([0.4, -0.7, 0.15, 0.85, 0.3, -0.2]);
    let u = SVector::<f64, 2>::new(0.25, 0.8);
    let k = 1;
    // Value: the tracking cost of the output.
    let y = sys.output(&x);
    let e = y - yref[k];
    let eu = u - uref[k];
    let expect = 0.5 * e.dot(&(q * e)) + 0.5 * eu.dot(&(r * eu));
    assert!((c.stage(k, &x, &u) - expect).abs() < 1e-13 * expect);

    let h = 1e-6;
    let (lx, lu) = c.stage_gradient(k, &x, &u);
    let (lxx, lxu, luu) = c.stage_hessian(k, &x, &u, CostHessian::Exact);
    let (gxx, _, _) = c.stage_hessian(k, &x, &u, CostHessian::GaussNewton);
    let jac = sys.output_jacobian(&x);
    assert!((gxx - jac.transpose() * q * jac).amax() < 1e-12 * q.amax());
    assert!(lxx != gxx, "the output's curvature term is missing");
    assert_eq!(lxu, SMatrix::<f64, 6, 2>::zeros());
    assert_eq!(luu, r);
    for i in 0..6 {
        let (mut xp, mut xm) = (x, x);
        xp[i] += h;
        xm[i] -= h;
        let d = (c.stage(k, &xp, &u) - c.stage(k, &xm, &u)) / (2.0 * h);
        assert!((d - lx[i]).abs() < 1e-7 * lx.amax().max(1.0), "l_x[{i}]");
        let dg = (c.stage_gradient(k, &xp, &u).0 - c.stage_gradient(k, &xm, &u).0) / (2.0 * h);
        for j in 0..6 {
            assert!(
                (dg[j] - lxx[(j, i)]).abs() < 1e-6 * lxx.amax(),
                "l_xx[{j},{i}]: fd {} vs {}",
                dg[j],
                lxx[(j, i)]
            );
        }
        let dt = (c.terminal(&xp) - c.terminal(&xm)) / (2.0 * h);
        let mx = c.terminal_gradient(&x);
        assert!((dt - mx[i]).abs() < 1e-7 * mx.amax().max(1.0), "m_x[{i}]");
        let dmx = (c.terminal_gradient(&xp) - c.terminal_gradient(&xm)) / (2.0 * h);
        let mxx = c.terminal_hessian(&x, CostHessian::Exact);
        for j in 0..6 {
            assert!((dmx[j] - mxx[(j, i)]).abs() < 1e-6 * mxx.amax(), "m_xx");
        }
    }
    for i in 0..2 {
        let (mut up, mut um) = (u, u);
        up[i] += h;
        um[i] -= h;
        let d = (c.stage(k, &x, &up) - c.stage(k, &x, &um)) / (2.0 * h);
        assert!((d - lu[i]).abs() < 1e-8, "l_u[{i}]");
    }
}

#[test]
fn state_from_output_inverts_the_output() {
    let sys = rk4(1, 0.1);
    for x in [
        SVector::<f64, 6>::from([0.4, -0.7, 0.15, 0.85, 0.3, -0.2]),
        SVector::<f64, 6>::from([-2.5, 3.0, -1.0, 0.3, 0.0, 0.7]),
        SVector::<f64, 6>::from([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
    ] {
        let back = sys.state_from_output(&sys.output(&x));
        assert!((back - x).amax() < 1e-13, "{x:?} -> {back:?}");
    }
}

/// The reference windows of `window_opt.json` with `TrackingCost` and with `OutputCost` on
/// the identity: every iterate, the history and the gains are identical.
#[test]
fn identity_output_reproduces_tracking_cost_bit_for_bit() {
    let d = load("window_opt.json");
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&vecn::<8>(&d["Q_diag"]));
    let r = SMatrix::<f64, 2, 2>::from_diagonal(&vecn::<2>(&d["R_diag"]));
    for c in d["cases"].as_array().unwrap() {
        let vi = CraneVI::new(PlanarCrane::SEED, c["dt"].as_f64().unwrap()).unwrap();
        let x0: SVector<f64, 8> = vecn(&c["X0"]);
        let xref: Vec<SVector<f64, 8>> = vecs(&c["Xref"]);
        let uref: Vec<SVector<f64, 2>> = vecs(&c["Uref"]);
        let uinit: Vec<SVector<f64, 2>> = vecs(&c["U_init"]);
        let n = uref.len();
        for method in [Method::Newton, Method::Quasi] {
            let s = Settings {
                tolerance: 1e-8,
                max_iterations: 30,
                method,
                ..Settings::default()
            };
            let mut tc = TrackingCost::new(q, r, q, n).unwrap();
            tc.set_reference(&xref, &uref).unwrap();
            let mut oc = OutputCost::with_weights(IdentityOutput, q, r, q, n).unwrap();
            oc.set_reference(&xref, &uref).unwrap();
            let mut a = Pronto::new(vi, tc, s.clone()).unwrap();
            let mut b = Pronto::new(vi, oc, s).unwrap();
            let ia = a
                .solve(&x0, InitialGuess::Inputs(&uinit), Budget::Unlimited)
                .unwrap();
            let ib = b
                .solve(&x0, InitialGuess::Inputs(&uinit), Budget::Unlimited)
                .unwrap();
            assert!(ia.iterations > 1);
            assert_eq!(ia.status, ib.status);
            assert_eq!(ia.iterations, ib.iterations);
            assert_eq!(ia.cost.to_bits(), ib.cost.to_bits());
            assert_eq!(a.x(), b.x());
            assert_eq!(a.u(), b.u());
            assert_eq!(a.gains(), b.gains());
            assert_eq!(a.history(), b.history());
        }
    }
}

/// A lateral move of the VI (20 periods of 0.05 s) as the output reference.
fn move_reference(dt: f64, n: usize) -> (Vec<SVector<f64, 8>>, Vec<SVector<f64, 2>>) {
    let crane = PlanarCrane::new(0.2, 9.81, 0.08, 1.2).unwrap();
    let vi = CraneVI::new(crane, dt).unwrap();
    let us: Vec<SVector<f64, 2>> = (0..n)
        .map(|k| {
            let t = (k + 1) as f64 / n as f64;
            SVector::<f64, 2>::new(0.4 * t * t * (3.0 - 2.0 * t), 1.0 - 0.1 * t)
        })
        .collect();
    let x0 = SVector::<f64, 8>::from([0.0, 0.2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let mut xs = vec![SVector::zeros(); n + 1];
    let mut data = vec![Default::default(); n];
    vi_core::system::rollout(&vi, &x0, &us, &mut xs, &mut data).unwrap();
    (xs, us)
}

/// The reduced cost `U ↦ J(rollout(x0, U), U)`.
fn reduced_cost<S, L>(sys: &S, cost: &L, x0: &SVector<f64, 6>, us: &[SVector<f64, 2>]) -> f64
where
    S: DiscreteSystem<6, 2>,
    L: Objective<6, 2>,
{
    let n = us.len();
    let mut xs = vec![SVector::zeros(); n + 1];
    let mut data = vec![S::StageData::default(); n];
    vi_core::system::rollout(sys, x0, us, &mut xs, &mut data).unwrap();
    cost.value(&xs, us)
}

fn solve_output<S: ExplicitScheme>(
    sys: ExplicitRk<S, PlanarCrane>,
    method: Method,
) -> (SolveStatus, usize, Vec<SVector<f64, 8>>, f64) {
    let (dt, n) = (sys.dt(), 20);
    let (q, r) = weights();
    let (yref, uref) = move_reference(dt, n);
    let mut cost = OutputCost::with_weights(sys, q, r, q, n).unwrap();
    cost.set_reference(&yref, &uref).unwrap();
    let s = Settings {
        tolerance: 1e-10,
        max_iterations: 200,
        method,
        ..Settings::default()
    };
    let mut p = Pronto::new(sys, cost.clone(), s).unwrap();
    // Start at rest, the mass hanging, 0.1 rad away from the reference's start.
    let x0 = SVector::<f64, 6>::from([0.1, 0.0, 0.0, 1.0, 0.0, 0.0]);
    let hold = vec![SVector::<f64, 2>::new(0.0, 1.0); n];
    let info = p
        .solve(&x0, InitialGuess::Inputs(&hold), Budget::Unlimited)
        .unwrap();
    // Stationarity of the reduced cost, by central differences in every input.
    let us = p.u().to_vec();
    let j0 = reduced_cost(&sys, &cost, &x0, &hold);
    let jh = reduced_cost(&sys, &cost, &x0, &us);
    assert!((jh - info.cost).abs() < 1e-12 * j0, "cost of the rollout");
    let h = 1e-6;
    let mut gmax = 0.0f64;
    let mut g0max = 0.0f64;
    for k in 0..n {
        for i in 0..2 {
            let fd = |base: &[SVector<f64, 2>]| {
                let (mut up, mut um) = (base.to_vec(), base.to_vec());
                up[k][i] += h;
                um[k][i] -= h;
                (reduced_cost(&sys, &cost, &x0, &up) - reduced_cost(&sys, &cost, &x0, &um))
                    / (2.0 * h)
            };
            gmax = gmax.max(fd(&us).abs());
            g0max = g0max.max(fd(&hold).abs());
        }
    }
    let ys = p.x().iter().map(|x| sys.output(x)).collect();
    (info.status, info.iterations, ys, gmax / g0max)
}

/// The VI's optimum of the same cost from the same physical start.
fn vi_optimum() -> Vec<SVector<f64, 8>> {
    let n = 20;
    let sys = rk4(1, 0.05);
    let vi = CraneVI::new(*sys.crane(), 0.05).unwrap();
    let (q, r) = weights();
    let (yref, uref) = move_reference(0.05, n);
    let mut cost = TrackingCost::new(q, r, q, n).unwrap();
    cost.set_reference(&yref, &uref).unwrap();
    let s = Settings {
        tolerance: 1e-10,
        max_iterations: 200,
        ..Settings::default()
    };
    let mut p = Pronto::new(vi, cost, s).unwrap();
    let x0 = sys.output(&SVector::<f64, 6>::from([0.1, 0.0, 0.0, 1.0, 0.0, 0.0]));
    let hold = vec![SVector::<f64, 2>::new(0.0, 1.0); n];
    let info = p
        .solve(&x0, InitialGuess::Inputs(&hold), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.status, SolveStatus::Converged);
    p.x().to_vec()
}

#[test]
fn pronto_on_the_output_cost_converges_with_rk4_and_euler() {
    let vi = vi_optimum();
    for (name, newton, quasi) in [
        (
            "rk4",
            solve_output(rk4(1, 0.05), Method::Newton),
            solve_output(rk4(1, 0.05), Method::Quasi),
        ),
        (
            "euler",
            solve_output(
                ExplicitEuler::new(*rk4(1, 0.05).crane(), 0.05, 4).unwrap(),
                Method::Newton,
            ),
            solve_output(
                ExplicitEuler::new(*rk4(1, 0.05).crane(), 0.05, 4).unwrap(),
                Method::Quasi,
            ),
        ),
    ] {
        println!(
            "{name}: newton {:?} {} it, grad {:e}; quasi {:?} {} it, grad {:e}",
            newton.0, newton.1, newton.3, quasi.0, quasi.1, quasi.3
        );
        for (m, r) in [("newton", &newton), ("quasi", &quasi)] {
            assert_eq!(r.0, SolveStatus::Converged, "{name} {m}");
            // The reduced gradient vanished (relative to the start's).
            assert!(
                r.3 < 5e-5,
                "{name} {m}: relative reduced gradient {:e}",
                r.3
            );
        }
        // The same problem on the VI (its state is the output): the optimal positions agree
        // to the integrators' discretization error (measured 4.2 mm for RK4, 5.1 mm for Euler;
        // the start is 0.1 m off the reference).
        let dev = newton
            .2
            .iter()
            .zip(&vi)
            .map(|(a, b)| (a - b).fixed_rows::<4>(0).amax())
            .fold(0.0, f64::max);
        println!("{name}: max position deviation from the VI's optimum {dev:e} m");
        assert!(dev < 1e-2, "{name}: {dev:e}");
    }
}
