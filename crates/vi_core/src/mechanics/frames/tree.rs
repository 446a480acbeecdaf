//! Frame poses and velocities on the tree, written once for any scalar `T` (plain `f64` or
//! a num-dual number), so that every derivative the integrator needs comes from the same
//! code by forward-mode automatic differentiation.
//!
//! A frame's world pose is its parent's pose times its local transform:
//!
//! * translation along the parent's axis `e` by `s`: `p_c = p + R e s`,
//!   `ṗ_c = ṗ + ω × (R e s) + R e ṡ`, `R_c = R`, `ω_c = ω`;
//! * rotation about the parent's axis `e` by `θ`: `p_c = p`, `ṗ_c = ṗ`,
//!   `R_c = R Rot_e(θ)`, `ω_c = ω + R e θ̇` (world angular velocity).
//!
//! The body angular velocity is `ω_b = R_cᵀ ω_c`. Every pose is recomputed from the root
//! along the frame's chain of ancestors: nothing is stored per frame, so the evaluation
//! uses a fixed, small amount of stack whatever the scalar and allocates nothing.

// Component loops `for k in 0..3` over x, y, z read more clearly than zipped iterators.
#![allow(clippy::needless_range_loop)]

use num_dual::DualNum;

use super::spec::FrameSystem;

/// The scalars the evaluation runs on.
pub(crate) trait Scalar: DualNum<Primitive = f64> + Copy {}
impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}

/// A world pose: the rotation's columns (the frame's axes in world coordinates) and the
/// origin.
#[derive(Clone, Copy)]
pub(crate) struct Pose<T> {
    /// `r[k]` is the frame's `k`-th axis in world coordinates.
    pub(crate) r: [[T; 3]; 3],
    pub(crate) p: [T; 3],
}

/// A pose with its velocities.
#[derive(Clone, Copy)]
pub(crate) struct Motion<T> {
    pub(crate) pose: Pose<T>,
    /// World angular velocity.
    pub(crate) w: [T; 3],
    /// World linear velocity of the origin.
    pub(crate) pd: [T; 3],
}

#[inline(always)]
fn zero<T: Scalar>() -> T {
    T::from(0.0)
}

#[inline(always)]
fn dot<T: Scalar>(a: &[T; 3], b: &[T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross<T: Scalar>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl<T: Scalar> Pose<T> {
    #[inline(always)]
    fn identity() -> Self {
        let (o, l) = (zero::<T>(), T::from(1.0));
        Self {
            r: [[l, o, o], [o, l, o], [o, o, l]],
            p: [o, o, o],
        }
    }

    /// `R ← R Rot_a(θ)` with `c = cos θ`, `s = sin θ`.
    #[inline(always)]
    fn rotate(&mut self, a: usize, c: T, s: T) {
        let (i, j) = ((a + 1) % 3, (a + 2) % 3);
        let (ri, rj) = (self.r[i], self.r[j]);
        for k in 0..3 {
            self.r[i][k] = ri[k] * c + rj[k] * s;
            self.r[j][k] = rj[k] * c - ri[k] * s;
        }
    }
}

impl FrameSystem {
    /// The world pose of `frame` at `q`; configuration `c` (creation index) is
    /// `q[slots[c]]`.
    #[inline]
    pub(crate) fn pose_t<T: Scalar>(&self, frame: usize, slots: &[usize], q: &[T]) -> Pose<T> {
        let mut pose = Pose::identity();
        for &f in &self.chains[frame] {
            let l = &self.locals[f];
            let a = l.kind.axis();
            if l.kind.is_rotation() {
                let (c, s) = match l.config {
                    Some(c) => {
                        let (s, c) = q[slots[c]].sin_cos();
                        (c, s)
                    }
                    None => (T::from(l.cos_sin.0), T::from(l.cos_sin.1)),
                };
                pose.rotate(a, c, s);
            } else {
                let x = match l.config {
                    Some(c) => q[slots[c]],
                    None => T::from(l.fixed),
                };
                let e = pose.r[a];
                for k in 0..3 {
                    pose.p[k] += e[k] * x;
                }
            }
        }
        pose
    }

    /// The world pose and velocities of `frame` at `(q, q̇)`.
    #[inline]
    pub(crate) fn motion_t<T: Scalar>(
        &self,
        frame: usize,
        slots: &[usize],
        q: &[T],
        v: &[T],
    ) -> Motion<T> {
        let o = zero::<T>();
        let mut m = Motion {
            pose: Pose::identity(),
            w: [o, o, o],
            pd: [o, o, o],
        };
        for &f in &self.chains[frame] {
            let l = &self.locals[f];
            let a = l.kind.axis();
            if l.kind.is_rotation() {
                let (c, s) = match l.config {
                    Some(c) => {
                        let th_dot = v[slots[c]];
                        let e = m.pose.r[a];
                        for k in 0..3 {
                            m.w[k] += e[k] * th_dot;
                        }
                        let (s, c) = q[slots[c]].sin_cos();
                        (c, s)
                    }
                    None => (T::from(l.cos_sin.0), T::from(l.cos_sin.1)),
                };
                m.pose.rotate(a, c, s);
            } else {
                let e = m.pose.r[a];
                let x = match l.config {
                    Some(c) => q[slots[c]],
                    None => T::from(l.fixed),
                };
                let d = [e[0] * x, e[1] * x, e[2] * x];
                let wd = cross(&m.w, &d);
                for k in 0..3 {
                    m.pose.p[k] += d[k];
                    m.pd[k] += wd[k];
                }
                if let Some(c) = l.config {
                    let xd = v[slots[c]];
                    for k in 0..3 {
                        m.pd[k] += e[k] * xd;
                    }
                }
            }
        }
        m
    }

    /// The kinetic energy `T` and the potential `V` at `(q, q̇)`.
    #[inline]
    pub(crate) fn kinetic_potential_t<T: Scalar>(
        &self,
        slots: &[usize],
        q: &[T],
        v: &[T],
    ) -> (T, T) {
        let g = self.spec().gravity;
        let mut kin = zero::<T>();
        let mut pot = zero::<T>();
        for &b in &self.bodies {
            let m = self.motion_t(b, slots, q, v);
            let f = &self.spec().frames[b];
            if f.mass > 0.0 {
                kin += dot(&m.pd, &m.pd) * (0.5 * f.mass);
                let gp = m.pose.p[0] * g[0] + m.pose.p[1] * g[1] + m.pose.p[2] * g[2];
                pot -= gp * f.mass;
            }
            for k in 0..3 {
                if f.inertia[k] > 0.0 {
                    let wb = dot(&m.pose.r[k], &m.w);
                    kin += wb * wb * (0.5 * f.inertia[k]);
                }
            }
        }
        (kin, pot)
    }

    /// The Lagrangian `L = T − V` of the frames (no padding terms).
    #[inline]
    pub(crate) fn lagrangian_t<T: Scalar>(&self, slots: &[usize], q: &[T], v: &[T]) -> T {
        let (kin, pot) = self.kinetic_potential_t(slots, q, v);
        kin - pot
    }

    /// Distance constraint `k`: `h = |p_a − p_b|² − L²`.
    #[inline]
    pub(crate) fn distance_t<T: Scalar>(&self, k: usize, slots: &[usize], q: &[T]) -> T {
        let d = &self.spec().distances[k];
        let pa = self.pose_t(d.frame_a, slots, q).p;
        let pb = self.pose_t(d.frame_b, slots, q).p;
        let diff = [pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]];
        let len = match d.length {
            super::spec::DistanceLength::Fixed(x) => T::from(x),
            super::spec::DistanceLength::Config(c) => q[slots[c]],
        };
        dot(&diff, &diff) - len * len
    }

    /// `Σ_k w_k h_k(q)` over the real constraints.
    #[inline]
    pub(crate) fn weighted_constraints_t<T: Scalar>(
        &self,
        w: &[f64],
        slots: &[usize],
        q: &[T],
    ) -> T {
        let mut s = zero::<T>();
        for (k, wk) in w.iter().enumerate().take(self.nc()) {
            if *wk != 0.0 {
                s += self.distance_t(k, slots, q) * *wk;
            }
        }
        s
    }

    fn check_len(what: &'static str, x: &[f64], n: usize) -> Result<(), super::InvalidModel> {
        if x.len() != n {
            return Err(super::InvalidModel {
                message: format!("{what} must have length {n}, got {}", x.len()),
            });
        }
        if let Some(i) = x.iter().position(|a| !a.is_finite()) {
            return Err(super::InvalidModel {
                message: format!("{what}[{i}] must be finite, got {}", x[i]),
            });
        }
        Ok(())
    }

    /// The world position of every frame's origin (spec order) at the configuration `q`
    /// (`nq`, trep order; m), for drawing.
    ///
    /// # Errors
    /// [`super::InvalidModel`] naming `q` if its length is not `nq` or an entry is not
    /// finite.
    pub fn frame_positions(&self, q: &[f64]) -> Result<Vec<[f64; 3]>, super::InvalidModel> {
        Self::check_len("q", q, self.nq())?;
        Ok((0..self.spec().frames.len())
            .map(|f| self.pose_t(f, &self.rank, q).p)
            .collect())
    }

    /// The world orientation (columns: the frame's axes) of every frame at `q`.
    ///
    /// # Errors
    /// As [`FrameSystem::frame_positions`].
    pub fn frame_orientations(&self, q: &[f64]) -> Result<Vec<[[f64; 3]; 3]>, super::InvalidModel> {
        Self::check_len("q", q, self.nq())?;
        Ok((0..self.spec().frames.len())
            .map(|f| self.pose_t(f, &self.rank, q).r)
            .collect())
    }

    /// The total energy `T + V` (J) at the configuration `q` and velocity `v` (both `nq`,
    /// trep order), as trep's `total_energy()`.
    ///
    /// # Errors
    /// [`super::InvalidModel`] naming `q` or `v` if a length is not `nq` or an entry is
    /// not finite.
    pub fn energy(&self, q: &[f64], v: &[f64]) -> Result<f64, super::InvalidModel> {
        Self::check_len("q", q, self.nq())?;
        Self::check_len("v", v, self.nq())?;
        let (kin, pot) = self.kinetic_potential_t(&self.rank, q, v);
        Ok(kin + pot)
    }

    /// The constraint values `h(q)` (`nc`) at the configuration `q` (`nq`, trep order).
    ///
    /// # Errors
    /// As [`FrameSystem::frame_positions`].
    pub fn constraints(&self, q: &[f64]) -> Result<Vec<f64>, super::InvalidModel> {
        Self::check_len("q", q, self.nq())?;
        Ok((0..self.nc())
            .map(|k| self.distance_t(k, &self.rank, q))
            .collect())
    }
}
