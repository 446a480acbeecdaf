//! The explicit integrators inside the optimizer: PRONTO solves a lateral set-point move
//! of the crane with RK4 and with Euler. With the exact second-order terms (newton) it
//! converges in fewer iterations than with the cost Hessians alone (quasi), and the
//! returned trajectory is a rollout of its inputs.

use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::integrators::{ExplicitEuler, ExplicitRk, ExplicitScheme, Rk4};
use vi_core::pronto::{Budget, InitialGuess, Method, Pronto, Settings, SolveStatus};
use vi_core::{DiscreteSystem, PlanarCrane};

const N: usize = 20;
const DT: f64 = 0.1;

/// Solves the move to `xr = 0.3` with `method`; returns (status, iterations, cost, max
/// distance of the returned states from a re-rollout of the returned inputs).
fn solve<S: ExplicitScheme>(
    sys: ExplicitRk<S, PlanarCrane>,
    method: Method,
) -> (SolveStatus, usize, f64, f64) {
    let q = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from([10.0, 1.0, 10.0, 10.0, 0.1, 0.1]));
    let r = SMatrix::<f64, 2, 2>::identity() * 0.1;
    let mut cost = TrackingCost::new(q, r, q * 10.0, N).unwrap();
    let target = SVector::<f64, 6>::new(0.0, 0.0, 0.3, 1.0, 0.0, 0.0);
    cost.set_reference(&[target; N + 1], &[SVector::<f64, 2>::new(0.3, 1.0); N])
        .unwrap();
    let settings = Settings {
        tolerance: 1e-9,
        max_iterations: 200,
        method,
        ..Settings::default()
    };
    let mut p = Pronto::new(sys, cost, settings).unwrap();
    let x0 = SVector::<f64, 6>::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
    let u0 = [SVector::<f64, 2>::new(0.0, 1.0); N];
    let info = p
        .solve(&x0, InitialGuess::Inputs(&u0), Budget::Unlimited)
        .unwrap();
    let mut x = x0;
    let mut dist = 0.0f64;
    for (k, u) in p.u().iter().enumerate() {
        x = p.system().step(&x, u, &mut ()).unwrap();
        dist = dist.max((x - p.x()[k + 1]).amax());
    }
    (info.status, info.iterations, info.cost, dist)
}

#[test]
fn pronto_solves_with_rk4_and_euler() {
    let rk = Rk4::new(PlanarCrane::SEED, DT, 1).unwrap();
    let eu = ExplicitEuler::new(PlanarCrane::SEED, DT, 2).unwrap();
    for (name, newton, quasi) in [
        ("rk4", solve(rk, Method::Newton), solve(rk, Method::Quasi)),
        ("euler", solve(eu, Method::Newton), solve(eu, Method::Quasi)),
    ] {
        println!("{name}: newton {newton:?}, quasi {quasi:?}");
        assert_eq!(newton.0, SolveStatus::Converged, "{name}");
        assert!(newton.3 < 1e-12, "{name}: not a rollout ({:e})", newton.3);
        assert_eq!(quasi.0, SolveStatus::Converged, "{name} quasi");
        // Same optimum, reached in fewer iterations with the exact second-order terms.
        assert!((newton.2 - quasi.2).abs() < 1e-6 * newton.2, "{name}");
        assert!(
            newton.1 < quasi.1,
            "{name}: newton {} vs quasi {}",
            newton.1,
            quasi.1
        );
    }
}
