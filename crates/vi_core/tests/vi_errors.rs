//! Constructor validation, Newton failure modes and the derivatives' failure modes.

mod common;

use common::amax;

use nalgebra::{SMatrix, SVector};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane, StepError};

#[test]
fn crane_constructor_rejects_bad_parameters() {
    let ok = PlanarCrane::new(0.1244, 9.81, 0.05, 1.0).unwrap();
    assert_eq!(ok, PlanarCrane::SEED);
    assert!(PlanarCrane::new(1.0, 0.0, 0.0, -3.0).is_ok());
    let cases = [
        ((0.0, 9.81, 0.05, 1.0), "mass"),
        ((-1.0, 9.81, 0.05, 1.0), "mass"),
        ((f64::NAN, 9.81, 0.05, 1.0), "mass"),
        ((f64::INFINITY, 9.81, 0.05, 1.0), "mass"),
        ((0.1, f64::NAN, 0.05, 1.0), "gravity"),
        ((0.1, f64::NEG_INFINITY, 0.05, 1.0), "gravity"),
        ((0.1, 9.81, -0.01, 1.0), "damping"),
        ((0.1, 9.81, f64::NAN, 1.0), "damping"),
        ((0.1, 9.81, f64::INFINITY, 1.0), "damping"),
        ((0.1, 9.81, 0.05, f64::NAN), "robot_height"),
        ((0.1, 9.81, 0.05, f64::INFINITY), "robot_height"),
    ];
    for ((m, g, c, h), name) in cases {
        let e = PlanarCrane::new(m, g, c, h).unwrap_err();
        assert_eq!(e.name, name);
        assert!(e.to_string().contains(name), "{e}");
    }
}

#[test]
fn vi_constructor_rejects_bad_settings() {
    for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(CraneVI::new(PlanarCrane::SEED, dt).unwrap_err().name, "dt");
    }
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    assert_eq!(vi.tolerance(), 1e-10);
    assert_eq!(vi.constraint_tolerance(), 1e-10);
    assert_eq!(vi.with_tolerance(0.0).unwrap_err().name, "tolerance");
    assert_eq!(vi.with_tolerance(f64::NAN).unwrap_err().name, "tolerance");
    assert_eq!(
        vi.with_constraint_tolerance(-1.0).unwrap_err().name,
        "constraint_tolerance"
    );
    assert_eq!(
        vi.with_max_iterations(0).unwrap_err().name,
        "max_iterations"
    );
    assert_eq!(vi.with_dt(-1.0).unwrap_err().name, "dt");
    let full = CraneVI::with_options(PlanarCrane::SEED, 0.05, 1e-12, 1e-11, 7).unwrap();
    assert_eq!(
        (
            full.dt(),
            full.tolerance(),
            full.constraint_tolerance(),
            full.max_iterations()
        ),
        (0.05, 1e-12, 1e-11, 7)
    );
    let bad = CraneVI::with_options(PlanarCrane::SEED, 0.05, 1e-12, 1e-11, 0);
    assert_eq!(bad.unwrap_err().name, "max_iterations");
}

fn swing_state() -> (SVector<f64, 8>, SVector<f64, 2>) {
    let th: f64 = 0.4;
    (
        SVector::<f64, 8>::from_column_slice(&[
            th.sin(),
            1.0 - th.cos(),
            0.0,
            1.0,
            0.05,
            -0.02,
            0.0,
            0.0,
        ]),
        SVector::<f64, 2>::new(0.03, 0.98),
    )
}

#[test]
fn too_few_iterations_is_reported() {
    let (x, u) = swing_state();
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let mut data = MidpointStageData::default();
    vi.step(&x, &u, &mut data).unwrap();
    assert!(data.is_valid() && data.iterations() >= 2);
    let vi1 = vi.with_max_iterations(1).unwrap();
    match vi1.step(&x, &u, &mut data) {
        Err(StepError::NewtonDidNotConverge {
            iterations,
            residual,
        }) => {
            assert_eq!(iterations, 1);
            assert!(residual.is_finite() && residual > 0.0);
        }
        other => panic!("expected NewtonDidNotConverge, got {other:?}"),
    }
    assert!(!data.is_valid());
}

#[test]
fn unreachable_constraint_fails_cleanly() {
    // The robot jumps 5 m sideways: the mass cannot reach the string's circle in one step.
    let x = SVector::<f64, 8>::from_column_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let u = SVector::<f64, 2>::new(5.0, 1.0);
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let mut data = MidpointStageData::default();
    let r = vi.step(&x, &u, &mut data);
    println!("unreachable step: {r:?}");
    assert!(
        matches!(r, Err(StepError::NewtonDidNotConverge { .. })),
        "{r:?}"
    );
}

#[test]
fn singular_jacobian_is_reported() {
    // The mass sits exactly at the robot: ∂h/∂q_d(q(k)) = 0, so λ has no effect.
    let x = SVector::<f64, 8>::from_column_slice(&[0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let u = SVector::<f64, 2>::new(0.0, 1.0);
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let mut data = MidpointStageData::default();
    let r = vi.step(&x, &u, &mut data);
    assert!(
        matches!(r, Err(StepError::SingularJacobian { .. })),
        "{r:?}"
    );
}

#[test]
fn non_finite_arguments_are_reported() {
    let (x, u) = swing_state();
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let mut data = MidpointStageData::default();
    let mut xb = x;
    xb[4] = f64::NAN;
    assert_eq!(
        vi.step(&xb, &u, &mut data),
        Err(StepError::NonFinite("state"))
    );
    let mut ub = u;
    ub[1] = f64::INFINITY;
    assert_eq!(
        vi.step(&x, &ub, &mut data),
        Err(StepError::NonFinite("input"))
    );
    // Huge but finite values overflow inside the residual.
    let mut xh = x;
    xh[0] = 1e300;
    let r = vi.step(&xh, &u, &mut data);
    assert!(r.is_err(), "{r:?}");
    assert!(
        vi.step(&x, &u, &mut data)
            .unwrap()
            .iter()
            .all(|v| v.is_finite())
    );
}

#[test]
fn root_jacobian_inverse_inverts_the_del_jacobian() {
    let (x, u) = swing_state();
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let mut data = MidpointStageData::default();
    vi.step(&x, &u, &mut data).unwrap();
    let qd2 = data.q2().fixed_rows::<2>(0).into_owned();
    let j = vi.del_jacobian(&x, &u, &qd2);
    let jinv = vi.del_jacobian_inverse(&x, &data).unwrap();
    let err = amax(&(j * jinv - SMatrix::<f64, 3, 3>::identity()));
    assert!(err < 1e-12, "J J^-1 - I = {err:e}");
}

#[test]
fn derivatives_of_a_failed_or_missing_step_are_errors() {
    let (x, u) = swing_state();
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SMatrix::<f64, 8, 2>::zeros();
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    let never = MidpointStageData::default();
    assert_eq!(
        vi.linearize(&x, &u, &never, &mut a, &mut b),
        Err(StepError::NoRoot)
    );
    // A failed step leaves its data marked invalid, even after an earlier success.
    let mut data = MidpointStageData::default();
    vi.step(&x, &u, &mut data).unwrap();
    let far = SVector::<f64, 2>::new(5.0, 1.0);
    assert!(vi.step(&x, &far, &mut data).is_err());
    assert_eq!(
        vi.second_order(&x, &u, &data, &x, &mut fxx, &mut fxu, &mut fuu),
        Err(StepError::NoRoot)
    );
}

// The singular root's test is a unit test in src/vi/del.rs: it forges a root, which only
// the crate can.
