//! Renders a short clip of walkers, for the demo's sample clip and the e2e tests' fake webcam when
//! the vtest clip (`../shared/data/video/vtest.webm`) is absent: three of our rendered people
//! (so the project may ship it) walking across a procedural background, their gait phase advancing
//! with their steps. Writes `frame-0001.ppm` ... (binary PPM, RGB) into the output folder, which
//! `scripts/make-sample.sh` and `scripts/make-clip.sh` encode with ffmpeg.
//!
//! ```text
//! cargo run --features train --example walkers_clip -- --out DIR [--frames 40]
//! ```
//!
//! 640x480 at 10 frames per second; the same bytes every run.

use std::error::Error;
use std::path::PathBuf;

use cascade_pose::train::body::{walking_pose, Body, BodyParams};
use cascade_pose::train::composite::composite;
use cascade_pose::train::render::{framed_camera, Framing, Lens, Light, RenderOptions, Renderer};
use cascade_pose::train::rng::Rng;

const W: usize = 640;
const H: usize = 480;
const FPS: f32 = 10.0;
/// Gait cycles per second (people walk at about one stride a second).
const CYCLES_PER_S: f32 = 0.9;
/// Horizontal speed in body heights per second (1.3 m/s for a 1.75 m person).
const HEIGHTS_PER_S: f32 = 0.75;

/// (viewpoint in degrees, head-top y, ground y, starting centre x, starting phase, seed). A person
/// seen at θ = 90° shows the left side and walks towards image-left, at 270° towards image-right.
const WALKERS: [(f32, f32, f32, f32, f32, u64); 3] =
    [(90.0, 150.0, 330.0, 520.0, 0.1, 3), (270.0, 210.0, 410.0, 60.0, 0.6, 8), (90.0, 120.0, 250.0, 300.0, 0.35, 5)];

fn main() -> Result<(), Box<dyn Error>> {
    let (mut out, mut frames) = (None, 40usize);
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a folder")?)),
            "--frames" => frames = it.next().ok_or("--frames needs a number")?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let out = out.ok_or("usage: walkers_clip --out DIR [--frames N]")?;
    std::fs::create_dir_all(&out)?;
    // A soft ramp with a faint deterministic texture and a horizon (integer arithmetic only).
    let background: Vec<u8> = (0..W * H)
        .flat_map(|i| {
            let (x, y) = (i % W, i / W);
            let v = if y < 140 { 150 + y / 8 } else { 95 + x / 16 + (y - 140) / 5 } + i * 7919 % 11;
            let v = v.min(255) as u8;
            [v, v, v.saturating_sub(8)]
        })
        .collect();
    let mut renderer = Renderer::new(RenderOptions { width: W, height: H, supersample: 2 })?;
    let bodies: Vec<BodyParams> = WALKERS.iter().map(|w| BodyParams::sample(&mut Rng::new(w.5))).collect();
    for f in 0..frames {
        let t = f as f32 / FPS;
        let mut rgb = background.clone();
        for (w, params) in WALKERS.iter().zip(&bodies) {
            let &(view_deg, top_y, bottom_y, x0, phase0, _) = w;
            let direction = if view_deg < 180.0 { -1.0 } else { 1.0 };
            let height = bottom_y - top_y;
            let centre_x = x0 + direction * HEIGHTS_PER_S * height * t;
            let pose = walking_pose((phase0 + CYCLES_PER_S * t).fract(), 1.75);
            let body = Body::new(&pose, params)?;
            let framing = Framing { top_y, bottom_y, centre_x };
            let camera = framed_camera(&pose, view_deg.to_radians(), 0.0, 10.0, Lens::Perspective, &framing)?;
            let r = renderer.render(&body, &camera, &Light::standard());
            rgb = composite(&r.rgba, &rgb, W, H)?;
        }
        let mut ppm = format!("P6\n{W} {H}\n255\n").into_bytes();
        ppm.extend_from_slice(&rgb);
        std::fs::write(out.join(format!("frame-{:04}.ppm", f + 1)), ppm)?;
    }
    println!("wrote {frames} frames of {W}x{H} to {}", out.display());
    Ok(())
}
