//! The detector's golden frame (`tests/golden/people.pgm`, written by `examples/golden_frames.rs`)
//! and a text form of detections, shared by the native golden test (`tests/detect_golden.rs`) and
//! the browser one (`tests/web.rs`), so that both compare against the same file.

use cascade_pose::detect::{DetectOptions, Detection};

/// The committed frame: 320x240 gray, two rendered walkers.
pub const PEOPLE_PGM: &[u8] = include_bytes!("../golden/people.pgm");

/// The detector models and their golden detections on the frame, for [`golden_options`]: the
/// shipped one (v3: the cascades of v2 and a window verifier) and v2 (no verifier), which must keep
/// detecting exactly as it did.
pub const MODELS: [(&str, &[u8], &str); 2] = [
    ("cascades-v3", include_bytes!("../../models/cascades-v3.bin"), include_str!("../golden/cascades-v3.detections")),
    ("cascades-v2", include_bytes!("../../models/cascades-v2.bin"), include_str!("../golden/cascades-v2.detections")),
];

/// Width, height and pixels of a binary PGM (`P5`, 8 bits) with a plain header.
pub fn pgm(bytes: &[u8]) -> (usize, usize, &[u8]) {
    let mut fields = Vec::new();
    let mut at = 0;
    while fields.len() < 4 {
        while bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        let start = at;
        while !bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        fields.push(std::str::from_utf8(&bytes[start..at]).unwrap());
    }
    assert_eq!((fields[0], fields[3]), ("P5", "255"), "not an 8-bit binary PGM");
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    (w, h, &bytes[at + 1..at + 1 + w * h])
}

/// The runs the golden file holds: the stored ensemble, and cascades drawn on line (eq. 7.3).
pub fn golden_options() -> [(&'static str, DetectOptions); 2] {
    [
        ("stored", DetectOptions::default()),
        ("online", DetectOptions { online_seed: Some(7), cascades: 60, ..DetectOptions::default() }),
    ]
}

/// One line per detection: class, score, window, box and joints (2 decimals), joint confidences
/// (2 decimals; they go through `exp`, whose last bit may differ between platforms' libm).
pub fn describe(run: &str, found: &[Detection]) -> String {
    let mut out = String::new();
    for d in found {
        let f2 = |v: f32| format!("{v:.2}");
        let joints: Vec<String> = d.joints.iter().map(|j| format!("{},{}", f2(j[0]), f2(j[1]))).collect();
        let conf: Vec<String> = d.joint_confidence.iter().map(|&c| f2(c)).collect();
        out += &format!(
            "{run} class {} score {:.4} window {:?} box {} joints {} confidence {}\n",
            d.class,
            d.score,
            d.window,
            d.bbox.iter().map(|&v| f2(v)).collect::<Vec<_>>().join(","),
            joints.join(" "),
            conf.join(",")
        );
    }
    out
}
