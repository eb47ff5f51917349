//! The shipped detector model, `models/cascades-v2.bin`, on the committed golden frame (two rendered
//! walkers, `examples/golden_frames.rs`): each walker is found where it is with a plausible pose,
//! blank and noise frames give nobody, and the detections equal `tests/golden/cascades-v2.detections`,
//! which `tests/web.rs` checks again in the browser (so native and wasm builds find the same people).
//!
//! Set `CASCADE_POSE_BLESS=1` to rewrite the golden detections (only ever for a new model file).
#![cfg(not(target_arch = "wasm32"))]

#[path = "support/frames.rs"]
mod frames;

use cascade_pose::detect::{iou, DetectOptions, Detector};
use cascade_pose::image::GrayImage;
use cascade_pose::model::cascades::from_bytes;
use cascade_pose::poseset::PoseSet;

const BLOB: &[u8] = include_bytes!("../models/cascades-v2.bin");

fn detector(options: &DetectOptions) -> Detector {
    Detector::new(from_bytes(BLOB).unwrap(), options).unwrap()
}

fn people_frame() -> GrayImage {
    let (w, h, px) = frames::pgm(frames::PEOPLE_PGM);
    GrayImage::from_vec(w, h, px.to_vec()).unwrap()
}

#[test]
fn the_shipped_detector_reads_a_4px_grid_and_fits_the_budget() {
    assert!(BLOB.len() <= 2 * 1024 * 1024, "{} bytes is over the 2 MB budget", BLOB.len());
    let m = from_bytes(BLOB).unwrap();
    assert_eq!((m.hist_grid_px(), m.classes().len(), m.grid()), (4, 64, (8, 8)));
    assert_eq!(cascade_pose::model::cascades::to_bytes(&m).unwrap(), BLOB);
}

#[test]
fn each_rendered_walker_is_found_where_it_is() {
    let truth = PoseSet::from_json(include_str!("golden/people.truth.json")).unwrap();
    let frame = people_frame();
    for (run, options) in frames::golden_options() {
        let mut d = detector(&options);
        let mut found = Vec::new();
        d.detect(&frame, &mut found).unwrap();
        for person in &truth.images[0].people {
            let b = person.bbox.unwrap();
            let best = found.iter().max_by(|p, q| iou(&p.bbox, &b).total_cmp(&iou(&q.bbox, &b))).unwrap();
            assert!(iou(&best.bbox, &b) >= 0.5, "{run}: {b:?} not found: {found:#?}");
            // The joints, as a fraction of the person's height.
            let height = b[3] - b[1];
            let error: f32 = best
                .joints
                .iter()
                .zip(&person.joints)
                .map(|(p, t)| ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2)).sqrt())
                .sum::<f32>()
                / 13.0;
            assert!(error < 0.15 * height, "{run}: mean joint error {error} px for a {height} px person");
        }
        assert!(found.len() <= truth.images[0].people.len() + 1, "{run}: {found:#?}");
    }
}

#[test]
fn blank_and_noise_frames_give_nobody() {
    let (w, h) = (320, 240);
    let mut s = 0x9E37_79B9u32;
    let noise: Vec<u8> = (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 24) as u8
        })
        .collect();
    for (name, px) in [("blank", vec![128u8; w * h]), ("noise", noise)] {
        let frame = GrayImage::from_vec(w, h, px).unwrap();
        for (run, options) in frames::golden_options() {
            let mut found = Vec::new();
            detector(&options).detect(&frame, &mut found).unwrap();
            assert!(found.is_empty(), "{run} on the {name} frame: {found:#?}");
        }
    }
}

#[test]
fn the_detections_are_the_golden_ones() {
    let frame = people_frame();
    let mut text = String::new();
    for (run, options) in frames::golden_options() {
        let mut found = Vec::new();
        detector(&options).detect(&frame, &mut found).unwrap();
        text += &frames::describe(run, &found);
    }
    if std::env::var_os("CASCADE_POSE_BLESS").is_some() {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/cascades-v2.detections"), &text).unwrap();
        return;
    }
    assert_eq!(text, frames::GOLDEN, "detections differ from tests/golden/cascades-v2.detections");
}
