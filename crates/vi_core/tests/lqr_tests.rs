//! Integration tests of `vi_core::lqr`: TV-LQR → DARE, the LQ subproblem against a dense
//! KKT solve, and LQ optimality.

mod common;

use common::{amax, worst};

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use vi_core::lqr::{
    self, DARE_DEFAULT_MAX_ITERATIONS, DARE_DEFAULT_TOLERANCE, LqProblem, dare, lq_forward,
    solve_tv_lq, tv_lqr,
};

/// Small deterministic generator (xorshift64*), uniform in [-1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn mat<const R: usize, const C: usize>(&mut self) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| self.next())
    }
    fn vec<const R: usize>(&mut self) -> SVector<f64, R> {
        SVector::from_fn(|_, _| self.next())
    }
    fn spd<const R: usize>(&mut self, shift: f64) -> SMatrix<f64, R, R> {
        let m: SMatrix<f64, R, R> = self.mat();
        m * m.transpose() + SMatrix::identity() * shift
    }
}

const NX: usize = 8;
const NU: usize = 2;

#[test]
fn tv_lqr_long_horizon_converges_to_dare() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let a: SMatrix<f64, NX, NX> = SMatrix::identity() + rng.mat::<NX, NX>() * 0.15;
    let b: SMatrix<f64, NX, NU> = rng.mat();
    let q = rng.spd::<NX>(0.5);
    let r = rng.spd::<NU>(0.5);
    let qf = SMatrix::<f64, NX, NX>::identity();
    let n = 400;
    let av = vec![a; n];
    let bv = vec![b; n];
    let mut k = vec![SMatrix::<f64, NU, NX>::zeros(); n];
    let mut p = vec![SMatrix::<f64, NX, NX>::zeros(); n + 1];
    tv_lqr(&av, &bv, &q, &r, &qf, &mut k, &mut p).unwrap();
    assert_eq!(p[n], qf);
    let d = dare(
        &a,
        &b,
        &q,
        &r,
        DARE_DEFAULT_TOLERANCE,
        DARE_DEFAULT_MAX_ITERATIONS,
    )
    .unwrap();
    let perr = amax(&(p[0] - d.p)) / d.p.amax();
    let kerr = amax(&(k[0] - d.k)) / d.k.amax();
    println!(
        "DARE iterations {}, |P0 - P| {perr:e}, |K0 - K| {kerr:e}",
        d.iterations
    );
    assert!(perr < 1e-10 && kerr < 1e-10);
    // The DARE residual itself.
    let pa = d.p * a;
    let res = q + a.transpose() * pa
        - (b.transpose() * pa).transpose()
            * (r + b.transpose() * d.p * b).try_inverse().unwrap()
            * (b.transpose() * pa)
        - d.p;
    assert!(amax(&res) < 1e-9 * d.p.amax());
    // The closed loop is stable: spectral radius < 1 (power iteration on A - BK).
    let acl = a - b * d.k;
    let mut m = acl;
    for _ in 0..8 {
        m = m * m;
    }
    assert!(amax(&m) < 1e-3, "closed loop not stable");
    // P symmetric.
    for pk in &p {
        assert_eq!(*pk, pk.transpose());
    }
}

struct RandomLq {
    a: Vec<SMatrix<f64, NX, NX>>,
    b: Vec<SMatrix<f64, NX, NU>>,
    qxx: Vec<SMatrix<f64, NX, NX>>,
    sxu: Vec<SMatrix<f64, NX, NU>>,
    ruu: Vec<SMatrix<f64, NU, NU>>,
    qx: Vec<SVector<f64, NX>>,
    ru: Vec<SVector<f64, NU>>,
}

impl RandomLq {
    fn new(n: usize, seed: u64) -> Self {
        let mut rng = Rng(seed);
        let mut s = RandomLq {
            a: vec![],
            b: vec![],
            qxx: vec![],
            sxu: vec![],
            ruu: vec![],
            qx: vec![],
            ru: vec![],
        };
        for _ in 0..n {
            s.a.push(SMatrix::identity() + rng.mat::<NX, NX>() * 0.3);
            s.b.push(rng.mat());
            s.qxx.push(rng.spd(1.0));
            s.sxu.push(rng.mat::<NX, NU>() * 0.2);
            s.ruu.push(rng.spd(1.0));
            s.qx.push(rng.vec());
            s.ru.push(rng.vec());
        }
        s.qxx.push(rng.spd(1.0));
        s.qx.push(rng.vec());
        s
    }
    fn problem(&self) -> LqProblem<'_, NX, NU> {
        LqProblem {
            a: &self.a,
            b: &self.b,
            q_xx: &self.qxx,
            s_xu: &self.sxu,
            r_uu: &self.ruu,
            q_x: &self.qx,
            r_u: &self.ru,
        }
    }
    fn objective(&self, dx: &[SVector<f64, NX>], du: &[SVector<f64, NU>]) -> f64 {
        let n = self.a.len();
        let mut j = self.qx[n].dot(&dx[n]) + 0.5 * dx[n].dot(&(self.qxx[n] * dx[n]));
        for k in 0..n {
            j += self.qx[k].dot(&dx[k])
                + self.ru[k].dot(&du[k])
                + 0.5 * dx[k].dot(&(self.qxx[k] * dx[k]))
                + dx[k].dot(&(self.sxu[k] * du[k]))
                + 0.5 * du[k].dot(&(self.ruu[k] * du[k]));
        }
        j
    }
    fn solve(&self) -> (Vec<SVector<f64, NX>>, Vec<SVector<f64, NU>>) {
        let n = self.a.len();
        let mut k = vec![SMatrix::zeros(); n];
        let mut c = vec![SVector::zeros(); n];
        solve_tv_lq(&self.problem(), &mut k, &mut c).unwrap();
        let mut dx = vec![SVector::zeros(); n + 1];
        let mut du = vec![SVector::zeros(); n];
        lq_forward(&self.a, &self.b, &k, &c, &mut dx, &mut du);
        (dx, du)
    }
}

#[test]
fn lq_matches_dense_kkt() {
    let n = 6;
    let lq = RandomLq::new(n, 0xfeed_beef_cafe_0001);
    let (dx, du) = lq.solve();
    // Dense KKT: w = [dx_0..dx_N, du_0..du_{N-1}], constraints dx_0 = 0 and dynamics.
    let nw = (n + 1) * NX + n * NU;
    let nc = (n + 1) * NX;
    let xo = |k: usize| k * NX;
    let uo = |k: usize| (n + 1) * NX + k * NU;
    let mut h = DMatrix::<f64>::zeros(nw, nw);
    let mut g = DVector::<f64>::zeros(nw);
    let mut e = DMatrix::<f64>::zeros(nc, nw);
    for k in 0..=n {
        h.view_mut((xo(k), xo(k)), (NX, NX)).copy_from(&lq.qxx[k]);
        g.rows_mut(xo(k), NX).copy_from(&lq.qx[k]);
    }
    for k in 0..n {
        h.view_mut((uo(k), uo(k)), (NU, NU)).copy_from(&lq.ruu[k]);
        h.view_mut((xo(k), uo(k)), (NX, NU)).copy_from(&lq.sxu[k]);
        h.view_mut((uo(k), xo(k)), (NU, NX))
            .copy_from(&lq.sxu[k].transpose());
        g.rows_mut(uo(k), NU).copy_from(&lq.ru[k]);
    }
    for i in 0..NX {
        e[(i, i)] = 1.0;
    }
    for k in 0..n {
        let row = (k + 1) * NX;
        e.view_mut((row, xo(k + 1)), (NX, NX))
            .copy_from(&SMatrix::<f64, NX, NX>::identity());
        e.view_mut((row, xo(k)), (NX, NX)).copy_from(&(-lq.a[k]));
        e.view_mut((row, uo(k)), (NX, NU)).copy_from(&(-lq.b[k]));
    }
    let mut kkt = DMatrix::<f64>::zeros(nw + nc, nw + nc);
    kkt.view_mut((0, 0), (nw, nw)).copy_from(&h);
    kkt.view_mut((0, nw), (nw, nc)).copy_from(&e.transpose());
    kkt.view_mut((nw, 0), (nc, nw)).copy_from(&e);
    let mut rhs = DVector::<f64>::zeros(nw + nc);
    rhs.rows_mut(0, nw).copy_from(&(-&g));
    let sol = kkt.lu().solve(&rhs).unwrap();
    let mut err: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for k in 0..=n {
        for i in 0..NX {
            err = worst(err, (sol[xo(k) + i] - dx[k][i]).abs());
            scale = scale.max(dx[k][i].abs());
        }
    }
    for k in 0..n {
        for i in 0..NU {
            err = worst(err, (sol[uo(k) + i] - du[k][i]).abs());
            scale = scale.max(du[k][i].abs());
        }
    }
    println!("LQ vs dense KKT: max abs diff {err:e} (scale {scale:e})");
    assert!(err < 1e-9 * scale.max(1.0));
}

#[test]
fn lq_solution_is_optimal() {
    let n = 15;
    let lq = RandomLq::new(n, 0x0dd_ba11_5eed_0042);
    let (dx, du) = lq.solve();
    let j0 = lq.objective(&dx, &du);
    let mut rng = Rng(77);
    for trial in 0..20 {
        let eps = if trial < 10 { 1e-3 } else { 1e-1 };
        let mut du2 = du.clone();
        for u in du2.iter_mut() {
            *u += rng.vec::<NU>() * eps;
        }
        let mut dx2 = vec![SVector::<f64, NX>::zeros(); n + 1];
        for k in 0..n {
            dx2[k + 1] = lq.a[k] * dx2[k] + lq.b[k] * du2[k];
        }
        let j = lq.objective(&dx2, &du2);
        assert!(
            j > j0,
            "perturbation decreased the LQ objective: {j} <= {j0}"
        );
    }
    // First-order optimality in direction of each input component: central differences
    // of the reduced objective vanish.
    for k in [0, n / 2, n - 1] {
        for i in 0..NU {
            let h = 1e-5;
            let eval = |s: f64| {
                let mut du2 = du.clone();
                du2[k][i] += s;
                let mut dx2 = vec![SVector::<f64, NX>::zeros(); n + 1];
                for m in 0..n {
                    dx2[m + 1] = lq.a[m] * dx2[m] + lq.b[m] * du2[m];
                }
                lq.objective(&dx2, &du2)
            };
            let g = (eval(h) - eval(-h)) / (2.0 * h);
            assert!(g.abs() < 1e-5, "reduced gradient {g} at stage {k}");
        }
    }
}

#[test]
fn lq_without_linear_terms_reduces_to_lqr_gains() {
    let n = 10;
    let mut lq = RandomLq::new(n, 99);
    let q = lq.qxx[0];
    let r = lq.ruu[0];
    let qf = lq.qxx[n];
    for k in 0..n {
        lq.qxx[k] = q;
        lq.ruu[k] = r;
        lq.sxu[k] = SMatrix::zeros();
    }
    let mut k1 = vec![SMatrix::zeros(); n];
    let mut c1 = vec![SVector::zeros(); n];
    solve_tv_lq(&lq.problem(), &mut k1, &mut c1).unwrap();
    let mut k2 = vec![SMatrix::zeros(); n];
    let mut p2 = vec![SMatrix::zeros(); n + 1];
    tv_lqr(&lq.a, &lq.b, &q, &r, &qf, &mut k2, &mut p2).unwrap();
    let p0 = lqr::tv_lqr_gains(&lq.a, &lq.b, &q, &r, &qf, &mut k2.clone()).unwrap();
    assert_eq!(p0, p2[0]);
    for k in 0..n {
        assert!(amax(&(k1[k] - k2[k])) < 1e-10 * k2[k].amax().max(1.0));
    }
}
