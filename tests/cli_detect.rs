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
    // The calibrated tracker is not there yet: a clear error, not a silent fallback.
    let out = Command::new(env!("CARGO_BIN_EXE_cascade-pose"))
        .args(["track", p, "--model", model, "--json", json.to_str().unwrap(), "--calibration", "c.json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not built yet"));
    let _ = std::fs::remove_dir_all(&dir);
}
