//! The plain-data description of a frames system ([`FramesSpec`]) and its validated form
//! ([`FrameSystem`]).
//!
//! The bindings build a [`FramesSpec`] from the dictionary that `craneopt.frames.System`
//! produces; [`FrameSystem::new`] checks it and precomputes what the evaluation needs
//! (trep's configuration order, the chain of ancestors of every frame).

use std::collections::{HashMap, HashSet};

use super::InvalidModel;

/// Most frames a system may have (a bound on the evaluation cost; every frame's pose is
/// recomputed from the root along its chain of ancestors).
pub const MAX_FRAMES: usize = 64;

/// The elementary transform of a frame relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// Translation along the parent's `x` axis.
    Tx,
    /// Translation along the parent's `y` axis.
    Ty,
    /// Translation along the parent's `z` axis.
    Tz,
    /// Rotation about the parent's `x` axis (right-handed, radians).
    Rx,
    /// Rotation about the parent's `y` axis (right-handed, radians).
    Ry,
    /// Rotation about the parent's `z` axis (right-handed, radians).
    Rz,
}

impl FrameKind {
    /// The axis index (0 = x, 1 = y, 2 = z).
    #[inline]
    pub fn axis(self) -> usize {
        match self {
            FrameKind::Tx | FrameKind::Rx => 0,
            FrameKind::Ty | FrameKind::Ry => 1,
            FrameKind::Tz | FrameKind::Rz => 2,
        }
    }

    /// `true` for the rotations.
    #[inline]
    pub fn is_rotation(self) -> bool {
        matches!(self, FrameKind::Rx | FrameKind::Ry | FrameKind::Rz)
    }

    /// trep's constructor name (`"tx"`, …, `"rz"`).
    pub fn name(self) -> &'static str {
        match self {
            FrameKind::Tx => "tx",
            FrameKind::Ty => "ty",
            FrameKind::Tz => "tz",
            FrameKind::Rx => "rx",
            FrameKind::Ry => "ry",
            FrameKind::Rz => "rz",
        }
    }
}

/// The amount of a frame's transform: a configuration or a fixed number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameValue {
    /// The configuration with this index into [`FramesSpec::configs`] (creation order).
    Config(usize),
    /// A fixed offset (m) or angle (rad).
    Fixed(f64),
}

/// One frame of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSpec {
    /// The frame's name (unique among the named frames; may be empty for an unnamed frame).
    pub name: String,
    /// The index of the parent frame, which must come earlier; `None` for the world.
    pub parent: Option<usize>,
    /// The elementary transform relative to the parent.
    pub kind: FrameKind,
    /// Its amount.
    pub value: FrameValue,
    /// A point mass at the frame's origin (kg; 0 = none).
    pub mass: f64,
    /// Principal moments of inertia about the frame's own axes (kg m²; 0 = none).
    pub inertia: [f64; 3],
}

/// One configuration, in creation order.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigSpec {
    /// The configuration's name (unique).
    pub name: String,
    /// `true` for a kinematic (prescribed) configuration.
    pub kinematic: bool,
}

/// The length of a [`DistanceSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DistanceLength {
    /// A fixed length (m, > 0).
    Fixed(f64),
    /// The kinematic configuration with this index into [`FramesSpec::configs`].
    Config(usize),
}

/// A distance constraint `h = |p_a − p_b|² − L²` (trep's squared form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceSpec {
    /// Index of the first frame.
    pub frame_a: usize,
    /// Index of the second frame.
    pub frame_b: usize,
    /// The length `L`.
    pub length: DistanceLength,
}

/// A force input (trep's `ConfigForce`): the generalized force on `config` is the input.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceSpec {
    /// Index into [`FramesSpec::configs`] of the (dynamic) configuration it acts on.
    pub config: usize,
    /// The input's name.
    pub name: String,
}

/// A whole frames system as plain data.
#[derive(Debug, Clone, PartialEq)]
pub struct FramesSpec {
    /// The configurations in creation order.
    pub configs: Vec<ConfigSpec>,
    /// The frames; a parent comes before its children.
    pub frames: Vec<FrameSpec>,
    /// The gravitational acceleration (m/s²), `V = −Σ m g·p`.
    pub gravity: [f64; 3],
    /// Viscous damping per configuration (creation order; N s/m or N m s/rad):
    /// `F_i = −c_i q̇_i`. It acts on dynamic configurations only; entries of kinematic
    /// configurations are accepted and ignored (trep's `Damping` does the same).
    pub damping: Vec<f64>,
    /// Distance constraints.
    pub distances: Vec<DistanceSpec>,
    /// Force inputs, in creation order.
    pub forces: Vec<ForceSpec>,
}

/// A precomputed frame: its transform with the configuration resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrameLocal {
    pub(crate) kind: FrameKind,
    /// The configuration (creation index) or `None` for a fixed value.
    pub(crate) config: Option<usize>,
    /// The fixed value (unused for a configuration).
    pub(crate) fixed: f64,
    /// `cos`, `sin` of a fixed rotation.
    pub(crate) cos_sin: (f64, f64),
}

/// A validated frames system: the spec plus trep's configuration order and the chains of
/// ancestors that the evaluation walks.
///
/// Configuration order (trep's): dynamic configurations first, then kinematic ones, each
/// in creation order. State `x = [q (nq), p (nd), v (nk)]`, input
/// `u = [force inputs (nf), kinematic configurations at k+1 (nk)]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSystem {
    spec: FramesSpec,
    /// Creation index → trep index.
    pub(crate) rank: Vec<usize>,
    /// Trep index → creation index.
    pub(crate) order: Vec<usize>,
    nd: usize,
    nk: usize,
    pub(crate) locals: Vec<FrameLocal>,
    /// For every frame, the frames from the root down to it (inclusive).
    pub(crate) chains: Vec<Vec<usize>>,
    /// Frames with a point mass or an inertia.
    pub(crate) bodies: Vec<usize>,
    /// Damping per creation index, zero on kinematic configurations.
    pub(crate) damping_eff: Vec<f64>,
    config_names: Vec<String>,
    state_names: Vec<String>,
    input_names: Vec<String>,
    frame_names: Vec<String>,
}

fn label(frames: &[FrameSpec], i: usize) -> String {
    if frames[i].name.is_empty() {
        format!("frame #{i} (unnamed)")
    } else {
        format!("frame '{}'", frames[i].name)
    }
}

fn err(message: String) -> InvalidModel {
    InvalidModel { message }
}

impl FrameSystem {
    /// Validates `spec`.
    ///
    /// # Errors
    /// [`InvalidModel`] whose message names the offending frame, configuration, distance
    /// or force: no frames or more than [`MAX_FRAMES`]; a parent that is not an earlier
    /// frame; an index out of range; duplicate configuration, frame or input names; a
    /// configuration used by two frames or not used at all; non-finite fixed values;
    /// masses or inertias not finite and ≥ 0; no dynamic configuration; a dynamic
    /// configuration that moves no mass; gravity not finite; damping of the wrong length
    /// or not finite and ≥ 0; a distance between a frame and itself, with a fixed length
    /// not finite and > 0, or with a length configuration that is not kinematic; a force
    /// input on a kinematic configuration.
    pub fn new(spec: FramesSpec) -> Result<Self, InvalidModel> {
        let n_frames = spec.frames.len();
        let n_configs = spec.configs.len();
        if n_frames == 0 {
            return Err(err("a frames system needs at least one frame".into()));
        }
        if n_frames > MAX_FRAMES {
            return Err(err(format!(
                "a frames system has at most {MAX_FRAMES} frames, got {n_frames}"
            )));
        }
        // Configurations.
        let mut seen = HashSet::new();
        for (i, c) in spec.configs.iter().enumerate() {
            if c.name.is_empty() {
                return Err(err(format!("configuration #{i} has an empty name")));
            }
            if !seen.insert(c.name.as_str()) {
                return Err(err(format!(
                    "configuration name '{}' is used more than once",
                    c.name
                )));
            }
        }
        let cname = |i: usize| spec.configs[i].name.as_str();
        // Frames.
        let mut frame_seen = HashSet::new();
        let mut config_frame: Vec<Option<usize>> = vec![None; n_configs];
        for (i, f) in spec.frames.iter().enumerate() {
            let l = label(&spec.frames, i);
            if !f.name.is_empty() && !frame_seen.insert(f.name.as_str()) {
                return Err(err(format!(
                    "frame name '{}' is used more than once",
                    f.name
                )));
            }
            if let Some(p) = f.parent
                && p >= i
            {
                return Err(err(format!(
                    "{l}: parent index {p} must refer to an earlier frame (< {i})"
                )));
            }
            match f.value {
                FrameValue::Config(c) => {
                    if c >= n_configs {
                        return Err(err(format!(
                            "{l}: configuration index {c} out of range ({n_configs} configurations)"
                        )));
                    }
                    if let Some(other) = config_frame[c] {
                        return Err(err(format!(
                            "configuration '{}' drives two frames: {} and {l}",
                            cname(c),
                            label(&spec.frames, other)
                        )));
                    }
                    config_frame[c] = Some(i);
                }
                FrameValue::Fixed(x) => {
                    if !x.is_finite() {
                        return Err(err(format!(
                            "{l}: the fixed {} value must be finite, got {x}",
                            f.kind.name()
                        )));
                    }
                }
            }
            if !(f.mass.is_finite() && f.mass >= 0.0) {
                return Err(err(format!(
                    "{l}: mass must be finite and >= 0, got {}",
                    f.mass
                )));
            }
            if f.inertia.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(err(format!(
                    "{l}: inertia must be finite and >= 0, got {:?}",
                    f.inertia
                )));
            }
        }
        if !spec.gravity.iter().all(|g| g.is_finite()) {
            return Err(err(format!(
                "gravity must be finite, got {:?}",
                spec.gravity
            )));
        }
        if spec.damping.len() != n_configs {
            return Err(err(format!(
                "damping must have one entry per configuration ({n_configs}), got {}",
                spec.damping.len()
            )));
        }
        for (i, c) in spec.damping.iter().enumerate() {
            if !(c.is_finite() && *c >= 0.0) {
                return Err(err(format!(
                    "damping of configuration '{}' must be finite and >= 0, got {c}",
                    cname(i)
                )));
            }
        }
        // Distances.
        let mut length_used = vec![false; n_configs];
        for (k, d) in spec.distances.iter().enumerate() {
            for (which, f) in [("frame_a", d.frame_a), ("frame_b", d.frame_b)] {
                if f >= n_frames {
                    return Err(err(format!(
                        "distance #{k}: {which} index {f} out of range ({n_frames} frames)"
                    )));
                }
            }
            if d.frame_a == d.frame_b {
                return Err(err(format!(
                    "distance #{k}: both ends are {}",
                    label(&spec.frames, d.frame_a)
                )));
            }
            let ends = format!(
                "distance #{k} ({} to {})",
                label(&spec.frames, d.frame_a),
                label(&spec.frames, d.frame_b)
            );
            match d.length {
                DistanceLength::Fixed(x) => {
                    if !(x.is_finite() && x > 0.0) {
                        return Err(err(format!(
                            "{ends}: a fixed length must be finite and > 0, got {x}"
                        )));
                    }
                }
                DistanceLength::Config(c) => {
                    if c >= n_configs {
                        return Err(err(format!(
                            "{ends}: length configuration index {c} out of range ({n_configs} configurations)"
                        )));
                    }
                    if !spec.configs[c].kinematic {
                        return Err(err(format!(
                            "{ends}: the length configuration '{}' must be kinematic",
                            cname(c)
                        )));
                    }
                    length_used[c] = true;
                }
            }
        }
        for c in 0..n_configs {
            if config_frame[c].is_none() && !length_used[c] {
                return Err(err(format!(
                    "configuration '{}' is not used by any frame or distance",
                    cname(c)
                )));
            }
        }
        // Forces.
        let mut input_seen: HashSet<&str> = spec
            .configs
            .iter()
            .filter(|c| c.kinematic)
            .map(|c| c.name.as_str())
            .collect();
        for (k, f) in spec.forces.iter().enumerate() {
            if f.config >= n_configs {
                return Err(err(format!(
                    "force input #{k} ('{}'): configuration index {} out of range ({n_configs} configurations)",
                    f.name, f.config
                )));
            }
            if spec.configs[f.config].kinematic {
                return Err(err(format!(
                    "force input '{}' acts on the kinematic configuration '{}'; forces act on dynamic configurations only",
                    f.name,
                    cname(f.config)
                )));
            }
            if f.name.is_empty() {
                return Err(err(format!("force input #{k} has an empty name")));
            }
            if !input_seen.insert(f.name.as_str()) {
                return Err(err(format!(
                    "input name '{}' is used more than once (force inputs and kinematic configurations share the input names)",
                    f.name
                )));
            }
        }
        // Chains and masses.
        let mut chains: Vec<Vec<usize>> = Vec::with_capacity(n_frames);
        for (i, f) in spec.frames.iter().enumerate() {
            let mut chain = match f.parent {
                Some(p) => chains[p].clone(),
                None => Vec::new(),
            };
            chain.push(i);
            chains.push(chain);
        }
        let has_mass = |f: &FrameSpec| f.mass > 0.0 || f.inertia.iter().any(|x| *x > 0.0);
        let bodies: Vec<usize> = (0..n_frames)
            .filter(|&i| has_mass(&spec.frames[i]))
            .collect();
        let n_dynamic = spec.configs.iter().filter(|c| !c.kinematic).count();
        if n_dynamic == 0 {
            return Err(err(
                "a frames system needs at least one dynamic (not kinematic) configuration".into(),
            ));
        }
        for (c, frame) in config_frame.iter().enumerate() {
            if spec.configs[c].kinematic {
                continue;
            }
            // A dynamic configuration drives a frame (lengths are kinematic).
            let Some(f) = *frame else {
                continue;
            };
            if !bodies.iter().any(|&b| chains[b].contains(&f)) {
                return Err(err(format!(
                    "dynamic configuration '{}' moves no mass: no frame at or below {} has a mass or an inertia",
                    cname(c),
                    label(&spec.frames, f)
                )));
            }
        }
        // Trep order.
        let order: Vec<usize> = (0..n_configs)
            .filter(|&c| !spec.configs[c].kinematic)
            .chain((0..n_configs).filter(|&c| spec.configs[c].kinematic))
            .collect();
        let mut rank = vec![0; n_configs];
        for (t, &c) in order.iter().enumerate() {
            rank[c] = t;
        }
        let nd = n_dynamic;
        let nk = n_configs - nd;
        let locals = spec
            .frames
            .iter()
            .map(|f| {
                let (config, fixed) = match f.value {
                    FrameValue::Config(c) => (Some(c), 0.0),
                    FrameValue::Fixed(x) => (None, x),
                };
                FrameLocal {
                    kind: f.kind,
                    config,
                    fixed,
                    cos_sin: (fixed.cos(), fixed.sin()),
                }
            })
            .collect();
        let damping_eff = (0..n_configs)
            .map(|c| {
                if spec.configs[c].kinematic {
                    0.0
                } else {
                    spec.damping[c]
                }
            })
            .collect();
        let config_names: Vec<String> = order
            .iter()
            .map(|&c| spec.configs[c].name.clone())
            .collect();
        let mut state_names = config_names.clone();
        state_names.extend(config_names[..nd].iter().map(|n| format!("p_{n}")));
        state_names.extend(config_names[nd..].iter().map(|n| format!("v_{n}")));
        let mut input_names: Vec<String> = spec.forces.iter().map(|f| f.name.clone()).collect();
        input_names.extend(config_names[nd..].iter().cloned());
        let frame_names = spec.frames.iter().map(|f| f.name.clone()).collect();
        Ok(Self {
            spec,
            rank,
            order,
            nd,
            nk,
            locals,
            chains,
            bodies,
            damping_eff,
            config_names,
            state_names,
            input_names,
            frame_names,
        })
    }

    /// The spec this system was built from.
    #[inline]
    pub fn spec(&self) -> &FramesSpec {
        &self.spec
    }

    /// Configuration names in trep order (dynamic, then kinematic).
    #[inline]
    pub fn config_names(&self) -> &[String] {
        &self.config_names
    }

    /// The dynamic configuration names (creation order).
    #[inline]
    pub fn dynamic_names(&self) -> &[String] {
        &self.config_names[..self.nd]
    }

    /// The kinematic configuration names (creation order).
    #[inline]
    pub fn kinematic_names(&self) -> &[String] {
        &self.config_names[self.nd..]
    }

    /// State names: the configurations, `p_<name>` of the dynamic ones, `v_<name>` of the
    /// kinematic ones.
    #[inline]
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }

    /// Input names: the force inputs, then the kinematic configurations.
    #[inline]
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// Frame names in spec order (empty for unnamed frames).
    #[inline]
    pub fn frame_names(&self) -> &[String] {
        &self.frame_names
    }

    /// Number of configurations.
    #[inline]
    pub fn nq(&self) -> usize {
        self.nd + self.nk
    }

    /// Number of dynamic configurations.
    #[inline]
    pub fn nd(&self) -> usize {
        self.nd
    }

    /// Number of kinematic configurations.
    #[inline]
    pub fn nk(&self) -> usize {
        self.nk
    }

    /// Number of constraints.
    #[inline]
    pub fn nc(&self) -> usize {
        self.spec.distances.len()
    }

    /// Number of force inputs.
    #[inline]
    pub fn nf(&self) -> usize {
        self.spec.forces.len()
    }

    /// State size `nq + nd + nk`.
    #[inline]
    pub fn nx(&self) -> usize {
        self.nq() + self.nd + self.nk
    }

    /// Input size `nf + nk`.
    #[inline]
    pub fn nu(&self) -> usize {
        self.nf() + self.nk
    }

    /// The trep index of every configuration, by creation index.
    #[inline]
    pub fn config_order(&self) -> &[usize] {
        &self.rank
    }

    /// A map from configuration name to its trep index.
    pub fn config_index(&self) -> HashMap<&str, usize> {
        self.config_names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.as_str(), i))
            .collect()
    }
}
