//! Loading the reference data in the repository's `tests/data/`.

use nalgebra::{SMatrix, SVector};
use serde_json::Value;

/// The JSON file `tests/data/{name}`.
pub fn load(name: &str) -> Value {
    let path = format!("{}/../../tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A JSON array of `N` numbers.
pub fn vecn<const N: usize>(v: &Value) -> SVector<f64, N> {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), N);
    SVector::<f64, N>::from_fn(|i, _| a[i].as_f64().unwrap())
}

/// A JSON array of `R` rows of `C` numbers.
pub fn matn<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), R);
    SMatrix::<f64, R, C>::from_fn(|i, j| {
        let row = a[i].as_array().unwrap();
        assert_eq!(row.len(), C);
        row[j].as_f64().unwrap()
    })
}

/// A JSON array of vectors.
pub fn vecs<const N: usize>(v: &Value) -> Vec<SVector<f64, N>> {
    v.as_array().unwrap().iter().map(vecn::<N>).collect()
}

/// A JSON array of matrices.
pub fn mats<const R: usize, const C: usize>(v: &Value) -> Vec<SMatrix<f64, R, C>> {
    v.as_array().unwrap().iter().map(matn::<R, C>).collect()
}
