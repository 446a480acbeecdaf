//! The barrier's derivatives against central finite differences of its value, at fixed
//! strictly feasible points with every kind of limit active (box, rate, state).

use nalgebra::SVector;
use vi_core::limits::{KinematicMap, Limits};

type V4 = SVector<f64, 4>;
type V2 = SVector<f64, 2>;

#[test]
fn barrier_derivatives_match_finite_differences() {
    let l = Limits::new(
        Some(V2::new(-1.0, 0.5)),
        Some(V2::new(1.0, f64::INFINITY)),
        Some(V2::new(2.0, 3.0)),
        Some(V4::new(-2.0, f64::NEG_INFINITY, 0.0, -1.0)),
        Some(V4::new(2.0, 1.0, f64::INFINITY, 1.0)),
    )
    .unwrap()
    .with_kinematics(KinematicMap {
        dt: 0.1,
        index: [2, 0],
    })
    .unwrap();
    let x = V4::new(0.3, -0.4, 0.45, 0.2);
    let u = V2::new(0.55, 0.58);
    let h = 1e-6;
    let f = |x: &V4, u: &V2| l.stage_barrier(x, u, true);
    assert!(f(&x, &u).is_finite());
    let d = l.stage_barrier_derivatives(&x, &u, true);
    let ex = |i| V4::from_fn(|j, _| if i == j { h } else { 0.0 });
    let eu = |i| V2::from_fn(|j, _| if i == j { h } else { 0.0 });
    for i in 0..4 {
        let g = (f(&(x + ex(i)), &u) - f(&(x - ex(i)), &u)) / (2.0 * h);
        assert!(
            (g - d.lx[i]).abs() < 1e-5 * (1.0 + g.abs()),
            "lx {i}: {g} {}",
            d.lx[i]
        );
        let gx = |x: &V4| l.stage_barrier_derivatives(x, &u, true);
        for j in 0..4 {
            let hij = (gx(&(x + ex(j))).lx[i] - gx(&(x - ex(j))).lx[i]) / (2.0 * h);
            assert!(
                (hij - d.lxx[(i, j)]).abs() < 1e-4 * (1.0 + hij.abs()),
                "lxx {i}{j}"
            );
        }
        for j in 0..2 {
            let hij = (l.stage_barrier_derivatives(&x, &(u + eu(j)), true).lx[i]
                - l.stage_barrier_derivatives(&x, &(u - eu(j)), true).lx[i])
                / (2.0 * h);
            assert!(
                (hij - d.lxu[(i, j)]).abs() < 1e-4 * (1.0 + hij.abs()),
                "lxu {i}{j}"
            );
        }
    }
    for i in 0..2 {
        let g = (f(&x, &(u + eu(i))) - f(&x, &(u - eu(i)))) / (2.0 * h);
        assert!(
            (g - d.lu[i]).abs() < 1e-5 * (1.0 + g.abs()),
            "lu {i}: {g} {}",
            d.lu[i]
        );
        for j in 0..2 {
            let hij = (l.stage_barrier_derivatives(&x, &(u + eu(j)), true).lu[i]
                - l.stage_barrier_derivatives(&x, &(u - eu(j)), true).lu[i])
                / (2.0 * h);
            assert!(
                (hij - d.luu[(i, j)]).abs() < 1e-4 * (1.0 + hij.abs()),
                "luu {i}{j}"
            );
        }
    }
    // Outside: +∞, and saturation lands strictly inside the window.
    assert_eq!(f(&x, &V2::new(1.5, 0.58)), f64::INFINITY);
    let s = l.saturate(&x, &V2::new(5.0, -5.0));
    assert!(
        f(&x, &s).is_finite() && l.input_violation(&x, &s) == 0.0,
        "{s:?}"
    );
    // The rate window of u_0 (q = x[2] = 0.45, ±0.2) meets the box at [0.25, 0.65].
    assert!(s[0] < 0.65 && s[0] > 0.64, "{s:?}");
}

/// The fraction-to-the-boundary step against the barrier's own domain: with `tau = 1` it
/// is where the first slack along the (linear) step reaches zero (the barrier is finite
/// just before it and infinite just after), and with `tau < 1` that step times `tau`.
#[test]
fn max_step_is_where_the_first_slack_closes() {
    use vi_core::limits::Barrier;
    let l = Limits::new(
        Some(V2::new(-1.0, 0.5)),
        Some(V2::new(1.0, f64::INFINITY)),
        Some(V2::new(2.0, 3.0)),
        Some(V4::new(-2.0, f64::NEG_INFINITY, 0.0, -1.0)),
        Some(V4::new(2.0, 1.0, f64::INFINITY, 1.0)),
    )
    .unwrap()
    .with_kinematics(KinematicMap {
        dt: 0.1,
        index: [2, 0],
    })
    .unwrap();
    let xs = [
        V4::new(0.3, -0.4, 0.45, 0.2),
        V4::new(0.5, 0.1, 0.5, -0.3),
        V4::new(-0.5, 0.7, 0.6, 0.1),
    ];
    let us = [V2::new(0.55, 0.58), V2::new(0.4, 0.62)];
    // Directions that cross different limits first (input box, rate window, state box).
    let cases = [
        (
            [V4::zeros(), V4::new(0.0, 0.0, 0.0, 0.0), V4::zeros()],
            [V2::new(-3.0, 0.0), V2::zeros()],
        ),
        (
            [V4::zeros(), V4::new(0.0, 0.0, 0.0, 0.0), V4::zeros()],
            [V2::zeros(), V2::new(0.0, -0.9)],
        ),
        (
            [
                V4::zeros(),
                V4::new(0.0, 0.0, -0.8, 0.0),
                V4::new(0.0, 2.0, 0.0, 0.0),
            ],
            [V2::new(0.1, 0.0), V2::new(0.05, 0.0)],
        ),
        (
            [V4::zeros(), V4::new(0.01, 0.0, 0.0, 0.0), V4::zeros()],
            [V2::new(0.01, 0.0), V2::zeros()],
        ),
    ];
    let b = Barrier {
        limits: &l,
        weight: 1.0,
        states: true,
    };
    assert!(b.value(&xs, &us).is_finite());
    let at = |t: f64, dx: &[V4; 3], du: &[V2; 2]| {
        let x: Vec<V4> = xs.iter().zip(dx).map(|(x, d)| x + d * t).collect();
        let u: Vec<V2> = us.iter().zip(du).map(|(u, d)| u + d * t).collect();
        b.value(&x, &u)
    };
    for (c, (dx, du)) in cases.iter().enumerate() {
        let t1 = b.max_step(&xs, &us, dx, du, 1.0);
        if t1 < 1.0 {
            assert!(at(t1 * (1.0 - 1e-9), dx, du).is_finite(), "case {c}");
            assert_eq!(at(t1 * (1.0 + 1e-9), dx, du), f64::INFINITY, "case {c}");
        } else {
            // The last case stays inside over the whole step.
            assert_eq!(c, 3);
            assert!(at(1.0, dx, du).is_finite());
        }
        let t = b.max_step(&xs, &us, dx, du, 0.995);
        let expected = if t1 < 1.0 { 0.995 * t1 } else { 1.0 };
        assert!((t - expected).abs() < 1e-15, "case {c}: {t} {t1}");
    }
}
