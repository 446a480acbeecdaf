//! Where a system's user-visible arrays sit in its compiled vectors: the one place that
//! reads user arrays into the compiled (fixed-size) vectors and matrices and writes results
//! back.
//!
//! The optimizer stack is compiled for const sizes `NX`, `NU`. A built-in system's arrays
//! *are* its compiled vectors ([`Slots::IDENTITY`]: every read and write is the plain
//! conversion of [`crate::convert`], at no extra cost). A system whose sizes are known only
//! at runtime (a frames system, see `vi_core::mechanics::frames`) runs in a compiled *size
//! class* whose vectors embed the user's: user component `i` lives in compiled slot
//! `slots[i]`, and the other slots are inert padding. Its arrays are read at the user's
//! sizes (shape errors name those) and scattered into the compiled vectors, padding set
//! to
//!
//! - 0 in states and inputs (the padding starts, and stays, at rest),
//! - 0 in the state weights Q and Qf, 1 on the diagonal of R and of the projection
//!   weights (so the padded problem is the user's problem plus decoupled, already-solved
//!   padding),
//! - `∓inf` in the limits (unbounded),
//!
//! and every result is gathered back, so padding is never visible in a returned array.
//!
//! Every binding entry point reads and writes through an [`Embedding`] (the system's, from
//! [`crate::systems::Model::embedding`]): `MidpointVI`'s methods, `optimize`,
//! `RecedingHorizonController`, `Solution`, `Limits`; `tv_lqr`/`dare` embed a problem of
//! any size in a size class of their own, the user's components first. A controller's
//! pickled warm-start state is kept in the compiled layout: it is internal (never returned
//! as an array) and is restored into the same size class, since the pickle carries the
//! system it was built for.

use nalgebra::{DMatrix, SMatrix, SVector};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{
    check_definite, check_semidefinite, matrix, matrix_out, try_collect, vector, vector_out,
    vectors, vectors_out, with_array,
};

/// Where the components of one kind of user array (states, inputs, ...) sit in the
/// compiled vector: `None` is the identity (a built-in system); `Some(slots)`: user
/// component `i` is compiled slot `slots[i]` (distinct, in range, checked by the system
/// that provides them).
#[derive(Clone, Copy, Debug)]
pub struct Slots<'a>(Option<&'a [usize]>);

impl<'a> Slots<'a> {
    /// The user array is the compiled vector.
    pub const IDENTITY: Slots<'static> = Slots(None);

    /// User component `i` in compiled slot `slots[i]`.
    pub fn padded(slots: &'a [usize]) -> Self {
        Slots(Some(slots))
    }

    /// The user dimension, given the compiled one `n`.
    #[inline]
    pub fn len(&self, n: usize) -> usize {
        self.0.map_or(n, <[usize]>::len)
    }

    /// The compiled slot of user component `i`.
    #[inline]
    fn slot(&self, i: usize) -> usize {
        self.0.map_or(i, |s| s[i])
    }

    /// The user entries of a compiled vector.
    pub fn gather<const N: usize>(&self, v: &SVector<f64, N>) -> Vec<f64> {
        match self.0 {
            None => v.as_slice().to_vec(),
            Some(s) => s.iter().map(|&i| v[i]).collect(),
        }
    }

    /// A compiled vector with the user entries `v` (of the user length) and `fill` in the
    /// padding.
    pub fn scatter<const N: usize>(&self, v: &[f64], fill: f64) -> SVector<f64, N> {
        match self.0 {
            None => SVector::from_column_slice(v),
            Some(s) => {
                let mut out = SVector::from_element(fill);
                for (&slot, &x) in s.iter().zip(v) {
                    out[slot] = x;
                }
                out
            }
        }
    }

    /// Reads a user vector (argument `name`, finite) into a compiled one (padding 0).
    pub fn read<const N: usize>(
        &self,
        name: &str,
        obj: &Bound<'_, PyAny>,
    ) -> PyResult<SVector<f64, N>> {
        match self.0 {
            None => vector::<N>(name, obj),
            Some(s) => with_array(name, obj, &[Some(s.len())], |v| {
                let mut out = SVector::zeros();
                for (i, &slot) in s.iter().enumerate() {
                    out[slot] = v[[i]];
                }
                Ok(out)
            }),
        }
    }

    /// Reads `(T, n)` user vectors (`len` fixes `T` when given) into compiled ones.
    pub fn read_rows<const N: usize>(
        &self,
        name: &str,
        obj: &Bound<'_, PyAny>,
        len: Option<usize>,
    ) -> PyResult<Vec<SVector<f64, N>>> {
        match self.0 {
            None => vectors::<N>(name, obj, len),
            Some(s) => with_array(name, obj, &[len, Some(s.len())], |v| {
                try_collect(name, v.shape()[0], |t| {
                    let mut out = SVector::zeros();
                    for (i, &slot) in s.iter().enumerate() {
                        out[slot] = v[[t, i]];
                    }
                    out
                })
            }),
        }
    }

    /// A compiled vector as a new user `(n,)` array.
    pub fn out<'py, const N: usize>(
        &self,
        py: Python<'py>,
        v: &SVector<f64, N>,
    ) -> Bound<'py, PyArray1<f64>> {
        match self.0 {
            None => vector_out(py, v),
            Some(_) => self.gather(v).into_pyarray(py),
        }
    }

    /// Compiled vectors as a new user `(T, n)` array.
    pub fn rows_out<'py, const N: usize>(
        &self,
        py: Python<'py>,
        vs: &[SVector<f64, N>],
    ) -> Bound<'py, PyArray2<f64>> {
        match self.0 {
            None => vectors_out(py, vs),
            Some(s) => {
                Array2::from_shape_fn((vs.len(), s.len()), |(t, i)| vs[t][s[i]]).into_pyarray(py)
            }
        }
    }

    /// Compiled vectors as one flat list of their user entries, row after row.
    pub fn flat<const N: usize>(&self, vs: &[SVector<f64, N>]) -> Vec<f64> {
        let n = self.len(N);
        // Sized up front: the controller copies its plan out on every step.
        let mut out = Vec::with_capacity(vs.len() * n);
        match self.0 {
            None => vs.iter().for_each(|v| out.extend_from_slice(v.as_slice())),
            Some(s) => vs.iter().for_each(|v| out.extend(s.iter().map(|&i| v[i]))),
        }
        out
    }
}

/// How a system's states and inputs sit in its compiled vectors.
#[derive(Clone, Copy, Debug)]
pub struct Embedding<'a> {
    /// The state components.
    pub x: Slots<'a>,
    /// The input components.
    pub u: Slots<'a>,
}

/// How a weight matrix's padding is filled and what it must be.
#[derive(Clone, Copy, Debug)]
pub enum Weight {
    /// Positive semidefinite, padding 0 (Q, Qf: no cost on padding).
    Semidefinite,
    /// Positive semidefinite, padding 1 on the diagonal (the projection's Q).
    SemidefiniteUnitPad,
    /// Positive definite, padding 1 on the diagonal (R, the projection's R).
    Definite,
}

impl Embedding<'_> {
    /// The embedding of a built-in system: arrays are compiled vectors.
    pub const IDENTITY: Embedding<'static> = Embedding {
        x: Slots::IDENTITY,
        u: Slots::IDENTITY,
    };

    /// `(nx, nu)` of the user's arrays, given the compiled sizes.
    pub fn dims<const NX: usize, const NU: usize>(&self) -> (usize, usize) {
        (self.x.len(NX), self.u.len(NU))
    }

    /// A compiled matrix as a new user `(r, c)` array (rows of kind `rows`, columns of kind
    /// `cols`).
    pub fn matrix_out<'py, const R: usize, const C: usize>(
        py: Python<'py>,
        m: &SMatrix<f64, R, C>,
        rows: Slots<'_>,
        cols: Slots<'_>,
    ) -> Bound<'py, PyArray2<f64>> {
        match (rows.0, cols.0) {
            (None, None) => matrix_out(py, m),
            _ => Array2::from_shape_fn((rows.len(R), cols.len(C)), |(i, j)| {
                m[(rows.slot(i), cols.slot(j))]
            })
            .into_pyarray(py),
        }
    }

    /// Compiled gains `(N, NU, NX)` as one flat list of the user's `(nu, nx)` gains, each
    /// column-major.
    pub fn flat_gains<const NX: usize, const NU: usize>(
        &self,
        ks: &[SMatrix<f64, NU, NX>],
    ) -> Vec<f64> {
        let (nx, nu) = self.dims::<NX, NU>();
        let mut out = Vec::with_capacity(ks.len() * nx * nu);
        match (self.x.0, self.u.0) {
            (None, None) => ks.iter().for_each(|k| out.extend_from_slice(k.as_slice())),
            _ => {
                for k in ks {
                    for j in 0..nx {
                        out.extend((0..nu).map(|i| k[(self.u.slot(i), self.x.slot(j))]));
                    }
                }
            }
        }
        out
    }

    /// Reads a user weight matrix over the components `slots` (argument `name`, symmetric
    /// and (semi)definite as `kind` says) into a compiled one.
    pub fn weight<const N: usize>(
        name: &str,
        obj: &Bound<'_, PyAny>,
        slots: Slots<'_>,
        kind: Weight,
    ) -> PyResult<SMatrix<f64, N, N>> {
        let check = |m: &DMatrix<f64>| match kind {
            Weight::Semidefinite | Weight::SemidefiniteUnitPad => check_semidefinite(name, m),
            Weight::Definite => check_definite(name, m),
        };
        let n = slots.len(N);
        let user = match slots.0 {
            None => {
                let m = matrix::<N, N>(name, obj)?;
                check(&DMatrix::from_column_slice(N, N, m.as_slice()))?;
                return Ok(m);
            }
            Some(_) => with_array(name, obj, &[Some(n), Some(n)], |v| {
                Ok(DMatrix::from_fn(n, n, |i, j| v[[i, j]]))
            })?,
        };
        check(&user)?;
        let pad = match kind {
            Weight::Semidefinite => 0.0,
            Weight::SemidefiniteUnitPad | Weight::Definite => 1.0,
        };
        let mut m = SMatrix::<f64, N, N>::from_diagonal_element(pad);
        for i in 0..n {
            for j in 0..n {
                m[(slots.slot(i), slots.slot(j))] = user[(i, j)];
            }
        }
        Ok(m)
    }
}
