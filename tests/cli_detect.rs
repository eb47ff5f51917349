//! The `detect` and `track` verbs end to end: image files in, pose-set JSON and a drawing out,
//! and clear errors for bad input. Needs the image decoders (`--features train`).
#![cfg(all(feature = "train", not(target_arch = "wasm32")))]

use cascade_pose::poseset::PoseSet;
use std::process::Command;

// Only the golden frame is used here.
#[allow(dead_code)]
#[path = "support/frames.rs"]
mod frames;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cascade-pose")).arg("detect").args(args).output().unwrap()
}

#[test]
fn detect_writes_a_pose_set_for_every_image_and_draws_them() {
    let dir = std::env::temp_dir().join(format!("cascade-detect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("frame.png");
    let img = image::RgbImage::from_fn(200, 240, |x, y| image::Rgb([(x * 3 % 255) as u8, (y * 5 % 255) as u8, 90]));
    img.save(&png).unwrap();
    let json = dir.join("out.json");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cascades-v1.bin");
    let out = run(&[
        png.to_str().unwrap(),
        "--model",
        model,
        "--json",
        json.to_str().unwrap(),
        "--draw",
        dir.join("drawn").to_str().unwrap(),
        "--cascades",
        "20",
        "--filter",
        "5",
        "--stride",
        "16",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let set = PoseSet::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(set.images.len(), 1);
    assert_eq!((set.images[0].width, set.images[0].height), (200, 240));
    assert!(set.images[0].extra.contains_key("ms"));
    for p in &set.images[0].people {
        assert_eq!(p.joints.len(), 13);
        assert!(p.joints.iter().all(|j| (0.0..=1.0).contains(&j[2])), "{:?}", p.joints);
        assert!(p.score.is_some_and(|s| s > 0.0 && s <= 1.0));
    }
    assert!(dir.join("drawn/frame.png").exists());
    // Bad input: a missing model, a file that is not an image, a bad option value.
    let bad = [
        vec![png.to_str().unwrap(), "--model", "/nonexistent.bin", "--json", json.to_str().unwrap()],
        vec![model, "--model", model, "--json", json.to_str().unwrap()],
        vec![png.to_str().unwrap(), "--model", model, "--json", json.to_str().unwrap(), "--stride", "0"],
        vec![png.to_str().unwrap(), "--model", model, "--json", json.to_str().unwrap(), "--min-score", "nan"],
    ];
    for args in bad {
        let out = run(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(String::from_utf8_lossy(&out.stderr).starts_with("cascade-pose: "), "{args:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn track_gives_the_golden_walkers_the_same_ids_in_every_frame() {
    // The golden frame's two walkers (tests/golden/people.pgm), three times over as three frames.
    let dir = std::env::temp_dir().join(format!("cascade-track-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (w, h, px) = frames::pgm(frames::PEOPLE_PGM);
    let png = dir.join("people.png");
    image::GrayImage::from_raw(w as u32, h as u32, px.to_vec()).unwrap().save(&png).unwrap();
    let json = dir.join("tracks.json");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cascades-v3.bin");
    let p = png.to_str().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_cascade-pose"))
        .args(["track", p, p, p, "--model", model, "--json", json.to_str().unwrap(), "--fps", "10"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let set = PoseSet::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(set.images.len(), 3);
    let ids: Vec<Vec<u64>> = set
        .images
        .iter()
        .map(|i| {
            let mut ids: Vec<u64> = i.people.iter().map(|p| p.extra["id"].as_u64().unwrap()).collect();
            ids.sort_unstable();
            ids
        })
        .collect();
    assert_eq!(ids, vec![vec![1, 2]; 3]);
    assert!(set.images.iter().all(|i| i.extra.contains_key("ms")));
    // A calibration that is missing, or has no head plane: clear errors, not a silent fallback.
    let no_heads = dir.join("ground-only.json");
    std::fs::write(
        &no_heads,
        r#"{"version": 1, "image": {"width": 320, "height": 240}, "ground": [
            {"world": [0, 0], "image": [10, 230]}, {"world": [4, 0], "image": [300, 230]},
            {"world": [4, 6], "image": [250, 120]}, {"world": [0, 6], "image": [60, 120]}]}"#,
    )
    .unwrap();
    for (calibration, says) in [("missing.json", "missing.json"), (no_heads.to_str().unwrap(), "head")] {
        let out = Command::new(env!("CARGO_BIN_EXE_cascade-pose"))
            .args(["track", p, "--model", model, "--json", json.to_str().unwrap(), "--calibration", calibration])
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains(says), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `track --calibration` on a rendered walk seen 35° down: the particle filter starts from the
/// detections and follows the walker with one id, near the true ground positions.
#[test]
fn track_with_a_calibration_follows_a_rendered_walker_on_the_ground() {
    use cascade_pose::train::body::{walking_pose, BodyParams};
    use cascade_pose::train::walk_scenes::{render_walk, standard_paths, SceneOptions};
    let dir = std::env::temp_dir().join(format!("cascade-track-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cycle: Vec<_> = (0..50).map(|k| walking_pose(k as f32 / 50.0, 1.75)).collect();
    // Bigger than the default scene so that the walker is over the detector's 96 px.
    let o = SceneOptions { width: 512, height: 384, focal_px: 680.0, frames: 12, ..SceneOptions::default() };
    let scene = render_walk(&cycle, &BodyParams::average(), &standard_paths()[0], &o, 3).unwrap();
    let mut files = Vec::new();
    for (k, f) in scene.frames.iter().enumerate() {
        let path = dir.join(format!("frame{k:02}.png"));
        image::GrayImage::from_raw(f.width() as u32, f.height() as u32, f.data().to_vec())
            .unwrap()
            .save(&path)
            .unwrap();
        files.push(path.to_str().unwrap().to_string());
    }
    let cal = dir.join("calibration.json");
    std::fs::write(&cal, serde_json::to_string(&scene.calibration).unwrap()).unwrap();
    let json = dir.join("tracks.json");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cascades-v3.bin");
    let mut args: Vec<String> = vec!["track".into()];
    args.extend(files);
    for a in ["--model", model, "--json", json.to_str().unwrap(), "--calibration", cal.to_str().unwrap()] {
        args.push(a.into());
    }
    let out = Command::new(env!("CARGO_BIN_EXE_cascade-pose")).args(&args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let set = PoseSet::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(set.images.len(), 12);
    let mut tracked = 0;
    for (image, truth) in set.images.iter().zip(&scene.truth) {
        for p in &image.people {
            assert_eq!(p.extra["id"].as_u64(), Some(1), "one walker, one id");
            let g = &p.extra["ground_m"];
            let (x, y) = (g[0].as_f64().unwrap() as f32, g[1].as_f64().unwrap() as f32);
            let err = (x - truth.ground[0]).hypot(y - truth.ground[1]);
            assert!(err < 0.5, "{}: {err:.2} m from the walker", image.file);
            tracked += 1;
        }
    }
    assert!(tracked >= 8, "the walker is tracked in {tracked} of 12 frames");
    let _ = std::fs::remove_dir_all(&dir);
}
