//! `FrameSystem::new` rejects bad specs with messages that name the offending frame,
//! configuration, distance or force; size classes and embeddings are consistent.

mod frames_support;

use frames_support::*;
use vi_core::mechanics::frames::{
    ClassSizes, DistanceLength, Embedding, FrameSystem, FrameValue, FramesMechanicsSmall,
    FramesSpec, SizeClass,
};

fn crane_spec() -> FramesSpec {
    Builder::new(vec![
        tx("xm", "x-mass").with(vec![ty("ym", "y-mass").mass(0.1244)]),
        ty(1.0, "robot_plane").with(vec![tx("xr", "x-robot").kinematic()]),
    ])
    .gravity([0.0, -9.81, 0.0])
    .damping(0.05, &[])
    .distance("y-mass", "x-robot", Arg::Config("r"))
    .finish()
}

fn rejects(spec: FramesSpec, needles: &[&str]) {
    let e = FrameSystem::new(spec).expect_err("must be rejected");
    let msg = e.to_string();
    for n in needles {
        assert!(msg.contains(n), "message {msg:?} should mention {n:?}");
    }
}

#[test]
fn the_crane_spec_is_valid() {
    let s = FrameSystem::new(crane_spec()).unwrap();
    assert_eq!(
        s.frame_names(),
        ["x-mass", "y-mass", "robot_plane", "x-robot"]
    );
    assert_eq!(s.dynamic_names(), ["xm", "ym"]);
    assert_eq!(s.kinematic_names(), ["xr", "r"]);
}

#[test]
fn frame_errors_name_the_frame() {
    let mut s = crane_spec();
    s.frames[1].mass = -1.0;
    rejects(s, &["frame 'y-mass'", "mass"]);
    let mut s = crane_spec();
    s.frames[1].inertia = [0.0, f64::NAN, 0.0];
    rejects(s, &["frame 'y-mass'", "inertia"]);
    let mut s = crane_spec();
    s.frames[0].parent = Some(2);
    rejects(s, &["frame 'x-mass'", "parent"]);
    let mut s = crane_spec();
    s.frames[2].value = FrameValue::Fixed(f64::INFINITY);
    rejects(s, &["frame 'robot_plane'", "finite"]);
    let mut s = crane_spec();
    s.frames[3].name = "y-mass".into();
    rejects(s, &["'y-mass'", "more than once"]);
    let mut s = crane_spec();
    s.frames[3].value = FrameValue::Config(7);
    rejects(s, &["frame 'x-robot'", "configuration index 7"]);
    let mut s = crane_spec();
    s.frames.clear();
    rejects(s, &["at least one frame"]);
}

#[test]
fn configuration_errors_name_the_configuration() {
    let mut s = crane_spec();
    s.configs[2].name = "xm".into();
    rejects(s, &["'xm'", "more than once"]);
    let mut s = crane_spec();
    s.frames[3].value = FrameValue::Config(0);
    rejects(
        s,
        &["configuration 'xm'", "two frames", "'x-mass'", "'x-robot'"],
    );
    let mut s = crane_spec();
    for c in &mut s.configs {
        c.kinematic = true;
    }
    rejects(s, &["dynamic"]);
    let mut s = crane_spec();
    s.frames[1].mass = 0.0;
    rejects(s, &["'xm'", "moves no mass"]);
    let mut s = crane_spec();
    s.damping[1] = -0.1;
    rejects(s, &["damping", "'ym'"]);
    let mut s = crane_spec();
    s.damping.pop();
    rejects(s, &["damping", "one entry per configuration"]);
    let mut s = crane_spec();
    s.gravity[2] = f64::NAN;
    rejects(s, &["gravity"]);
}

#[test]
fn distance_and_force_errors_name_them() {
    let mut s = crane_spec();
    s.distances[0].length = DistanceLength::Fixed(0.0);
    rejects(s, &["distance #0", "'y-mass'", "'x-robot'", "> 0"]);
    let mut s = crane_spec();
    s.distances[0].length = DistanceLength::Config(0);
    rejects(s, &["distance #0", "'xm'", "kinematic"]);
    let mut s = crane_spec();
    s.distances[0].frame_b = s.distances[0].frame_a;
    rejects(s, &["distance #0", "'y-mass'"]);
    let mut s = crane_spec();
    s.distances[0].frame_b = 9;
    rejects(s, &["distance #0", "frame_b"]);
    // Removing the distance leaves `r` unused.
    let mut s = crane_spec();
    s.distances.clear();
    rejects(s, &["configuration 'r'", "not used"]);
    let s = Builder::new(vec![
        tx("xm", "x-mass").with(vec![ty("ym", "y-mass").mass(0.1244)]),
        ty(1.0, "robot_plane").with(vec![tx("xr", "x-robot").kinematic()]),
    ])
    .force("xr", "push")
    .finish();
    rejects(s, &["'push'", "kinematic configuration 'xr'"]);
    let s = Builder::new(vec![
        tx("xm", "x-mass")
            .mass(1.0)
            .with(vec![tx("xr", "x-robot").kinematic()]),
    ])
    .force("xm", "xr")
    .finish();
    rejects(s, &["input name 'xr'"]);
}

#[test]
fn size_classes_and_embeddings() {
    let crane = planar_crane(0.1244, 9.81, 0.05, 1.0);
    assert_eq!(crane.size_class(), Some(SizeClass::Small));
    let emb = Embedding::new(&crane, SizeClass::Small.sizes()).unwrap();
    // Small: nd 3, nk 3: q = [xm, ym, pad, xr, r, pad], p = 6..9, v = 9..12.
    assert_eq!(emb.configs, [0, 1, 3, 4]);
    assert_eq!(emb.states, [0, 1, 3, 4, 6, 7, 9, 10]);
    assert_eq!(emb.inputs, [1, 2]);
    assert_eq!(
        *FramesMechanicsSmall::new(crane.clone())
            .unwrap()
            .embedding(),
        emb
    );
    // The rich tree (nd 4, nk 2, nc 2, nf 2) needs the medium class.
    let rich = rich_tree(true);
    assert_eq!(rich.size_class(), Some(SizeClass::Medium));
    assert!(FramesMechanicsSmall::new(rich.clone()).is_err());
    // Padded constraints need padded dynamic configurations.
    let three_dyn = Builder::new(vec![
        tx("a", "a").with(vec![ty("b", "b").with(vec![tz("c", "c").mass(1.0)])]),
    ])
    .finish();
    let s = FrameSystem::new(three_dyn).unwrap();
    assert!(
        !s.fits(SizeClass::Small.sizes()),
        "nd 3, nc 0 leaves no slot for the padded constraint"
    );
    assert_eq!(s.size_class(), Some(SizeClass::Medium));
    // Too large for every class: a clear error with the sizes.
    let names: Vec<&'static str> = vec!["a", "b", "c", "d", "e", "f", "g", "h", "i", "j", "k", "l"];
    let mut chain = tx(names[11], "f11").mass(1.0);
    for (i, n) in names.iter().enumerate().take(11).rev() {
        let name: &'static str = Box::leak(format!("f{i}").into_boxed_str());
        chain = tx(*n, name).mass(1.0).with(vec![chain]);
    }
    let big = FrameSystem::new(Builder::new(vec![chain]).finish()).unwrap();
    assert_eq!(big.nd(), 12);
    assert_eq!(big.size_class(), None);
    let msg = big.require_size_class().unwrap_err().to_string();
    assert!(
        msg.contains("12 dynamic") && msg.contains("largest size class"),
        "{msg}"
    );
    for c in SizeClass::ALL {
        let ClassSizes { nd, nk, nc, nf } = c.sizes();
        assert!(nd >= 8 || c != SizeClass::Large);
        assert_eq!(c.sizes().nx(), 2 * nd + 2 * nk);
        assert_eq!(c.sizes().nu(), nf + nk);
        assert!(nc <= nd);
    }
}

#[test]
fn argument_errors_name_the_argument() {
    let s = FrameSystem::new(crane_spec()).unwrap();
    let e = s.frame_positions(&[0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("q") && e.contains("length 4"), "{e}");
    let e = s
        .energy(&[0.0; 4], &[0.0, f64::NAN, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("v[1]"), "{e}");
}

/// The kinematic domain: Distance length configurations must stay > 0 (the crane's
/// r > 0), in inputs and states; other kinematic configurations may take any value.
#[test]
fn the_kinematic_domain_is_positive_lengths() {
    use vi_core::DiscreteSystem;
    use vi_core::mechanics::frames::FramesVISmall;
    let m = FramesMechanicsSmall::new(planar_crane(0.1244, 9.81, 0.05, 1.0)).unwrap();
    let emb = m.embedding().clone();
    let vi = FramesVISmall::new(m, 0.1).unwrap();
    let u = |xr: f64, r: f64| scatter::<4>(&emb.inputs, &[xr, r]);
    assert!(vi.input_in_domain(&u(-5.0, 0.5)));
    assert!(!vi.input_in_domain(&u(0.0, 0.0)));
    assert!(!vi.input_in_domain(&u(0.0, -0.3)));
    let x = |r: f64| scatter::<12>(&emb.states, &[0.0, 1.0 - r, 0.0, r, 0.0, 0.0, 0.0, 0.0]);
    assert!(vi.state_in_domain(&x(0.8)));
    assert!(!vi.state_in_domain(&x(-0.8)));
    let mut d = Default::default();
    assert!(vi.step(&x(0.8), &u(0.1, 0.8), &mut d).is_ok());
}
