//! The one weight check (`cost::weight_defect`) against the eigenvalues it stands for: a
//! symmetric matrix built as `V diag(λ) Vᵀ` from a rotation `V` and chosen eigenvalues is
//! semidefinite iff min λ ≥ 0 (to round-off) and definite iff min λ > 0; the fixed-size
//! and the dynamically sized matrix give the same verdict (the core and the bindings).

use nalgebra::{DMatrix, SMatrix, SVector};
use vi_core::cost::{Definiteness, WeightDefect, weight_defect};

const N: usize = 5;

/// An orthogonal matrix: the QR factor of a fixed, well-conditioned matrix.
fn rotation() -> SMatrix<f64, N, N> {
    let a = SMatrix::<f64, N, N>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4)
        + SMatrix::identity();
    a.qr().q()
}

fn with_eigenvalues(lambda: [f64; N]) -> SMatrix<f64, N, N> {
    let v = rotation();
    let m = v * SMatrix::from_diagonal(&SVector::from(lambda)) * v.transpose();
    0.5 * (m + m.transpose())
}

fn verdicts(m: &SMatrix<f64, N, N>) -> [Option<WeightDefect>; 2] {
    let fixed = [
        weight_defect(m, Definiteness::Semidefinite),
        weight_defect(m, Definiteness::Definite),
    ];
    let dynamic = DMatrix::from_column_slice(N, N, m.as_slice());
    let dynamic = [
        weight_defect(&dynamic, Definiteness::Semidefinite),
        weight_defect(&dynamic, Definiteness::Definite),
    ];
    assert_eq!(
        fixed, dynamic,
        "the fixed-size and the dynamic check disagree"
    );
    fixed
}

#[test]
fn positive_eigenvalues_are_definite() {
    let m = with_eigenvalues([3.0, 1.0, 0.5, 0.1, 1e-3]);
    assert_eq!(verdicts(&m), [None, None]);
}

#[test]
fn a_zero_eigenvalue_is_semidefinite_not_definite() {
    let m = with_eigenvalues([3.0, 1.0, 0.5, 0.1, 0.0]);
    assert_eq!(verdicts(&m), [None, Some(WeightDefect::NotDefinite)]);
    // the zero matrix is a semidefinite weight (no cost on those components)
    let zero = SMatrix::<f64, N, N>::zeros();
    assert_eq!(verdicts(&zero), [None, Some(WeightDefect::NotDefinite)]);
}

#[test]
fn a_negative_eigenvalue_is_neither() {
    for neg in [-1.0, -1e-3, -1e-9] {
        let m = with_eigenvalues([3.0, 1.0, 0.5, 0.1, neg]);
        assert_eq!(
            verdicts(&m),
            [
                Some(WeightDefect::NotDefinite),
                Some(WeightDefect::NotDefinite)
            ],
            "eigenvalue {neg}"
        );
    }
}

#[test]
fn asymmetry_and_non_finite_entries_are_named() {
    let mut m = with_eigenvalues([3.0, 1.0, 0.5, 0.1, 1.0]);
    m[(0, 1)] += 1e-6;
    let [semi, def] = verdicts(&m);
    assert!(matches!(semi, Some(WeightDefect::Asymmetric(a)) if (a - 1e-6).abs() < 1e-12));
    assert!(matches!(def, Some(WeightDefect::Asymmetric(_))));
    m[(0, 1)] = f64::NAN;
    assert_eq!(
        verdicts(&m),
        [Some(WeightDefect::NonFinite), Some(WeightDefect::NonFinite)]
    );
}
