//! The detector models, `models/cascades-v3.bin` (shipped) and `cascades-v2.bin`, on the committed
//! golden frame (two rendered walkers, `examples/golden_frames.rs`): each walker is found where it
//! is with a plausible pose, blank and noise frames give nobody, and the detections equal
//! `tests/golden/cascades-vN.detections`, which `tests/web.rs` checks again in the browser (so
//! native and wasm builds find the same people).
//!
//! Set `CASCADE_POSE_BLESS=1` to rewrite the golden detections (only ever for a new model file).
#![cfg(not(target_arch = "wasm32"))]

#[path = "support/frames.rs"]
mod frames;

use cascade_pose::detect::{iou, DetectOptions, Detector};
use cascade_pose::image::GrayImage;
use cascade_pose::model::cascades::from_bytes;
use cascade_pose::poseset::PoseSet;

fn detector(blob: &[u8], options: &DetectOptions) -> Detector {
    Detector::new(from_bytes(blob).unwrap(), options).unwrap()
}

fn people_frame() -> GrayImage {
    let (w, h, px) = frames::pgm(frames::PEOPLE_PGM);
    GrayImage::from_vec(w, h, px.to_vec()).unwrap()
}

#[test]
fn the_detectors_read_a_4px_grid_and_fit_the_budget() {
    for (name, blob, _) in frames::MODELS {
        assert!(blob.len() <= 2 * 1024 * 1024, "{name}: {} bytes is over the 2 MB budget", blob.len());
        let m = from_bytes(blob).unwrap();
        assert_eq!((m.hist_grid_px(), m.classes().len(), m.grid()), (4, 64, (8, 8)), "{name}");
        assert_eq!(cascade_pose::model::cascades::to_bytes(&m).unwrap(), blob, "{name}");
    }
    // v3 is v2's cascades with a verifier.
    let (v3, v2) = (from_bytes(frames::MODELS[0].1).unwrap(), from_bytes(frames::MODELS[1].1).unwrap());
    assert!(v3.verifier().is_some() && v2.verifier().is_none());
    assert_eq!(v3.without_verifier(), v2);
}

#[test]
fn each_rendered_walker_is_found_where_it_is() {
    let truth = PoseSet::from_json(include_str!("golden/people.truth.json")).unwrap();
    let frame = people_frame();
    for ((name, blob, _), (run, options)) in
        frames::MODELS.into_iter().flat_map(|m| frames::golden_options().map(move |o| (m, o)))
    {
        let run = format!("{name} {run}");
        let mut d = detector(blob, &options);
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
        for (model, blob, _) in frames::MODELS {
            for (run, options) in frames::golden_options() {
                let mut found = Vec::new();
                detector(blob, &options).detect(&frame, &mut found).unwrap();
                assert!(found.is_empty(), "{model} {run} on the {name} frame: {found:#?}");
            }
        }
    }
}

#[test]
fn the_detections_are_the_golden_ones() {
    let frame = people_frame();
    for (name, blob, golden) in frames::MODELS {
        let mut text = String::new();
        for (run, options) in frames::golden_options() {
            let mut found = Vec::new();
            detector(blob, &options).detect(&frame, &mut found).unwrap();
            text += &frames::describe(run, &found);
        }
        let file = format!("{}/tests/golden/{name}.detections", env!("CARGO_MANIFEST_DIR"));
        if std::env::var_os("CASCADE_POSE_BLESS").is_some() {
            std::fs::write(&file, &text).unwrap();
            continue;
        }
        assert_eq!(text, golden, "detections differ from {file}");
    }
}
