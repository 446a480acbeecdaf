//! The planar crane's closed-loop test problem: tracking weights, the rest state and a
//! lateral-move reference, in the crane VI's state `[xm, ym, xr, r, p_xm, p_ym, v_xr, v_r]`.

use nalgebra::{SMatrix, SVector};

/// The controller tests' crane weights: `Q = diag(20, 20, 0.1, 0.1, 0.1, 0.1, 1, 1)`,
/// `R = 0.1 I`.
pub fn crane_weights() -> (SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&SVector::from_column_slice(&[
        20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
    ]));
    (q, SMatrix::<f64, 2, 2>::identity() * 0.1)
}

/// The crane at rest: mass and robot at `x = 0`, string 1 m.
pub fn crane_at_rest() -> SVector<f64, 8> {
    SVector::<f64, 8>::from_column_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
}

/// A lateral move of the mass and the robot (string 1 m, momenta zero) along `xm(t)`, sampled
/// every `dt`: `n_states` state rows `[xm(i dt), 0, xm(i dt), 1, 0, 0, 0, 0]` and `n_inputs`
/// inputs `[xm((i + 1) dt), 1]`.
pub fn crane_lateral_reference(
    xm: impl Fn(f64) -> f64,
    dt: f64,
    n_states: usize,
    n_inputs: usize,
) -> (Vec<SVector<f64, 8>>, Vec<SVector<f64, 2>>) {
    let xref = (0..n_states)
        .map(|i| {
            let v = xm(i as f64 * dt);
            SVector::from_column_slice(&[v, 0.0, v, 1.0, 0.0, 0.0, 0.0, 0.0])
        })
        .collect();
    let uref = (0..n_inputs)
        .map(|i| SVector::<f64, 2>::new(xm((i + 1) as f64 * dt), 1.0))
        .collect();
    (xref, uref)
}
