//! Central finite differences of a discrete system's exact derivatives.

use nalgebra::{SMatrix, SVector};
use vi_core::DiscreteSystem;

use super::{rel_err, worst};

/// One step and its linearization (NaN-filled outputs: every entry must be written).
pub fn lin<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> (
    SVector<f64, NX>,
    SMatrix<f64, NX, NX>,
    SMatrix<f64, NX, NU>,
    S::StageData,
) {
    let mut d = S::StageData::default();
    let f = s.step(x, u, &mut d).expect("step");
    // NaN-filled outputs: every entry must be written, structural zeros included.
    let mut a = SMatrix::repeat(f64::NAN);
    let mut b = SMatrix::repeat(f64::NAN);
    s.linearize(x, u, &d, &mut a, &mut b).unwrap();
    (f, a, b, d)
}

/// Returns (max error of A, B vs central differences of f; max error of fxx, fxu, fuu vs
/// central differences of Aᵀz and Bᵀz).
pub fn fd_errors<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    z: &SVector<f64, NX>,
) -> (f64, f64) {
    let (_, a, b, d) = lin(s, x, u);
    let mut fxx = SMatrix::<f64, NX, NX>::repeat(f64::NAN);
    let mut fxu = SMatrix::<f64, NX, NU>::repeat(f64::NAN);
    let mut fuu = SMatrix::<f64, NU, NU>::repeat(f64::NAN);
    s.second_order(x, u, &d, z, &mut fxx, &mut fxu, &mut fuu)
        .unwrap();

    let h1 = 1e-6;
    let h2 = 1e-5;
    let mut a_fd = SMatrix::<f64, NX, NX>::zeros();
    let mut b_fd = SMatrix::<f64, NX, NU>::zeros();
    let mut fxx_fd = SMatrix::<f64, NX, NX>::zeros();
    let mut fxu_fd = SMatrix::<f64, NX, NU>::zeros();
    let mut fux_fd = SMatrix::<f64, NX, NU>::zeros();
    let mut fuu_fd = SMatrix::<f64, NU, NU>::zeros();
    for j in 0..NX {
        let mut e = SVector::<f64, NX>::zeros();
        e[j] = h1;
        let fp = lin(s, &(x + e), u).0;
        let fm = lin(s, &(x - e), u).0;
        a_fd.set_column(j, &((fp - fm) / (2.0 * h1)));
        e[j] = h2;
        let (_, ap, bp, _) = lin(s, &(x + e), u);
        let (_, am, bm, _) = lin(s, &(x - e), u);
        fxx_fd.set_column(j, &((ap - am).transpose() * z / (2.0 * h2)));
        fux_fd.set_row(j, &((bp - bm).transpose() * z / (2.0 * h2)).transpose());
    }
    for j in 0..NU {
        let mut e = SVector::<f64, NU>::zeros();
        e[j] = h1;
        let fp = lin(s, x, &(u + e)).0;
        let fm = lin(s, x, &(u - e)).0;
        b_fd.set_column(j, &((fp - fm) / (2.0 * h1)));
        e[j] = h2;
        let (_, ap, bp, _) = lin(s, x, &(u + e));
        let (_, am, bm, _) = lin(s, x, &(u - e));
        fxu_fd.set_column(j, &((ap - am).transpose() * z / (2.0 * h2)));
        fuu_fd.set_column(j, &((bp - bm).transpose() * z / (2.0 * h2)));
    }
    let e1 = worst(rel_err(&a, &a_fd), rel_err(&b, &b_fd));
    let e2 = [
        rel_err(&fxu, &fxu_fd),
        rel_err(&fxu, &fux_fd),
        rel_err(&fuu, &fuu_fd),
        rel_err(&fxx, &fxx.transpose()),
        rel_err(&fuu, &fuu.transpose()),
    ]
    .into_iter()
    .fold(rel_err(&fxx, &fxx_fd), worst);
    (e1, e2)
}
