//! The `eval sets`, `eval --annotations` and `detect --from` verbs end to end, on a tiny synthetic
//! data folder written to a temporary directory (so they run without `../shared/data`). Needs the
//! training code (`--features train`).
#![cfg(all(feature = "train", not(target_arch = "wasm32")))]

use cascade_pose::poseset::PoseSet;
use cascade_pose::train::datasets::Split;
use cascade_pose::train::negatives::negative_split;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cascade-pose")).args(args).output().unwrap()
}

fn stdout(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// A temporary folder, removed on drop.
struct Temp(PathBuf);

impl Temp {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("cascade-eval-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// TUD: one image of a held-out sequence and one of a training one; LSP: one train and one test
/// image; INRIA: person-free PNGs of both splits. Returns the names of the held-out PNGs.
fn write_data(root: &Path) -> Vec<String> {
    let tud = root.join("tud-pedestrians");
    std::fs::create_dir_all(&tud).unwrap();
    let points = json!({"1": [50, 200], "2": [40, 200], "3": [50, 190], "4": [52, 150], "5": [70, 198],
        "6": [60, 200], "7": [71, 188], "8": [66, 150], "9": [60, 110], "10": [60, 50], "11": [61, 20]});
    let image = |file: &str, sequence: &str| {
        json!({"file": file, "width": 200, "height": 220, "mask": null, "sequence": sequence,
               "people": [{"box": [30, 10, 90, 205], "points": points}]})
    };
    let doc = json!({"dataset": "tud", "images": [image("images/test-1.jpg", "carree-side-seq02-sideview_0190-01-h"),
        image("images/train-1.jpg", "IFWN-sequence-058.avi")]});
    std::fs::write(tud.join("annotations.json"), doc.to_string()).unwrap();

    let lsp = root.join("lsp");
    std::fs::create_dir_all(&lsp).unwrap();
    let names = [
        "right_ankle",
        "right_knee",
        "right_hip",
        "left_hip",
        "left_knee",
        "left_ankle",
        "right_wrist",
        "right_elbow",
        "right_shoulder",
        "left_shoulder",
        "left_elbow",
        "left_wrist",
        "neck",
        "head_top",
    ];
    // A person facing the camera, 100 px from head top (y 10) to the lower ankle (y 110).
    let at = [
        [30, 110],
        [21, 80],
        [22, 60],
        [38, 60],
        [39, 80],
        [40, 105],
        [10, 55],
        [12, 40],
        [20, 25],
        [40, 25],
        [48, 40],
        [50, 55],
        [30, 20],
        [30, 10],
    ];
    let joints: Vec<Value> = at.iter().map(|[x, y]| json!([x, y, 2])).collect();
    let image = |file: &str, split: &str| json!({"file": file, "width": 60, "height": 120, "split": split, "people": [{"box": null, "joints": joints}]});
    let doc = json!({"joint_names": names, "images": [image("images/im0007.jpg", "train"),
        image("images/im1500.jpg", "test")]});
    std::fs::write(lsp.join("annotations.json"), doc.to_string()).unwrap();

    let neg = root.join("inria/neg");
    std::fs::create_dir_all(&neg).unwrap();
    let mut test = Vec::new();
    let mut train = 0;
    for i in 0.. {
        let name = format!("{i:05}.png");
        let held_out = negative_split(&name) == Split::Test;
        if held_out || train < 2 {
            image::RgbImage::from_fn(40 + i, 30, |x, y| image::Rgb([x as u8, y as u8, 7]))
                .save(neg.join(&name))
                .unwrap();
            if held_out {
                test.push(name);
            } else {
                train += 1;
            }
        }
        if test.len() == 2 && train == 2 {
            break;
        }
    }
    test
}

fn read(path: &Path) -> PoseSet {
    PoseSet::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn eval_sets_writes_the_held_out_sets_and_eval_scores_them() {
    let dir = Temp::new("sets");
    let data = dir.0.join("data");
    let held_out = write_data(&data);
    let out = dir.0.join("sets");
    let text = stdout(&run(&["eval", "sets", "--data", s(&data), "--out", s(&out)]));
    assert!(text.contains("tud-test.json (1 images, 1 people)"), "{text}");

    let tud = read(&out.join("tud-test.json"));
    assert_eq!(tud.images.len(), 1, "only the held-out sequence");
    let image = &tud.images[0];
    assert!(Path::new(&image.file).is_absolute() && image.file.ends_with("tud-pedestrians/images/test-1.jpg"));
    let p = &image.people[0];
    assert_eq!(p.bbox, Some([30.0, 10.0, 90.0, 205.0]));
    assert_eq!(p.joints.len(), 13);
    assert_eq!(p.joints[0], [61.0, 20.0, 2.0], "head = point 11");
    assert_eq!(p.joints[1][2], 0.0, "no shoulders in TUD");
    assert_eq!(p.extra["torso"], json!(60.0), "|neck (60, 50) - pelvis (60, 110)|");
    assert_eq!(p.extra["height"], json!(195.0));
    assert_eq!(p.extra["sides_known"], json!(false));

    let lsp = read(&out.join("lsp-test.json"));
    assert_eq!(lsp.images.len(), 1);
    assert!(lsp.images[0].file.ends_with("lsp/images/im1500.jpg"));
    let p = &lsp.images[0].people[0];
    assert_eq!(p.bbox, None);
    assert_eq!(p.joints[0], [30.0, 10.0, 2.0], "head = head_top");
    // |left_shoulder (40, 25) - right_hip (22, 60)|; head top (30, 10) to the lower ankle (30, 110).
    let torso = p.extra["torso"].as_f64().unwrap();
    assert!((torso - 18f64.hypot(35.0)).abs() < 1e-4, "{torso}");
    assert_eq!(p.extra["height"], json!(100.0));

    let neg = read(&out.join("inria-neg-test.json"));
    let mut names: Vec<String> = neg.images.iter().map(|i| i.file.rsplit('/').next().unwrap().to_string()).collect();
    names.sort();
    assert_eq!(names, held_out);
    assert!(neg.images.iter().all(|i| i.people.is_empty() && i.height == 30));

    // Perfect predictions (the annotations with a score) score 1; a guess at a missing image fails.
    let mut perfect = tud.clone();
    perfect.images[0].people[0].score = Some(0.9);
    let predictions = dir.0.join("perfect.json");
    std::fs::write(&predictions, perfect.to_json()).unwrap();
    let ann = out.join("tud-test.json");
    let text =
        stdout(&run(&["eval", "--annotations", s(&ann), "--predictions", s(&predictions), "--min-score", "0.5"]));
    assert!(text.contains("AP@0.5 (VOC all-point)      1.000"), "{text}");
    assert!(text.contains("overall     1.000 (5/5)"), "{text}");
    perfect.images[0].file = "elsewhere.jpg".into();
    std::fs::write(&predictions, perfect.to_json()).unwrap();
    let bad = run(&["eval", "--annotations", s(&ann), "--predictions", s(&predictions)]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("`elsewhere.jpg`"));
    // Predictions on the negatives: every detection is a false positive, AP is undefined.
    let mut fp = neg.clone();
    fp.images[0].people.push(cascade_pose::poseset::Person {
        bbox: Some([1.0, 1.0, 9.0, 20.0]),
        score: Some(0.5),
        joints: vec![],
        extra: Default::default(),
    });
    std::fs::write(&predictions, fp.to_json()).unwrap();
    let text =
        stdout(&run(&["eval", "--annotations", s(&out.join("inria-neg-test.json")), "--predictions", s(&predictions)]));
    assert!(text.contains("false positives per image   0.500 (1)") && text.contains("n/a"), "{text}");
    assert!(text.contains("no annotated joint to score"), "{text}");
}

#[test]
fn eval_sets_names_what_is_missing() {
    let dir = Temp::new("missing");
    let out = run(&["eval", "sets", "--data", s(&dir.0.join("nowhere")), "--out", s(&dir.0.join("sets"))]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    for needed in ["tud-pedestrians/annotations.json", "lsp/annotations.json", "inria/neg"] {
        assert!(err.contains(needed), "{err}");
    }
    assert!(!dir.0.join("sets").exists(), "nothing is written");
    let out = run(&["eval", "--annotations", s(&dir.0.join("a.json")), "--predictions", "p.json"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("a.json"));
}

#[test]
fn detect_from_an_annotation_file_keeps_its_file_strings() {
    let dir = Temp::new("from");
    std::fs::create_dir_all(dir.0.join("frames")).unwrap();
    let img = image::RgbImage::from_fn(120, 160, |x, y| image::Rgb([(x * 3 % 255) as u8, (y * 5 % 255) as u8, 90]));
    img.save(dir.0.join("frames/a.png")).unwrap();
    // A relative `file`, opened from the annotation file's folder, whatever the working directory.
    let doc = json!({"joint_names": ["head"], "images": [{"file": "frames/a.png", "width": 120, "height": 160,
        "people": [{"box": [40, 20, 80, 140], "joints": [[60, 20, 2]]}]}]});
    let ann = dir.0.join("a.json");
    std::fs::write(&ann, doc.to_string()).unwrap();
    let predictions = dir.0.join("p.json");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cascades-v1.bin");
    let fast = ["--cascades", "10", "--filter", "5", "--stride", "16"];
    let mut args = vec!["detect", "--from", s(&ann), "--model", model, "--json", s(&predictions)];
    args.extend(fast);
    stdout(&run(&args));
    let set = read(&predictions);
    assert_eq!(set.images.len(), 1);
    assert_eq!(set.images[0].file, "frames/a.png");
    assert_eq!((set.images[0].width, set.images[0].height), (120, 160));
    let text = stdout(&run(&["eval", "--annotations", s(&ann), "--predictions", s(&predictions)]));
    assert!(text.contains("images                      1 (0 without predictions)"), "{text}");
    let bad = run(&["detect", "--from", s(&dir.0.join("none.json")), "--model", model, "--json", s(&predictions)]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("none.json"));
}
