//! The continuous dynamics of a `Mechanics` (mechanics::continuous) against the crane's
//! equations of motion derived by hand in minimal coordinates (the string angle θ, the
//! model of `python/craneopt/plant.py`): accelerations, the velocity jump at a change of
//! the kinematic velocities, momenta and the projection onto the constraint.

mod common;

use nalgebra::{SVector, Vector2, Vector4};
use proptest::prelude::*;
use vi_core::mechanics::continuous::ContinuousDynamics;
use vi_core::mechanics::{Mechanics, PlanarCrane, SpatialCrane};

const M: f64 = 0.1244;
const G: f64 = 9.81;
const C: f64 = 0.05;
const H0: f64 = 1.1;

fn crane() -> PlanarCrane {
    PlanarCrane::new(M, G, C, H0).unwrap()
}

/// The planar crane's (q, q̇) at angle θ, rate ω, robot xr, length r and kinematic
/// velocities (vxr, vr): q = [xm, ym, xr, r].
fn phase(th: f64, om: f64, xr: f64, r: f64, vxr: f64, vr: f64) -> (Vector4<f64>, Vector4<f64>) {
    let (s, c) = th.sin_cos();
    let q = Vector4::new(xr + r * s, H0 - r * c, xr, r);
    let v = Vector4::new(vxr + vr * s + r * c * om, -vr * c + r * s * om, vxr, vr);
    (q, v)
}

proptest! {
    #![proptest_config(common::proptest_config(64, 0))]

    #[test]
    fn planar_accelerations_are_the_string_angle_equation(
        th in -1.2f64..1.2, om in -2.0f64..2.0, xr in -1.0f64..1.0, r in 0.3f64..2.0,
        vxr in -1.0f64..1.0, vr in -0.5f64..0.5,
    ) {
        let (q, v) = phase(th, om, xr, r, vxr, vr);
        let a = crane().accelerations(&q, &v, &SVector::<f64, 0>::zeros(), 0.0).unwrap();
        // θ̈ of the hand derivation (r̈ = ẍr = 0), then the mass's Cartesian acceleration.
        let (s, c) = th.sin_cos();
        let thdd = -(2.0 * vr * om + G * s + (C / M) * (vxr * c + r * om)) / r;
        let ax = 2.0 * vr * c * om + r * (c * thdd - s * om * om);
        let ay = 2.0 * vr * s * om + r * (s * thdd + c * om * om);
        prop_assert!((a[0] - ax).abs() < 1e-11 * (1.0 + ax.abs()), "{} vs {}", a[0], ax);
        prop_assert!((a[1] - ay).abs() < 1e-11 * (1.0 + ay.abs()), "{} vs {}", a[1], ay);
    }

    #[test]
    fn a_jump_of_the_robot_keeps_the_velocity_across_the_string(
        th in -1.2f64..1.2, om in -2.0f64..2.0, r in 0.3f64..2.0,
        vxr in -1.0f64..1.0, vr in -0.5f64..0.5, vxr_new in -1.0f64..1.0, vr_new in -0.5f64..0.5,
    ) {
        let (q, v) = phase(th, om, 0.2, r, vxr, vr);
        let vd = crane().velocity_jump(&q, &v, &Vector2::new(vxr_new, vr_new)).unwrap();
        // The mass velocity's component across the string is continuous (no impulse there),
        // the radial one follows the string: the state of the same θ, θ̇' with the new
        // kinematic velocities, θ̇' from the continuity (plant.py's knot rule).
        let c = th.cos();
        let om_new = (vxr * c + r * om - vxr_new * c) / r;
        let (_, v_new) = phase(th, om_new, 0.2, r, vxr_new, vr_new);
        prop_assert!((vd[0] - v_new[0]).abs() < 1e-12 && (vd[1] - v_new[1]).abs() < 1e-12);
        // On the velocity constraint afterwards.
        let mut full = v_new;
        full[0] = vd[0];
        full[1] = vd[1];
        let jv = crane().constraint_jacobian(&q) * full;
        prop_assert!(jv[0].abs() < 1e-12);
    }

    #[test]
    fn momenta_invert(
        th in -1.2f64..1.2, om in -2.0f64..2.0, r in 0.3f64..2.0,
        vxr in -1.0f64..1.0, vr in -0.5f64..0.5,
    ) {
        let (q, v) = phase(th, om, 0.0, r, vxr, vr);
        let p = crane().lagrangian_gradient(&q, &v).v.fixed_rows::<2>(0).into_owned();
        let vd = crane().velocity_of_momentum(&q, &p, &Vector2::new(vxr, vr)).unwrap();
        prop_assert!((vd[0] - v[0]).abs() < 1e-14 && (vd[1] - v[1]).abs() < 1e-14);
    }
}

#[test]
fn baumgarte_terms_pull_towards_the_constraint() {
    // Off the constraint (the string 1 cm too long for the mass's position) and at rest:
    // the stabilized acceleration along the string points back to it, the exact one only
    // holds the (zero) velocity on the constraint's tangent.
    let (mut q, v) = phase(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
    q[3] = 1.01; // h = 1 - 1.01^2 < 0: the mass must move away from the robot (down)
    let none = SVector::<f64, 0>::zeros();
    let exact = crane().accelerations(&q, &v, &none, 0.0).unwrap();
    let pulled = crane().accelerations(&q, &v, &none, 10.0).unwrap();
    assert!(
        (exact[1] - 0.0).abs() < 1e-12,
        "free fall is held by the string: {exact}"
    );
    // h = (ym − h0)² − r² with ym − h0 = −1: ḧ = −2 ÿm = −α² h → ÿm = α² h / 2 < 0.
    let h = crane().constraint(&q)[0];
    assert!(
        (pulled[1] - 100.0 * h / 2.0).abs() < 1e-10,
        "{pulled} vs {}",
        50.0 * h
    );
}

#[test]
fn projection_reaches_the_constraint_in_the_spatial_crane() {
    let crane = SpatialCrane::SEED;
    // The mass off its string (r = 1, robot at (0.1, -0.2, 1)).
    let q = SVector::<f64, 6>::from_column_slice(&[0.4, -0.1, 0.0, 0.1, -0.2, 1.0]);
    let off = crane.constraint(&q)[0].abs();
    assert!(off > 1e-2);
    let (p, res) = crane.project_configuration(&q, 1e-13, 20).unwrap();
    assert!(res <= 1e-13, "{res}");
    assert_eq!(
        &p.as_slice()[3..],
        &q.as_slice()[3..],
        "the kinematic part is kept"
    );
    // The least-norm step moves the mass along the string direction (radially).
    let radial = SVector::<f64, 3>::new(q[0] - q[3], q[1] - q[4], q[2] - 1.0).normalize();
    let step = SVector::<f64, 3>::new(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
    assert!(
        (step.normalize().dot(&radial).abs() - 1.0).abs() < 1e-6,
        "{step} vs {radial}"
    );
}
