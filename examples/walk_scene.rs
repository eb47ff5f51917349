//! Writes a rendered walk seen by a camera 35° down (`train::walk_scenes`, the first standard
//! path, a synthetic gait and the average body): `frameNNN.pgm`, the scene's `calibration.json`,
//! `start.json` (the first frame's ground point and viewpoint, to start a track) and `truth.json`
//! (ground, θ, µ per frame). Input for `scripts/bench-tracker.mjs`.
//!
//! ```text
//! cargo run --release --features train --example walk_scene -- OUT_DIR [FRAMES]
//! ```

use cascade_pose::train::body::{walking_pose, BodyParams};
use cascade_pose::train::walk_scenes::{render_walk, standard_paths, SceneOptions};
use std::io::Write;

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().ok_or("usage: walk_scene OUT_DIR [FRAMES]")?);
    let frames: usize = args.next().map_or(Ok(100), |v| v.parse().map_err(|_| format!("FRAMES: `{v}`")))?;
    std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
    let cycle: Vec<_> = (0..50).map(|k| walking_pose(k as f32 / 50.0, 1.75)).collect();
    let o = SceneOptions { frames, ..SceneOptions::default() };
    let scene = render_walk(&cycle, &BodyParams::average(), &standard_paths()[0], &o, 7).map_err(|e| e.to_string())?;
    for (k, f) in scene.frames.iter().enumerate() {
        let mut file = std::fs::File::create(out.join(format!("frame{k:03}.pgm"))).map_err(|e| e.to_string())?;
        write!(file, "P5\n{} {}\n255\n", f.width(), f.height()).map_err(|e| e.to_string())?;
        file.write_all(f.data()).map_err(|e| e.to_string())?;
    }
    let json = |v: serde_json::Value| serde_json::to_string_pretty(&v).unwrap_or_default();
    let calibration = serde_json::to_string_pretty(&scene.calibration).map_err(|e| e.to_string())?;
    std::fs::write(out.join("calibration.json"), calibration).map_err(|e| e.to_string())?;
    let t0 = scene.truth[0];
    std::fs::write(out.join("start.json"), json(serde_json::json!({"ground": t0.ground, "theta": t0.theta})))
        .map_err(|e| e.to_string())?;
    let truth: Vec<_> =
        scene.truth.iter().map(|t| serde_json::json!({"ground": t.ground, "theta": t.theta, "mu": t.mu})).collect();
    std::fs::write(out.join("truth.json"), json(serde_json::Value::Array(truth))).map_err(|e| e.to_string())?;
    println!("wrote {} frames, calibration.json, start.json and truth.json to {}", frames, out.display());
    Ok(())
}
