//! A small fixed-size LU factorization: Crout's method with implicit (scaled partial)
//! pivoting, as used for the DEL Newton step.

use nalgebra::{SMatrix, SVector};

/// Pivots with magnitude below this count as singular.
pub(crate) const SINGULAR_PIVOT: f64 = 1e-20;

/// `P A = L U` with unit-diagonal `L`, both stored in one matrix.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lu<const N: usize> {
    lu: SMatrix<f64, N, N>,
    /// Row interchange at step `j` (row `j` swapped with row `swap[j]`).
    swap: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factors `a`; `None` if a row is zero or a pivot is below [`SINGULAR_PIVOT`] or not
    /// finite.
    #[inline]
    pub(crate) fn factor(a: &SMatrix<f64, N, N>) -> Option<Self> {
        let mut lu = *a;
        let mut scale = [0.0f64; N];
        for (i, s) in scale.iter_mut().enumerate() {
            let big = lu.row(i).amax();
            if big == 0.0 || !big.is_finite() {
                return None;
            }
            *s = 1.0 / big;
        }
        let mut swap = [0usize; N];
        for j in 0..N {
            for i in 0..j {
                let mut sum = lu[(i, j)];
                for k in 0..i {
                    sum -= lu[(i, k)] * lu[(k, j)];
                }
                lu[(i, j)] = sum;
            }
            let mut big = -1.0;
            let mut imax = j;
            for i in j..N {
                let mut sum = lu[(i, j)];
                for k in 0..j {
                    sum -= lu[(i, k)] * lu[(k, j)];
                }
                lu[(i, j)] = sum;
                let t = scale[i] * sum.abs();
                if t > big {
                    big = t;
                    imax = i;
                }
            }
            if imax != j {
                lu.swap_rows(imax, j);
                scale[imax] = scale[j];
            }
            swap[j] = imax;
            let piv = lu[(j, j)];
            if !(piv.abs() >= SINGULAR_PIVOT) {
                return None;
            }
            let inv = 1.0 / piv;
            for i in (j + 1)..N {
                lu[(i, j)] *= inv;
            }
        }
        Some(Self { lu, swap })
    }

    /// Solves `A x = b` in place.
    #[inline]
    pub(crate) fn solve_mut(&self, b: &mut SVector<f64, N>) {
        for i in 0..N {
            b.swap_rows(i, self.swap[i]);
        }
        for i in 0..N {
            let mut sum = b[i];
            for k in 0..i {
                sum -= self.lu[(i, k)] * b[k];
            }
            b[i] = sum;
        }
        for i in (0..N).rev() {
            let mut sum = b[i];
            for k in (i + 1)..N {
                sum -= self.lu[(i, k)] * b[k];
            }
            b[i] = sum / self.lu[(i, i)];
        }
    }

    /// The inverse `A⁻¹`.
    #[inline]
    pub(crate) fn inverse(&self) -> SMatrix<f64, N, N> {
        let mut inv = SMatrix::<f64, N, N>::zeros();
        for c in 0..N {
            let mut e = SVector::<f64, N>::zeros();
            e[c] = 1.0;
            self.solve_mut(&mut e);
            inv.set_column(c, &e);
        }
        inv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_inverts() {
        let a = SMatrix::<f64, 3, 3>::new(1e-3, 2.0, 1.0, 3.0, -1.0, 0.5, 0.2, 4.0, -2.0);
        let lu = Lu::factor(&a).unwrap();
        let x = SVector::<f64, 3>::new(0.3, -1.2, 2.5);
        let mut b = a * x;
        lu.solve_mut(&mut b);
        assert!((b - x).amax() < 1e-13);
        assert!((lu.inverse() * a - SMatrix::<f64, 3, 3>::identity()).amax() < 1e-13);
        let s = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0);
        assert!(Lu::factor(&s).is_none());
    }
}
