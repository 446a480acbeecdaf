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
        self.walk::<T, false>(frame, slots, q, q).pose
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
        self.walk::<T, true>(frame, slots, q, v)
    }

    /// Walks the chain of `frame` from the root. Structural zeros are kept out of the
    /// arithmetic: the rotation stays the identity (`None`) until the first rotation, the
    /// angular velocity zero (`None`) until the first rotation by a configuration, so a
    /// chain of translations costs additions only. With `VEL = false` the velocities are
    /// not computed (and returned as zero).
    #[inline]
    fn walk<T: Scalar, const VEL: bool>(
        &self,
        frame: usize,
        slots: &[usize],
        q: &[T],
        v: &[T],
    ) -> Motion<T> {
        let o = zero::<T>();
        let mut rot: Option<[[T; 3]; 3]> = None;
        let mut w: Option<[T; 3]> = None;
        let mut p = [o, o, o];
        let mut pd = [o, o, o];
        for &f in &self.chains[frame] {
            let l = &self.locals[f];
            let a = l.kind.axis();
            if l.kind.is_rotation() {
                let (c, s) = match l.config {
                    Some(ci) => {
                        if VEL {
                            let th_dot = v[slots[ci]];
                            let ww = w.get_or_insert([o, o, o]);
                            match &rot {
                                None => ww[a] += th_dot,
                                Some(r) => {
                                    for k in 0..3 {
                                        ww[k] += r[a][k] * th_dot;
                                    }
                                }
                            }
                        }
                        let (s, c) = q[slots[ci]].sin_cos();
                        (c, s)
                    }
                    None => (T::from(l.cos_sin.0), T::from(l.cos_sin.1)),
                };
                match &mut rot {
                    Some(r) => {
                        let mut pose = Pose { r: *r, p };
                        pose.rotate(a, c, s);
                        *r = pose.r;
                    }
                    None => {
                        // Rot_a(θ): axis a fixed, e_i → c e_i + s e_j, e_j → −s e_i + c e_j.
                        let (i, j) = ((a + 1) % 3, (a + 2) % 3);
                        let mut r = [[o; 3]; 3];
                        r[a][a] = T::from(1.0);
                        r[i][i] = c;
                        r[i][j] = s;
                        r[j][i] = -s;
                        r[j][j] = c;
                        rot = Some(r);
                    }
                }
            } else {
                let x = match l.config {
                    Some(ci) => q[slots[ci]],
                    None => T::from(l.fixed),
                };
                let xd = if VEL {
                    l.config.map(|ci| v[slots[ci]])
                } else {
                    None
                };
                match &rot {
                    None => {
                        p[a] += x;
                        if let Some(xd) = xd {
                            pd[a] += xd;
                        }
                        if let Some(ww) = &w {
                            // ω × (x e_a).
                            let mut e = [o, o, o];
                            e[a] = x;
                            let wd = cross(ww, &e);
                            for k in 0..3 {
                                pd[k] += wd[k];
                            }
                        }
                    }
                    Some(r) => {
                        let e = r[a];
                        let d = [e[0] * x, e[1] * x, e[2] * x];
                        for k in 0..3 {
                            p[k] += d[k];
                        }
                        if let Some(xd) = xd {
                            for k in 0..3 {
                                pd[k] += e[k] * xd;
                            }
                        }
                        if let Some(ww) = &w {
                            let wd = cross(ww, &d);
                            for k in 0..3 {
                                pd[k] += wd[k];
                            }
                        }
                    }
                }
            }
        }
        let r = rot.unwrap_or_else(|| Pose::<T>::identity().r);
        Motion {
            pose: Pose { r, p },
            w: w.unwrap_or([o, o, o]),
            pd,
        }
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
                for k in 0..3 {
                    if g[k] != 0.0 {
                        pot -= m.pose.p[k] * (g[k] * f.mass);
                    }
                }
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
