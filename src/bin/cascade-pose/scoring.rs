//! `eval --annotations`: predictions scored against annotations (`cascade_pose::train::scoring`), and
//! `eval sets`: the held-out annotation files they are scored against, built from `../shared/data`
//! with the training code's own readers and splits, so that a test image is never a training one.

use cascade_pose::poseset::{Person, PoseImage, PoseSet, MAX_DOCUMENT_BYTES};
use cascade_pose::skeleton::{Joint, JOINT_COUNT};
use cascade_pose::train::datasets::{self, Dataset, LabelledPerson, Split, TUD_TEST_SEQUENCES};
use cascade_pose::train::negatives::{NegativeSet, INRIA_NEG_FOLDER};
use cascade_pose::train::scoring;
use serde_json::{json, Map};
use std::path::{Path, PathBuf};

/// The files `eval sets` writes.
pub const TUD_TEST_FILE: &str = "tud-test.json";
/// See [`TUD_TEST_FILE`].
pub const LSP_TEST_FILE: &str = "lsp-test.json";
/// See [`TUD_TEST_FILE`].
pub const INRIA_NEG_TEST_FILE: &str = "inria-neg-test.json";

/// Reads and parses a pose-set document, naming the file in errors.
pub fn read_pose_set(path: &Path) -> Result<PoseSet, String> {
    let size = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?.len();
    if size > MAX_DOCUMENT_BYTES as u64 {
        return Err(format!("{}: {size} bytes is above the limit of {MAX_DOCUMENT_BYTES}", path.display()));
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    PoseSet::from_json(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// `eval --annotations A.json --predictions P.json [--min-score F]`.
pub fn eval_scores(args: &[String]) -> Result<(), String> {
    let mut annotations: Option<PathBuf> = None;
    let mut predictions: Option<PathBuf> = None;
    let mut min_score: Option<f32> = None;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--annotations" => annotations = Some(PathBuf::from(it.next().ok_or("--annotations needs a file")?)),
            "--predictions" => predictions = Some(PathBuf::from(it.next().ok_or("--predictions needs a file")?)),
            "--min-score" => {
                let v = it.next().ok_or("--min-score needs a number")?;
                let s: f32 = v.parse().map_err(|_| format!("--min-score: `{v}` is not a number"))?;
                if !s.is_finite() {
                    return Err(format!("--min-score: `{v}` is not a finite number"));
                }
                min_score = Some(s);
            }
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let annotations = annotations.ok_or("eval needs --annotations A.json")?;
    let predictions = predictions.ok_or("eval needs --predictions P.json")?;
    let truth = read_pose_set(&annotations)?;
    let guess = read_pose_set(&predictions)?;
    let report = scoring::score(&truth, &guess, min_score).map_err(|e| e.to_string())?;
    println!("annotations                 {}", annotations.display());
    println!("predictions                 {}", predictions.display());
    print!("{report}");
    Ok(())
}

/// `eval sets --out DIR [--data DIR]`.
pub fn eval_sets(args: &[String]) -> Result<(), String> {
    let mut out: Option<PathBuf> = None;
    let mut data = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a folder")?)),
            "--data" => data = PathBuf::from(it.next().ok_or("--data needs a folder")?),
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let out = out.ok_or("eval sets needs --out DIR")?;
    // Everything is checked before anything is written, so that a missing folder is named up front.
    let needed = [
        data.join(Dataset::Tud.folder()).join(datasets::ANNOTATIONS_FILE),
        data.join(Dataset::Lsp.folder()).join(datasets::ANNOTATIONS_FILE),
        data.join(INRIA_NEG_FOLDER),
    ];
    let missing: Vec<String> = needed.iter().filter(|p| !p.exists()).map(|p| p.display().to_string()).collect();
    if !missing.is_empty() {
        return Err(format!(
            "eval sets reads the data sets of ../shared/data (see its README), and these are missing:\n  {}\n\
             pass --data DIR for a data folder elsewhere",
            missing.join("\n  ")
        ));
    }
    // Absolute image paths, so that `detect` and OpenCV open them from anywhere.
    let root = std::fs::canonicalize(&data).map_err(|e| format!("{}: {e}", data.display()))?;
    let tud = datasets::load(Dataset::Tud, &root).map_err(|e| e.to_string())?;
    let lsp = datasets::load(Dataset::Lsp, &root).map_err(|e| e.to_string())?;
    let negatives = NegativeSet::load(&root.join(INRIA_NEG_FOLDER)).map_err(|e| e.to_string())?;
    let sets = [
        (TUD_TEST_FILE, tud_test(&tud)),
        (LSP_TEST_FILE, lsp_test(&lsp)),
        (INRIA_NEG_TEST_FILE, negative_test(&negatives)),
    ];
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    for (name, set) in &sets {
        let path = out.join(name);
        std::fs::write(&path, set.to_json()).map_err(|e| format!("{}: {e}", path.display()))?;
        let people: usize = set.images.iter().map(|i| i.people.len()).sum();
        println!("wrote {} ({} images, {people} people)", path.display(), set.images.len());
    }
    Ok(())
}

/// Our 13 joints of a labelled person as pose-set joints: [x, y, visibility].
fn joints(p: &LabelledPerson) -> Vec<[f32; 3]> {
    (0..JOINT_COUNT).map(|j| [p.joints[j][0], p.joints[j][1], f32::from(p.visibility[j])]).collect()
}

fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The people of `people` in split `Test`, one image per image file (in first-seen order).
fn test_images(people: &[LabelledPerson], person: impl Fn(&LabelledPerson) -> Person) -> Vec<PoseImage> {
    let mut images: Vec<PoseImage> = Vec::new();
    for p in people.iter().filter(|p| p.split == Split::Test) {
        let file = p.image_path.display().to_string();
        let at = match images.iter().position(|i| i.file == file) {
            Some(at) => at,
            None => {
                let mut extra = Map::new();
                extra.insert("group".into(), json!(p.group));
                images.push(PoseImage { file, width: p.image_size[0], height: p.image_size[1], people: vec![], extra });
                images.len() - 1
            }
        };
        images[at].people.push(person(p));
    }
    images
}

fn document(dataset: &str, images: Vec<PoseImage>) -> PoseSet {
    let mut set = PoseSet { images, ..PoseSet::new() };
    set.extra.insert("dataset".into(), json!(dataset));
    set.extra.insert("split".into(), json!("test"));
    set
}

/// The held-out TUD sequences ([`TUD_TEST_SEQUENCES`]): box as annotated, head, knees and ankles
/// (legs front and back, so `"sides_known": false`), `"torso"` = |neck - pelvis|, `"height"` = box
/// height.
pub fn tud_test(people: &[LabelledPerson]) -> PoseSet {
    let images = test_images(people, |p| {
        let mut extra = Map::new();
        extra.insert("id".into(), json!(p.id));
        if let (Some(n), Some(c)) = (p.neck, p.pelvis) {
            extra.insert("torso".into(), json!(distance(n, c)));
        }
        if let Some(b) = p.bbox {
            extra.insert("height".into(), json!(b[3] - b[1]));
        }
        extra.insert("sides_known".into(), json!(p.sides_known));
        Person { bbox: p.bbox, score: None, joints: joints(p), extra }
    });
    let mut set = document("tud-pedestrians", images);
    set.extra.insert("sequences".into(), json!(TUD_TEST_SEQUENCES));
    set
}

/// LSP's test split (im1001-im2000): no box, 13 joints (`head` is LSP's `head_top`), `"torso"` =
/// |left_shoulder - right_hip| (else |right_shoulder - left_hip|), `"height"` = the distance from the
/// head top to the lower (larger y) of the labelled ankles, a length that stays right for people
/// bent over or upside down, where a vertical extent would not.
pub fn lsp_test(people: &[LabelledPerson]) -> PoseSet {
    let images = test_images(people, |p| {
        let mut extra = Map::new();
        extra.insert("id".into(), json!(p.id));
        let torso = [(Joint::LeftShoulder, Joint::RightHip), (Joint::RightShoulder, Joint::LeftHip)]
            .into_iter()
            .find_map(|(a, b)| Some(distance(p.joint(a)?, p.joint(b)?)))
            .filter(|&t| t > 0.0);
        if let Some(t) = torso {
            extra.insert("torso".into(), json!(t));
        }
        let ankle = [Joint::LeftAnkle, Joint::RightAnkle]
            .into_iter()
            .filter_map(|j| p.joint(j))
            .max_by(|a, b| a[1].total_cmp(&b[1]));
        if let Some(h) = p.joint(Joint::Head).zip(ankle).map(|(h, a)| distance(h, a)).filter(|&h| h > 0.0) {
            extra.insert("height".into(), json!(h));
        }
        Person { bbox: None, score: None, joints: joints(p), extra }
    });
    document("lsp", images)
}

/// INRIA's held-out person-free images (`negatives::negative_split`): no people, for false positives
/// per image.
pub fn negative_test(set: &NegativeSet) -> PoseSet {
    let images = set
        .split(Split::Test)
        .map(|i| PoseImage {
            file: i.path.display().to_string(),
            width: i.width,
            height: i.height,
            people: vec![],
            extra: Map::new(),
        })
        .collect();
    document("inria-neg", images)
}
