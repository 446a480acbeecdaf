//! Shared helpers of the frames tests: a small builder in trep's frame syntax, the test
//! systems (the cranes, a pendulum on a forced cart, a richer tree), and the reference
//! data of `tests/data/frames/`.
#![allow(dead_code)]

use std::sync::Arc;

use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use vi_core::mechanics::frames::{
    ConfigSpec, DistanceLength, DistanceSpec, Embedding, ForceSpec, FrameKind, FrameSpec,
    FrameSystem, FrameValue, FramesSpec,
};

/// The JSON file `crates/vi_core/tests/data/frames/{name}`.
pub fn load(name: &str) -> Value {
    let path = format!("{}/tests/data/frames/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A JSON array of numbers.
pub fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// A JSON array of rows of numbers.
pub fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(nums).collect()
}

/// A frame argument: a configuration name or a fixed number.
pub enum Arg {
    Config(&'static str),
    Fixed(f64),
}

impl From<&'static str> for Arg {
    fn from(s: &'static str) -> Self {
        Arg::Config(s)
    }
}
impl From<f64> for Arg {
    fn from(x: f64) -> Self {
        Arg::Fixed(x)
    }
}

/// One frame in trep syntax, with its children.
pub struct F {
    kind: FrameKind,
    arg: Arg,
    name: &'static str,
    mass: [f64; 4],
    kinematic: bool,
    children: Vec<F>,
}

macro_rules! ctor {
    ($name:ident, $kind:ident) => {
        pub fn $name(arg: impl Into<Arg>, name: &'static str) -> F {
            F {
                kind: FrameKind::$kind,
                arg: arg.into(),
                name,
                mass: [0.0; 4],
                kinematic: false,
                children: Vec::new(),
            }
        }
    };
}
ctor!(tx, Tx);
ctor!(ty, Ty);
ctor!(tz, Tz);
ctor!(rx, Rx);
ctor!(ry, Ry);
ctor!(rz, Rz);

impl F {
    pub fn mass(mut self, m: f64) -> F {
        self.mass[0] = m;
        self
    }
    pub fn body(mut self, m: [f64; 4]) -> F {
        self.mass = m;
        self
    }
    pub fn kinematic(mut self) -> F {
        self.kinematic = true;
        self
    }
    pub fn with(mut self, children: Vec<F>) -> F {
        self.children = children;
        self
    }
}

/// A trep-like system under construction.
pub struct Builder {
    pub spec: FramesSpec,
    default_damping: f64,
    damping_overrides: Vec<(&'static str, f64)>,
}

impl Builder {
    pub fn new(frames: Vec<F>) -> Self {
        let mut spec = FramesSpec {
            configs: Vec::new(),
            frames: Vec::new(),
            gravity: [0.0; 3],
            damping: Vec::new(),
            distances: Vec::new(),
            forces: Vec::new(),
        };
        fn add(spec: &mut FramesSpec, f: F, parent: Option<usize>) {
            let value = match f.arg {
                Arg::Fixed(x) => FrameValue::Fixed(x),
                Arg::Config(c) => {
                    spec.configs.push(ConfigSpec {
                        name: c.to_string(),
                        kinematic: f.kinematic,
                    });
                    FrameValue::Config(spec.configs.len() - 1)
                }
            };
            spec.frames.push(FrameSpec {
                name: f.name.to_string(),
                parent,
                kind: f.kind,
                value,
                mass: f.mass[0],
                inertia: [f.mass[1], f.mass[2], f.mass[3]],
            });
            let me = spec.frames.len() - 1;
            for c in f.children {
                add(spec, c, Some(me));
            }
        }
        for f in frames {
            add(&mut spec, f, None);
        }
        Self {
            spec,
            default_damping: 0.0,
            damping_overrides: Vec::new(),
        }
    }
    fn frame(&self, name: &str) -> usize {
        self.spec
            .frames
            .iter()
            .position(|f| f.name == name)
            .unwrap()
    }
    fn config(&self, name: &str) -> Option<usize> {
        self.spec.configs.iter().position(|c| c.name == name)
    }
    pub fn gravity(mut self, g: [f64; 3]) -> Self {
        self.spec.gravity = g;
        self
    }
    pub fn damping(mut self, c: f64, overrides: &[(&'static str, f64)]) -> Self {
        self.default_damping = c;
        self.damping_overrides = overrides.to_vec();
        self
    }
    pub fn distance(mut self, a: &str, b: &str, length: Arg) -> Self {
        let length = match length {
            Arg::Fixed(x) => DistanceLength::Fixed(x),
            Arg::Config(c) => DistanceLength::Config(self.config(c).unwrap_or_else(|| {
                self.spec.configs.push(ConfigSpec {
                    name: c.to_string(),
                    kinematic: true,
                });
                self.spec.configs.len() - 1
            })),
        };
        let (frame_a, frame_b) = (self.frame(a), self.frame(b));
        self.spec.distances.push(DistanceSpec {
            frame_a,
            frame_b,
            length,
        });
        self
    }
    pub fn force(mut self, config: &str, name: &str) -> Self {
        let config = self.config(config).unwrap();
        self.spec.forces.push(ForceSpec {
            config,
            name: name.to_string(),
        });
        self
    }
    pub fn finish(mut self) -> FramesSpec {
        self.spec.damping = self
            .spec
            .configs
            .iter()
            .map(|c| {
                self.damping_overrides
                    .iter()
                    .find(|(n, _)| *n == c.name)
                    .map_or(self.default_damping, |(_, d)| *d)
            })
            .collect();
        self.spec
    }
    pub fn build(self) -> Arc<FrameSystem> {
        Arc::new(FrameSystem::new(self.finish()).expect("valid system"))
    }
}

/// The planar crane of the issue text (trep's `system_definition.py`).
pub fn planar_crane(mass: f64, g: f64, c: f64, h0: f64) -> Arc<FrameSystem> {
    Builder::new(vec![
        tx("xm", "x-mass").with(vec![ty("ym", "y-mass").mass(mass)]),
        ty(h0, "robot_plane").with(vec![tx("xr", "x-robot").kinematic()]),
    ])
    .gravity([0.0, -g, 0.0])
    .damping(c, &[])
    .distance("y-mass", "x-robot", Arg::Config("r"))
    .build()
}

/// The spatial crane: the mass at (xm, ym, zm), z up; the robot at (xr, yr, h0).
pub fn spatial_crane(mass: f64, g: f64, c: f64, h0: f64) -> Arc<FrameSystem> {
    Builder::new(vec![
        tx("xm", "x-mass").with(vec![
            ty("ym", "y-mass").with(vec![tz("zm", "z-mass").mass(mass)]),
        ]),
        tz(h0, "robot_plane").with(vec![
            tx("xr", "x-robot")
                .kinematic()
                .with(vec![ty("yr", "y-robot").kinematic()]),
        ]),
    ])
    .gravity([0.0, 0.0, -g])
    .damping(c, &[])
    .distance("z-mass", "y-robot", Arg::Config("r"))
    .build()
}

/// The reference system: a pendulum on a force-driven cart.
pub fn forced_cart_pendulum() -> Arc<FrameSystem> {
    Builder::new(vec![tx("xc", "cart").mass(1.0).with(vec![
        rz("th", "pivot").with(vec![ty(-0.5, "bob").mass(0.25)]),
    ])])
    .gravity([0.0, -9.81, 0.0])
    .damping(0.05, &[])
    .force("xc", "u_xc")
    .build()
}

/// The richer tree: rotations about all three axes, rigid bodies with inertia, fixed
/// offsets and a fixed rotation, a distance of fixed length and one of kinematic length,
/// two force inputs, per-configuration damping, a kinematic frame configuration.
///
/// Configurations (trep order): x, th1, phi, psi (dynamic), k, len (kinematic);
/// nd 4, nk 2, nc 2, nf 2.
pub fn rich_tree(damped: bool) -> Arc<FrameSystem> {
    let b = Builder::new(vec![
        tx("x", "cart")
            .mass(1.0)
            .with(vec![rz("th1", "arm1").with(vec![
            ty(-0.5, "link1")
                .body([0.3, 0.01, 0.02, 0.03])
                .with(vec![rx("phi", "j2").with(vec![ry(0.3, "tilt").with(vec![
                    tz(-0.4, "bob2").body([0.2, 0.004, 0.005, 0.006]),
                ])])]),
        ])]),
        tz(0.7, "mount").with(vec![
            ry("psi", "spinner")
                .body([0.5, 0.1, 0.2, 0.15])
                .with(vec![tx(0.2, "tip").mass(0.1)]),
        ]),
        ty(-1.5, "rail").with(vec![tx("k", "robot").kinematic()]),
    ])
    .gravity([0.3, -9.81, 0.2])
    .distance("bob2", "robot", Arg::Config("len"))
    .distance("tip", "cart", Arg::Fixed(1.1))
    .force("th1", "tau")
    .force("x", "push");
    let b = if damped {
        b.damping(0.05, &[("psi", 0.2)])
    } else {
        b
    };
    b.build()
}

/// Scatter a user vector into a zero-padded one.
pub fn scatter<const N: usize>(index: &[usize], user: &[f64]) -> SVector<f64, N> {
    let mut out = SVector::<f64, N>::zeros();
    Embedding::scatter(index, user, out.as_mut_slice());
    out
}

/// Gather a user vector from a padded one.
pub fn gather<const N: usize>(index: &[usize], padded: &SVector<f64, N>) -> Vec<f64> {
    let mut out = vec![0.0; index.len()];
    Embedding::gather(index, padded.as_slice(), &mut out);
    out
}

/// The user block `[rows, cols]` of a padded matrix.
pub fn block<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    rows: &[usize],
    cols: &[usize],
) -> Vec<Vec<f64>> {
    rows.iter()
        .map(|&i| cols.iter().map(|&j| m[(i, j)]).collect())
        .collect()
}

/// max |a − b| over two equally shaped nested lists.
pub fn max_abs_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).map(|(p, q)| (p - q).abs())
        })
        .fold(0.0, f64::max)
}

/// max |a − b| of two vectors.
pub fn max_abs_diff1(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
}

/// A configuration of the rich tree (trep order) on its constraint manifold: the cart
/// placed so that the tip is at 1.1 from it, the length configuration equal to the
/// bob–robot distance.
pub fn on_manifold(sys: &Arc<FrameSystem>, th1: f64, phi: f64, psi: f64, k: f64) -> Vec<f64> {
    let mut q = vec![0.0, th1, phi, psi, k, 1.0];
    let tip = sys.frame_positions(&q).unwrap()[8];
    // |tip − (x, 0, 0)| = 1.1, the cart on the side x < tip_x.
    q[0] = tip[0] - (1.1f64 * 1.1 - tip[1] * tip[1] - tip[2] * tip[2]).sqrt();
    let pos = sys.frame_positions(&q).unwrap();
    let (b, r) = (pos[5], pos[10]);
    q[5] = ((b[0] - r[0]).powi(2) + (b[1] - r[1]).powi(2) + (b[2] - r[2]).powi(2)).sqrt();
    assert!(sys.constraints(&q).unwrap().iter().all(|h| h.abs() < 1e-12));
    q
}
