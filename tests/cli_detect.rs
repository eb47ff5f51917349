//! The `detect` verb end to end: an image file in, pose-set JSON and a drawing out, and clear
//! errors for bad input. Needs the image decoders (`--features train`).
#![cfg(all(feature = "train", not(target_arch = "wasm32")))]

use cascade_pose::poseset::PoseSet;
use std::process::Command;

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
