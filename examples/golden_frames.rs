//! Writes the detector's golden frames: `tests/golden/people.pgm`, a 320x240 gray frame with two
//! rendered walkers (our own renderer, so the project may commit it) on a procedural background, and
//! `tests/golden/people.truth.json`, their body boxes (head top to ground, half as wide) and joints.
//!
//! ```text
//! cargo run --release --features train --example golden_frames [-- --out tests/golden]
//! ```
//!
//! The frame is committed and read by the native and browser golden tests; rerunning this writes
//! the same bytes.

use std::error::Error;
use std::path::PathBuf;

use cascade_pose::image::GrayImage;
use cascade_pose::poseset::{Person, PoseImage, PoseSet};
use cascade_pose::train::body::{walking_pose, Body, BodyParams};
use cascade_pose::train::composite::composite;
use cascade_pose::train::render::{framed_camera, Framing, Lens, Light, RenderOptions, Renderer};
use cascade_pose::train::rng::Rng;
use serde_json::Map;

const W: usize = 320;
const H: usize = 240;

/// (gait phase, viewpoint in degrees, head-top y, ground y, centre x, seed of the body).
const PEOPLE: [(f32, f32, f32, f32, f32, u64); 2] =
    [(0.2, 90.0, 50.0, 178.0, 88.0, 3), (0.65, 270.0, 96.0, 204.0, 232.0, 8)];

fn main() -> Result<(), Box<dyn Error>> {
    let mut out = PathBuf::from("tests/golden");
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = PathBuf::from(it.next().ok_or("--out needs a folder")?),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    // A soft diagonal ramp with a faint deterministic texture (integer arithmetic only).
    let mut rgb: Vec<u8> = (0..W * H)
        .flat_map(|i| {
            let (x, y) = (i % W, i / W);
            let v = (110 + x / 8 + y / 6 + (i * 7919 % 13)) as u8;
            [v, v, v.saturating_sub(6)]
        })
        .collect();
    let mut renderer = Renderer::new(RenderOptions { width: W, height: H, supersample: 3 })?;
    let mut truth = PoseSet::new();
    let mut people = Vec::new();
    for &(phase, view_deg, top_y, bottom_y, centre_x, seed) in &PEOPLE {
        let pose = walking_pose(phase, 1.75);
        let body = Body::new(&pose, &BodyParams::sample(&mut Rng::new(seed)))?;
        let framing = Framing { top_y, bottom_y, centre_x };
        let camera = framed_camera(&pose, view_deg.to_radians(), 0.0, 10.0, Lens::Perspective, &framing)?;
        let r = renderer.render(&body, &camera, &Light::standard());
        rgb = composite(&r.rgba, &rgb, W, H)?;
        let half = (bottom_y - top_y) / 4.0;
        let mut extra = Map::new();
        extra.insert("theta_deg".into(), view_deg.into());
        extra.insert("mu".into(), phase.into());
        people.push(Person {
            bbox: Some([centre_x - half, top_y, centre_x + half, bottom_y]),
            score: None,
            joints: r.joints.iter().zip(&r.visibility).map(|(j, &v)| [j[0], j[1], f32::from(v)]).collect(),
            extra,
        });
    }
    let gray: Vec<u8> = rgb
        .chunks_exact(3)
        .map(|p| ((77 * u32::from(p[0]) + 150 * u32::from(p[1]) + 29 * u32::from(p[2]) + 128) >> 8) as u8)
        .collect();
    GrayImage::from_vec(W, H, gray.clone())?;
    std::fs::create_dir_all(&out)?;
    let mut pgm = format!("P5\n{W} {H}\n255\n").into_bytes();
    pgm.extend_from_slice(&gray);
    std::fs::write(out.join("people.pgm"), pgm)?;
    truth.images.push(PoseImage {
        file: "people.pgm".into(),
        width: W as u32,
        height: H as u32,
        people,
        extra: Map::new(),
    });
    std::fs::write(out.join("people.truth.json"), truth.to_json())?;
    image::GrayImage::from_raw(W as u32, H as u32, gray).ok_or("size")?.save("target/golden-people.png")?;
    println!("wrote {}/people.pgm and people.truth.json (and target/golden-people.png to look at)", out.display());
    Ok(())
}
