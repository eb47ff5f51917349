//! The shipped torus model, `models/torus-v1.bin`, and the calibrated particle filter on it: the
//! blob has the shape of its card and writes back the same bytes; on a rendered walk seen by a
//! camera 35° down, a seeded filter follows the walker, reproduces the golden track, its
//! estimators agree where the posterior is unimodal, and frames after the first allocate nothing.
//!
//! Set `CASCADE_POSE_BLESS=1` to rewrite `tests/golden/torus-v1.track` (only with a new model or
//! an intended change of the filter).
#![cfg(all(feature = "train", not(target_arch = "wasm32")))]

mod support;

use cascade_pose::geometry::calibration::{Calibration, SceneCamera};
use cascade_pose::model::torus::{from_bytes, to_bytes};
use cascade_pose::track::particle::{Estimator, ParticleOptions, ParticleTracker};
use cascade_pose::train::body::{walking_pose, BodyParams};
use cascade_pose::train::mocap::Pose3d;
use cascade_pose::train::walk_scenes::{render_walk, standard_paths, SceneOptions, WalkScene};
use support::allocations;

const BLOB: &[u8] = include_bytes!("../models/torus-v1.bin");
const GOLDEN: &str = include_str!("golden/torus-v1.track");

#[test]
fn the_shipped_blob_has_the_shape_of_its_card() {
    let m = from_bytes(BLOB).unwrap();
    assert_eq!(m.landmarks(), 64);
    assert_eq!(m.views().len(), 8);
    assert_eq!(m.upper_split(), (20, 44));
    assert_eq!(to_bytes(&m).unwrap(), BLOB);
    // The head-top landmark of every view at mid-stance is 1.5-1.9 m up, the lowest near the ground.
    let mut s = vec![0.0; m.silhouette_len()];
    for v in 0..8 {
        m.silhouette_into(v, 0.3, &mut s).unwrap();
        assert!((1.5..1.9).contains(&s[1]), "view {v}: head top at {} m", s[1]);
        let lowest = s[..128].chunks_exact(2).map(|p| p[1]).fold(f32::INFINITY, f32::min);
        assert!(lowest.abs() < 0.1, "view {v}: lowest landmark at {lowest} m");
    }
}

fn scene(frames: usize) -> (WalkScene, SceneCamera) {
    let cycle: Vec<Pose3d> = (0..50).map(|k| walking_pose(k as f32 / 50.0, 1.75)).collect();
    let o = SceneOptions { frames, ..SceneOptions::default() };
    let scene = render_walk(&cycle, &BodyParams::average(), &standard_paths()[0], &o, 7).unwrap();
    let cal = Calibration::from_doc(scene.calibration.clone()).unwrap();
    let camera = SceneCamera::from_calibration(&cal).unwrap();
    (scene, camera)
}

fn tracker(camera: SceneCamera, scene: &WalkScene, viterbi: bool) -> ParticleTracker {
    let model = from_bytes(BLOB).unwrap();
    let options = ParticleOptions { particles: 300, viterbi, seed: 5, ..ParticleOptions::default() };
    let mut t = ParticleTracker::new(model, camera, options).unwrap();
    let t0 = scene.truth[0];
    t.add_person(t0.ground, t0.theta, std::f32::consts::FRAC_PI_4, 0.2).unwrap();
    t
}

#[test]
fn a_seeded_filter_follows_a_rendered_walker_and_reproduces_the_golden_track() {
    let (scene, camera) = scene(40);
    let mut t = tracker(camera, &scene, true);
    let mut lines = Vec::new();
    for (k, (frame, truth)) in scene.frames.iter().zip(&scene.truth).enumerate() {
        t.update(frame, k as f64 / 25.0).unwrap();
        let p = &t.people()[0];
        let mc = p.estimate(Estimator::MonteCarlo).unwrap();
        let s = mc.state;
        let err = (s.x - truth.ground[0]).hypot(s.y - truth.ground[1]);
        assert!(err < 0.5, "frame {k}: MC estimate {:.2} m from the walker", err);
        if k >= 10 {
            // Unimodal by now: the estimators agree.
            for e in [Estimator::Map, Estimator::Viterbi, Estimator::ViterbiWeighted] {
                let o = p.estimate(e).unwrap().state;
                assert!((o.x - s.x).hypot(o.y - s.y) < 0.3, "frame {k}: {} far from the MC mean", e.name());
            }
        }
        lines.push(format!("{k} {:.3} {:.3} {:.3} {:.3}", s.x, s.y, s.theta, s.mu));
    }
    let got = lines.join("\n") + "\n";
    if std::env::var_os("CASCADE_POSE_BLESS").is_some() {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/torus-v1.track"), &got).unwrap();
        return;
    }
    for (g, w) in got.lines().zip(GOLDEN.lines()) {
        let g: Vec<f32> = g.split(' ').map(|v| v.parse().unwrap()).collect();
        let w: Vec<f32> = w.split(' ').map(|v| v.parse().unwrap()).collect();
        assert!(g.iter().zip(&w).all(|(a, b)| (a - b).abs() <= 2e-3), "golden track: {g:?} vs {w:?}");
    }
    assert_eq!(got.lines().count(), GOLDEN.lines().count());
}

#[test]
fn frames_after_the_first_allocate_nothing() {
    let (scene, camera) = scene(4);
    let mut t = tracker(camera, &scene, true);
    t.update(&scene.frames[0], 0.0).unwrap();
    t.update(&scene.frames[1], 0.04).unwrap();
    let (_, n) = allocations(|| {
        t.update(&scene.frames[2], 0.08).unwrap();
        t.update(&scene.frames[3], 0.12).unwrap();
    });
    assert_eq!(n, 0, "{n} allocations in two frames");
}

#[test]
fn a_timestamp_that_goes_back_is_an_error_that_changes_nothing() {
    let (scene, camera) = scene(2);
    let mut t = tracker(camera, &scene, false);
    t.update(&scene.frames[0], 1.0).unwrap();
    let before = t.people()[0].particles().to_vec();
    assert!(t.update(&scene.frames[1], 0.5).is_err());
    assert!(t.update(&scene.frames[1], f64::NAN).is_err());
    assert_eq!(t.people()[0].particles(), &before[..]);
}

/// The image-plane mode (no calibration: webcams) follows the same walker in pixels: started from
/// the first frame's feet and scale, its feet estimate stays within a fifth of the person's height
/// of the true feet.
#[test]
fn the_image_plane_filter_follows_the_walker_in_pixels() {
    let (scene, camera) = scene(40);
    let model = from_bytes(BLOB).unwrap();
    let options = ParticleOptions { particles: 300, seed: 9, ..ParticleOptions::default() };
    let mut t = ParticleTracker::image_plane(model, options).unwrap();
    let truth_px = |k: usize| {
        let g = scene.truth[k].ground;
        let feet = camera.project(g[0], g[1], 0.0).unwrap();
        let head = camera.project(g[0], g[1], 1.7).unwrap();
        (feet, (head[0] - feet[0]).hypot(head[1] - feet[1]))
    };
    let (feet0, height0) = truth_px(0);
    t.add_person_in_image(feet0, height0 / 1.7, scene.truth[0].theta, std::f32::consts::FRAC_PI_4, 3.0).unwrap();
    // A calibrated start on an image-plane tracker is an error.
    assert!(t.add_person([0.0, 0.0], 0.0, 0.1, 0.1).is_err());
    for (k, frame) in scene.frames.iter().enumerate() {
        t.update(frame, k as f64 / 25.0).unwrap();
        let e = t.people()[0].estimate(Estimator::MonteCarlo).unwrap().state;
        let (feet, height) = truth_px(k);
        let err = (e.x - feet[0]).hypot(e.y - feet[1]);
        assert!(err < 0.2 * height, "frame {k}: feet {err:.1} px off for a {height:.0} px person");
        assert!((e.ppm * 1.7 / height - 1.0).abs() < 0.25, "frame {k}: scale {} vs {}", e.ppm * 1.7, height);
    }
}
