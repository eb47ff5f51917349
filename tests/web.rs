//! Browser tests: the wasm build in headless Chromium, through the same wrappers JS calls. Run by
//! `cargo test --target wasm32-unknown-unknown` with wasm-bindgen's runner (see scripts/env.sh).
#![cfg(target_arch = "wasm32")]

use cascade_pose::gradient::{Binning, BinningOptions};
use cascade_pose::hog::{BlockShape, IntegralHistogram};
use cascade_pose::image::{GrayImage, RgbaView};
use cascade_pose::wasm::FrameProcessor;
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_browser);

fn options(json: &str) -> JsValue {
    js_sys::JSON::parse(json).unwrap()
}

fn detector_options(json: &str) -> cascade_pose::wasm::JsDetectorOptions {
    options(json).unchecked_into()
}

/// A frame with a bright square on a dark background whose position depends on `shift`.
fn frame(w: usize, h: usize, shift: usize) -> Vec<u8> {
    let mut out = vec![0u8; w * h * 4];
    for y in 0..h {
        for x in 0..w {
            let inside = (x + w - shift) % w > w / 4 && (x + w - shift) % w < w / 2 && y > h / 4 && y < h / 2;
            let v = if inside { 220 } else { 20 + ((x * 7 + y * 3) % 16) as u8 };
            out[(y * w + x) * 4..][..4].copy_from_slice(&[v, v, v, 255]);
        }
    }
    out
}

#[wasm_bindgen_test]
fn bad_options_throw_with_the_offending_value() {
    for bad in [r#"{"cellSizePx": 3}"#, r#"{"bins": 1}"#, r#"{"bins": 2.5}"#, r#"{"colour": true}"#] {
        assert!(FrameProcessor::new(options(bad)).is_err(), "{bad} accepted");
    }
    assert!(FrameProcessor::new(JsValue::UNDEFINED).is_ok());
}

#[wasm_bindgen_test]
fn bad_frames_throw_and_leave_the_processor_unchanged() {
    let mut p = FrameProcessor::new(JsValue::UNDEFINED).unwrap();
    assert!(p.process().is_err(), "process() before any frame size");
    assert!(p.set_frame_size(0.0, 10.0).is_err());
    assert!(p.set_frame_size(1e12, 10.0).is_err());
    assert!(p.set_frame_size(-1.0, 10.0).is_err());
    assert!(p.set_frame_size(f64::NAN, 10.0).is_err());
    p.set_frame_size(64.0, 48.0).unwrap();
    assert!(p.process_rgba(&[0; 64 * 48 * 4 - 1], 64.0, 48.0).is_err(), "short buffer");
    assert!(p.process_rgba(&[0; 16], 0.0, 4.0).is_err(), "zero width");
    assert_eq!((p.width(), p.height(), p.input_len()), (64, 48, 64 * 48 * 4));
}

#[wasm_bindgen_test]
fn frames_give_glyphs_and_different_frames_differ() {
    let mut p = FrameProcessor::new(options(r#"{"cellSizePx": 8, "bins": 9}"#)).unwrap();
    let (w, h) = (96, 64);
    p.process_rgba(&frame(w, h, 0), w as f64, h as f64).unwrap();
    assert_eq!((p.grid_width(), p.grid_height(), p.bins()), (12, 8, 9));
    let len = p.glyphs_len();
    assert_eq!(len, 12 * 8 * 9);
    // Read the glyphs the way JS does: a Float32Array view of wasm memory at glyphsPtr.
    let memory: js_sys::WebAssembly::Memory = wasm_bindgen::memory().into();
    let read = |ptr: usize| {
        js_sys::Float32Array::new_with_byte_offset_and_length(&memory.buffer(), ptr as u32, len as u32).to_vec()
    };
    let first = read(p.glyphs_ptr());
    assert!(first.iter().all(|v| (0.0..=1.0).contains(v)));
    assert_eq!(first.iter().cloned().fold(0.0f32, f32::max), 1.0);
    p.process_rgba(&frame(w, h, 17), w as f64, h as f64).unwrap();
    let second = read(p.glyphs_ptr());
    assert_ne!(first, second);
    assert!(js_sys::Reflect::get(&p.stage_ms().unwrap(), &"total".into()).unwrap().as_f64().unwrap() >= 0.0);
}

#[wasm_bindgen_test]
fn the_core_computes_the_same_descriptor_in_the_browser_as_by_direct_summation() {
    let (w, h) = (48, 72);
    let rgba = frame(w, h, 5);
    let mut gray = GrayImage::default();
    gray.set_from_rgba(&RgbaView::new(&rgba, w, h).unwrap());
    let binning = Binning::from_options(&BinningOptions::default()).unwrap();
    let mut ih = IntegralHistogram::new(binning);
    ih.compute(&gray);
    // The whole-image histogram equals the sum of its four quadrants.
    let mut all = [0.0f32; 9];
    ih.rect(0, 0, w, h, &mut all).unwrap_or(());
    let mut sum = [0.0f32; 9];
    for (x0, y0) in [(0, 0), (24, 0), (0, 36), (24, 36)] {
        let mut q = [0.0f32; 9];
        ih.rect(x0, y0, x0 + 24, y0 + 36, &mut q).unwrap();
        sum.iter_mut().zip(q).for_each(|(s, v)| *s += v);
    }
    for (a, s) in all.iter().zip(sum) {
        assert!((a - s).abs() <= 1e-3 * a.max(1.0), "{a} vs {s}");
    }
    for shape in BlockShape::thesis_space() {
        let mut d = vec![0.0; shape.descriptor_len(9)];
        ih.block(8, 4, &shape, &mut d).unwrap();
        let n: f32 = d.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-3, "{shape:?}: |d| = {n}");
    }
}

#[path = "support/scene.rs"]
mod scene;

/// The shipped cascades give, in the browser, the same votes as natively (tests/model_cascades.rs
/// checks the same golden file), and the model loads from bytes as a web page would fetch them.
#[wasm_bindgen_test]
fn the_shipped_cascades_vote_in_the_browser_as_natively() {
    use cascade_pose::cascade::Scratch;
    let m = cascade_pose::model::cascades::from_bytes(include_bytes!("../models/cascades-v1.bin")).unwrap();
    let (w, h) = scene::SCENE;
    let img = GrayImage::from_vec(w, h, scene::scene()).unwrap();
    let mut hist = m.histogram();
    hist.compute(&img);
    let mut scratch = Scratch::default();
    let mut lines = Vec::new();
    for &(x, y) in &scene::WINDOWS {
        let votes = m.classify(&hist, x, y, 300, &mut scratch).unwrap();
        lines.push(votes.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" "));
    }
    assert_eq!(lines.join("\n") + "\n", include_str!("golden/cascades-v1.votes"));
}

/// The JS detector: built from model bytes, fed through its own buffer, returning poses shaped like
/// TF.js pose-detection's; bad models and options throw with a message.
#[wasm_bindgen_test]
fn the_pose_detector_returns_named_keypoints_and_rejects_bad_input() {
    use cascade_pose::wasm::PoseDetector;
    let blob = include_bytes!("../models/cascades-v1.bin");
    let mut d =
        PoseDetector::new(blob, Some(detector_options(r#"{"cascades": 20, "filterCascades": 5, "stridePx": 16}"#)))
            .unwrap();
    let (w, h) = (200usize, 240usize);
    let poses = d.detect_rgba(&frame(w, h, 10), w as f64, h as f64).unwrap();
    let poses: js_sys::Array = poses.dyn_into().unwrap();
    assert!(d.windows() > 0 && d.last_ms() >= 0.0);
    let stages = d.stage_ms().unwrap();
    for stage in ["gray", "pyramid", "histograms", "cascades", "peaks"] {
        let ms = js_sys::Reflect::get(&stages, &stage.into()).unwrap().as_f64().unwrap();
        assert!(ms >= 0.0 && ms <= d.last_ms() + 1e-9, "{stage}: {ms}");
    }
    assert!(PoseDetector::new(blob, Some(detector_options(r#"{"borderPx": 16}"#))).is_ok());
    assert!(PoseDetector::new(blob, Some(detector_options(r#"{"borderPx": -1}"#))).is_err());
    for p in poses.iter() {
        let keypoints: js_sys::Array = js_sys::Reflect::get(&p, &"keypoints".into()).unwrap().dyn_into().unwrap();
        assert_eq!(keypoints.length(), 13);
        let name = js_sys::Reflect::get(&keypoints.get(0), &"name".into()).unwrap();
        assert_eq!(name.as_string().as_deref(), Some("head"));
        let k3: js_sys::Array = js_sys::Reflect::get(&p, &"keypoints3D".into()).unwrap().dyn_into().unwrap();
        assert_eq!(k3.length(), 13);
        assert!(js_sys::Reflect::get(&p, &"box".into()).unwrap().is_object());
    }
    assert_eq!(PoseDetector::skeleton_edges().len() % 2, 0);
    assert_eq!(PoseDetector::joint_names().len(), 13);
    // A corrupt model, an unknown option and a bad value throw.
    let mut bad = blob.to_vec();
    bad[40] ^= 1;
    assert!(PoseDetector::new(&bad, None).is_err());
    assert!(PoseDetector::new(blob, Some(detector_options(r#"{"stride": 8}"#))).is_err());
    assert!(PoseDetector::new(blob, Some(detector_options(r#"{"cascades": 0}"#))).is_err());
    assert!(d.detect_rgba(&[0; 10], 2.0, 2.0).is_err());
}

#[path = "support/frames.rs"]
mod frames;

/// The golden frame as a page passes an `ImageData`: `{data: Uint8ClampedArray, width, height}`,
/// with its width and height.
fn golden_frame_object() -> (js_sys::Object, usize, usize) {
    use js_sys::{Object, Reflect, Uint8ClampedArray};
    let (w, h, px) = frames::pgm(frames::PEOPLE_PGM);
    let rgba: Vec<u8> = px.iter().flat_map(|&v| [v, v, v, 255]).collect();
    let frame = Object::new();
    Reflect::set(&frame, &"data".into(), &Uint8ClampedArray::from(&rgba[..])).unwrap();
    Reflect::set(&frame, &"width".into(), &(w as u32).into()).unwrap();
    Reflect::set(&frame, &"height".into(), &(h as u32).into()).unwrap();
    (frame, w, h)
}

/// The detectors find, in the browser, the same people as natively: the detections on the golden
/// frame equal the files `tests/detect_golden.rs` checks (stored and on-line cascades; v3 with its
/// window verifier, v2 without).
#[wasm_bindgen_test]
fn the_detectors_find_the_golden_people_in_the_browser() {
    use cascade_pose::detect::Detector;
    let (w, h, px) = frames::pgm(frames::PEOPLE_PGM);
    let frame = GrayImage::from_vec(w, h, px.to_vec()).unwrap();
    for (name, blob, golden) in frames::MODELS {
        let mut text = String::new();
        for (run, options) in frames::golden_options() {
            let model = cascade_pose::model::cascades::from_bytes(blob).unwrap();
            let mut found = Vec::new();
            Detector::new(model, &options).unwrap().detect(&frame, &mut found).unwrap();
            text += &frames::describe(run, &found);
        }
        assert_eq!(text, golden, "{name}");
    }
}

/// `PoseDetector.fromBytes` and `detect(frame)` on a frame object, as a page passes an `ImageData`:
/// the golden walkers are found, each with class scores that sum to 1 over the model's classes, the
/// saliency map has them, `reset()` forgets the frame, and bad frames throw and change nothing.
#[wasm_bindgen_test]
fn the_pose_detector_reads_frame_objects_and_reports_class_scores_and_saliency() {
    use cascade_pose::wasm::PoseDetector;
    use js_sys::{Array, Float32Array, Object, Reflect, Uint8ClampedArray};
    let get = |o: &JsValue, k: &str| Reflect::get(o, &k.into()).unwrap();
    let (frame, w, h) = golden_frame_object();
    let mut d = PoseDetector::from_bytes(include_bytes!("../models/cascades-v3.bin"), None).unwrap();
    assert_eq!(get(&d.saliency().unwrap(), "width").as_f64(), Some(0.0), "no frame yet");
    let poses: Array = d.detect(Some(frame.clone().unchecked_into())).unwrap().dyn_into().unwrap();
    assert_eq!(poses.length(), 2, "the golden frame has two walkers");
    let classes = d.classes().unwrap();
    assert_eq!((get(&classes, "views").as_f64(), get(&classes, "phases").as_f64()), (Some(8.0), Some(8.0)));
    assert_eq!(Array::from(&get(&classes, "classes")).length(), 64);
    for p in poses.iter() {
        let scores: Float32Array = get(&p, "classScores").dyn_into().unwrap();
        assert_eq!(scores.length(), 64);
        let scores = scores.to_vec();
        assert!((scores.iter().sum::<f32>() - 1.0).abs() < 1e-4, "{scores:?}");
        let class = get(&p, "class").as_f64().unwrap() as usize;
        assert!(scores[class] > 0.0);
    }
    let map = d.saliency().unwrap();
    let (mw, mh) = (get(&map, "width").as_f64().unwrap(), get(&map, "height").as_f64().unwrap());
    assert_eq!((mw, mh, get(&map, "cellPx").as_f64().unwrap()), (40.0, 30.0, 8.0));
    let values: Float32Array = get(&map, "values").dyn_into().unwrap();
    assert_eq!(values.length() as f64, mw * mh);
    let best = get(&poses.get(0), "score").as_f64().unwrap() as f32;
    // The map is the scan's; refinement may move a person to a stronger window next to it.
    let peak = values.to_vec().iter().copied().fold(0.0, f32::max);
    assert!((0.2..=best).contains(&peak), "map peak {peak}, best person {best}");
    // The zero-copy path and the frame object see the same frame.
    let again: Array = d.detect(None).unwrap().dyn_into().unwrap();
    assert_eq!(again.length(), 2);
    // Bad frames throw, and the next good call still works.
    let short = Object::new();
    Reflect::set(&short, &"data".into(), &Uint8ClampedArray::new_with_length(10)).unwrap();
    Reflect::set(&short, &"width".into(), &(w as u32).into()).unwrap();
    Reflect::set(&short, &"height".into(), &(h as u32).into()).unwrap();
    let mut err = |v: JsValue| match d.detect(Some(v.unchecked_into())) {
        Ok(_) => String::from("no error"),
        Err(e) => get(&JsValue::from(e), "message").as_string().unwrap_or_default(),
    };
    assert!(err(short.into()).contains("needs 307200"));
    assert!(err(JsValue::from(3)).contains("ImageData"));
    assert!(err(Object::new().into()).contains("frame.width"));
    assert_eq!(d.input_len(), w * h * 4, "a rejected frame changes nothing");
    d.reset();
    assert_eq!(get(&d.saliency().unwrap(), "width").as_f64(), Some(0.0));
    let poses: Array = d.detect(Some(frame.unchecked_into())).unwrap().dyn_into().unwrap();
    assert_eq!(poses.length(), 2);
}

/// `PoseTracker`: the golden walkers keep ids 1 and 2 over frames; bad timestamps throw and
/// change no track; `reset()` forgets them and ids keep counting.
#[wasm_bindgen_test]
fn the_pose_tracker_keeps_the_golden_walkers_ids_over_frames() {
    use cascade_pose::wasm::PoseTracker;
    use js_sys::{Array, Reflect};
    let get = |o: &JsValue, k: &str| Reflect::get(o, &k.into()).unwrap();
    let (frame, _, _) = golden_frame_object();
    let mut t = PoseTracker::from_bytes(include_bytes!("../models/cascades-v3.bin"), None).unwrap();
    let ids = |tracks: &Array| {
        let mut ids: Vec<u32> = tracks.iter().map(|p| get(&p, "id").as_f64().unwrap() as u32).collect();
        ids.sort_unstable();
        ids
    };
    for (k, ms) in [0.0, 40.0, 80.0].into_iter().enumerate() {
        let tracks: Array = t.update(frame.clone().unchecked_into(), ms).unwrap().dyn_into().unwrap();
        assert_eq!(ids(&tracks), [1, 2], "frame {k}");
        let first = tracks.get(0);
        assert_eq!(Array::from(&get(&first, "keypoints")).length(), 13);
        assert_eq!(Array::from(&get(&first, "keypoints3D")).length(), 13);
        assert_eq!(get(&first, "age").as_f64(), Some(k as f64 + 1.0));
    }
    assert!(t.update(frame.clone().unchecked_into(), 10.0).is_err(), "time went back");
    assert!(t.update(frame.clone().unchecked_into(), f64::NAN).is_err());
    assert_eq!(t.track_count(), 2);
    t.reset();
    assert_eq!(t.track_count(), 0);
    let tracks: Array = t.update(frame.unchecked_into(), 0.0).unwrap().dyn_into().unwrap();
    assert_eq!(ids(&tracks), [3, 4]);
}

/// `Calibration`: a document of four ground pairs (a 4 x 10 m rectangle seen as a trapezoid whose
/// sides meet at (320, 140)) gives the horizon y = 140 and maps its world points back to their
/// pixels; three pairs throw the core's message.
#[wasm_bindgen_test]
fn the_calibration_binding_validates_documents_through_the_core() {
    use cascade_pose::wasm::Calibration;
    let pairs = [
        ([0.0, 0.0], [80.0, 460.0]),
        ([4.0, 0.0], [560.0, 460.0]),
        ([4.0, 10.0], [440.0, 300.0]),
        ([0.0, 10.0], [200.0, 300.0]),
    ];
    let doc = |n: usize| {
        let ground: Vec<String> =
            pairs[..n].iter().map(|(w, i)| format!(r#"{{"world": {w:?}, "image": {i:?}}}"#)).collect();
        format!(r#"{{"version": 1, "image": {{"width": 640, "height": 480}}, "ground": [{}]}}"#, ground.join(", "))
    };
    let c = Calibration::from_json(&doc(4)).unwrap();
    assert_eq!((c.width(), c.height()), (640, 480));
    let h = c.horizon();
    assert!(h[0].abs() < 1e-9 && (h[1].abs() - 1.0).abs() < 1e-9, "{h:?}");
    assert!((-h[2] / h[1] - 140.0).abs() < 1e-6, "{h:?}");
    for (w, i) in pairs {
        let p = c.ground_to_image(w[0], w[1]).unwrap();
        assert!((p[0] - i[0]).hypot(p[1] - i[1]) < 1e-6, "{w:?}: {p:?} vs {i:?}");
    }
    assert!(c.vertical_vanishing_point().is_none() && !c.has_head_plane());
    assert!(c.head_to_image(1.0, 1.0).is_none());
    assert_eq!(Calibration::from_json(&c.to_json()).unwrap().horizon(), h);
    let message = |text: &str| {
        let e: JsValue = Calibration::from_json(text).err().expect("accepted").into();
        js_sys::Reflect::get(&e, &"message".into()).unwrap().as_string().unwrap()
    };
    assert!(message(&doc(3)).contains("at least 4 pairs of points"), "{}", message(&doc(3)));
    assert!(message("{}").contains("calibration"), "{}", message("{}"));
}

/// `frame(w, h, shift)` as the `{data, width, height}` object JS passes to the trackers.
fn frame_object(w: usize, h: usize, shift: usize) -> cascade_pose::wasm::JsFrame {
    use js_sys::{Object, Reflect, Uint8ClampedArray};
    let f = Object::new();
    Reflect::set(&f, &"data".into(), &Uint8ClampedArray::from(&frame(w, h, shift)[..])).unwrap();
    Reflect::set(&f, &"width".into(), &(w as u32).into()).unwrap();
    Reflect::set(&f, &"height".into(), &(h as u32).into()).unwrap();
    f.unchecked_into()
}

/// The calibration document of the rendered walks' camera (35° down, 10 m, f = 480 px, 384x288):
/// ground points and, with `heads`, head points at 1.7 m.
fn walk_calibration(heads: bool) -> String {
    use cascade_pose::geometry::camera::{Camera, CameraOptions, Projection};
    let c = Camera::looking_at(&CameraOptions {
        azimuth_rad: 0.0,
        elevation_rad: 35f32.to_radians(),
        distance_m: 10.0,
        target: glam::Vec3::ZERO,
        projection: Projection::Perspective { focal_px: 480.0 },
        principal_point: [192.0, 144.0],
    })
    .unwrap();
    let pairs = |z: f32| {
        let mut v = Vec::new();
        for (x, y) in [(-2.0f32, -2.0f32), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0), (0.0, 0.0), (1.0, -1.0)] {
            let p = c.project(glam::Vec3::new(x, y, z));
            v.push(format!(r#"{{"world": [{x}, {y}], "image": [{}, {}]}}"#, p.x, p.y));
        }
        v.join(", ")
    };
    let extra = if heads { format!(r#", "head_height_m": 1.7, "heads": [{}]"#, pairs(1.7)) } else { String::new() };
    format!(r#"{{"version": 1, "image": {{"width": 384, "height": 288}}, "ground": [{}]{extra}}}"#, pairs(0.0))
}

/// The calibrated particle filter runs in the browser: a person started on the ground gets an id,
/// a ground estimate near the start and named joints; bad input throws and changes nothing.
#[wasm_bindgen_test]
fn the_calibrated_tracker_runs_in_the_browser_and_rejects_bad_input() {
    use cascade_pose::wasm::CalibratedTracker;
    let torus = include_bytes!("../models/torus-v1.bin");
    let opts: js_sys::Object = options(r#"{"particles": 200, "seed": 3}"#).unchecked_into();
    let mut t = CalibratedTracker::from_bytes(torus, &walk_calibration(true), Some(opts)).unwrap();
    let id = t.add_person(0.0, 0.0, 1.5, 0.8, 0.2).unwrap();
    assert_eq!(id, 1);
    let object = |shift: usize| frame_object(384, 288, shift);
    let mut people = JsValue::UNDEFINED;
    for k in 0..4 {
        people = t.update(object(2 * k), 40.0 * k as f64).unwrap();
    }
    let people: js_sys::Array = people.unchecked_into();
    assert_eq!(people.length(), 1);
    let p = people.get(0);
    let get = |o: &JsValue, k: &str| js_sys::Reflect::get(o, &k.into()).unwrap();
    assert_eq!(get(&p, "id").as_f64(), Some(1.0));
    let ground: js_sys::Array = get(&p, "ground").unchecked_into();
    let (x, y) = (ground.get(0).as_f64().unwrap(), ground.get(1).as_f64().unwrap());
    assert!(x.hypot(y) < 1.0, "ground estimate ({x}, {y}) far from the start");
    let keypoints: js_sys::Array = get(&p, "keypoints").unchecked_into();
    assert_eq!(keypoints.length(), 13);
    assert_eq!(get(&keypoints.get(0), "name").as_string().as_deref(), Some("head"));
    assert_eq!(js_sys::Array::from(&get(&p, "keypoints3D")).length(), 13);
    assert!(t.last_ms() >= 0.0);
    // A timestamp that goes back throws; the person stays.
    assert!(t.update(object(0), 10.0).is_err());
    assert_eq!(t.person_count(), 1);
    // A calibration without head points cannot give heights; options are checked by name.
    let message = |e: wasm_bindgen::JsError| {
        let e: JsValue = e.into();
        js_sys::Reflect::get(&e, &"message".into()).unwrap().as_string().unwrap()
    };
    let e = CalibratedTracker::from_bytes(torus, &walk_calibration(false), None).err().expect("accepted");
    assert!(message(e).contains("head"));
    let bad: js_sys::Object = options(r#"{"particle": 10}"#).unchecked_into();
    let e = CalibratedTracker::from_bytes(torus, &walk_calibration(true), Some(bad)).err().expect("accepted");
    assert!(message(e).contains("unknown option"));
    let e = CalibratedTracker::from_bytes(&torus[..100], &walk_calibration(true), None).err().expect("accepted");
    assert!(!message(e).is_empty());
}

/// The image-plane particle filter (no calibration) runs in the browser: a person started at a
/// feet pixel keeps an id, a feet estimate near the start and a positive scale; bad input throws.
#[wasm_bindgen_test]
fn the_image_plane_tracker_runs_in_the_browser_and_rejects_bad_input() {
    use cascade_pose::wasm::ImagePlaneTracker;
    let torus = include_bytes!("../models/torus-v1.bin");
    let opts: js_sys::Object = options(r#"{"particles": 200, "seed": 4}"#).unchecked_into();
    let mut t = ImagePlaneTracker::from_bytes(torus, Some(opts)).unwrap();
    assert!(t.add_person(150.0, 200.0, 0.0, 1.0, 0.5, 3.0).is_err(), "a zero scale is refused");
    assert_eq!(t.add_person(150.0, 200.0, 50.0, 1.5, 0.8, 3.0).unwrap(), 1);
    let object = |shift: usize| frame_object(320, 240, shift);
    let mut people = JsValue::UNDEFINED;
    for k in 0..4 {
        people = t.update(object(k), 40.0 * k as f64).unwrap();
    }
    let people: js_sys::Array = people.unchecked_into();
    assert_eq!(people.length(), 1);
    let p = people.get(0);
    let get = |o: &JsValue, k: &str| js_sys::Reflect::get(o, &k.into()).unwrap();
    let feet: js_sys::Array = get(&p, "ground").unchecked_into();
    let (x, y) = (feet.get(0).as_f64().unwrap(), feet.get(1).as_f64().unwrap());
    assert!((x - 150.0).hypot(y - 200.0) < 40.0, "feet ({x}, {y}) far from the start");
    assert!(get(&p, "pxPerMetre").as_f64().unwrap() > 20.0);
    assert_eq!(js_sys::Array::from(&get(&p, "keypoints")).length(), 13);
    assert!(t.update(object(0), 0.0).is_err(), "a timestamp that goes back throws");
    assert_eq!(t.person_count(), 1);
}
