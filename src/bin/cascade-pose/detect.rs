//! `detect`: people and their pose in image files, written as pose-set JSON (and optionally drawn);
//! `track`: the same over the images as consecutive frames, with tracking by detection
//! ([`cascade_pose::track::by_detection`]) giving every person an `id`.

use cascade_pose::detect::{DetectOptions, Detector};
use cascade_pose::image::{GrayImage, RgbaView};
use cascade_pose::model::cascades as blob;
use cascade_pose::poseset::{Person, PoseImage, PoseSet};
use cascade_pose::train::sheets::draw_pose;
use serde_json::{json, Map};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn value<T: std::str::FromStr>(flag: &str, v: Option<&String>) -> Result<T, String> {
    v.ok_or_else(|| format!("{flag} needs a value"))?.parse().map_err(|_| format!("{flag}: not a valid number"))
}

/// Draws the box and the skeleton of every person over the image and saves it as PNG.
fn draw(rgb: &mut image::RgbImage, people: &[Person], out: &Path) -> Result<(), String> {
    // A tracked person's box has the colour of their id (so that switches show on a contact sheet).
    const PALETTE: [[u8; 3]; 8] = [
        [255, 220, 0],
        [0, 200, 255],
        [255, 60, 60],
        [80, 255, 80],
        [255, 0, 255],
        [255, 140, 0],
        [140, 100, 255],
        [255, 255, 255],
    ];
    for p in people {
        if let Some([x1, y1, x2, y2]) = p.bbox {
            let id = p.extra.get("id").and_then(|v| v.as_u64()).unwrap_or(0) as usize;
            let c = image::Rgb(PALETTE[id % PALETTE.len()]);
            for x in x1.max(0.0) as u32..(x2 as u32).min(rgb.width()) {
                for y in [y1, y2] {
                    if y >= 0.0 && (y as u32) < rgb.height() {
                        rgb.put_pixel(x, y as u32, c);
                    }
                }
            }
            for y in y1.max(0.0) as u32..(y2 as u32).min(rgb.height()) {
                for x in [x1, x2] {
                    if x >= 0.0 && (x as u32) < rgb.width() {
                        rgb.put_pixel(x as u32, y, c);
                    }
                }
            }
        }
        let joints: Vec<[f32; 2]> = p.joints.iter().map(|j| [j[0], j[1]]).collect();
        if let Ok(joints) = <[[f32; 2]; 13]>::try_from(joints) {
            draw_pose(rgb, [0, 0], &joints, &[true; 13]);
        }
    }
    rgb.save(out).map_err(|e| format!("{}: {e}", out.display()))
}

/// Reads one detector option (`--cascades N`, `--filter N`, `--stride PX`, `--scale-step S`,
/// `--min-score F`, `--max-people N`, `--max-overlap F`, `--seed N`, `--border PX`, `--min-height PX`) into `options`; false if `flag` is
/// none of them. Shared by `detect` and `bench --model`.
pub fn detector_option<'a>(
    flag: &str,
    it: &mut impl Iterator<Item = &'a String>,
    options: &mut DetectOptions,
) -> Result<bool, String> {
    match flag {
        "--cascades" => options.cascades = value(flag, it.next())?,
        "--filter" => options.filter_cascades = value(flag, it.next())?,
        "--stride" => options.stride_px = value(flag, it.next())?,
        "--scale-step" => options.scale_step = value(flag, it.next())?,
        "--min-score" => options.min_score = value(flag, it.next())?,
        "--max-people" => options.max_people = value(flag, it.next())?,
        "--max-overlap" => options.max_overlap = value(flag, it.next())?,
        "--seed" => options.online_seed = Some(value(flag, it.next())?),
        "--border" => options.border_px = value(flag, it.next())?,
        "--min-height" => options.min_height_px = value(flag, it.next())?,
        _ => return Ok(false),
    }
    Ok(true)
}

pub fn detect(args: &[String]) -> Result<(), String> {
    run(args, false)
}

pub fn track(args: &[String]) -> Result<(), String> {
    run(args, true)
}

/// The person of a track, as pose-set JSON: its filtered box, smoothed joints (each with the
/// track's score as confidence) and its id.
fn tracked_person(t: &cascade_pose::track::by_detection::Track) -> Person {
    let mut extra = Map::new();
    extra.insert("id".into(), json!(t.id));
    extra.insert("theta_rad".into(), json!(t.theta_rad));
    extra.insert("mu".into(), json!(t.mu));
    extra.insert("age".into(), json!(t.age));
    Person {
        bbox: Some(t.bbox),
        score: Some(t.score),
        joints: t.joints.iter().map(|j| [j[0], j[1], t.score]).collect(),
        extra,
    }
}

/// `track --calibration`: the particle filter of [`cascade_pose::track::particle`] in the calibrated
/// scene, started from detections (a detection whose feet are more than 0.7 m from every tracked
/// person starts one, with θ within 45° of the detector's), a person dropped when their estimate
/// leaves the frame or no detection has been within 1 m of it for 50 frames.
struct Calibrated {
    tracker: cascade_pose::track::particle::ParticleTracker,
    ground: cascade_pose::geometry::homography::Homography,
    /// Frames since a detection was near each person, by id.
    unseen: Vec<(u32, usize)>,
}

impl Calibrated {
    fn new(calibration: &Path, torus: &Path, particles: usize) -> Result<Self, String> {
        use cascade_pose::geometry::calibration::{Calibration, SceneCamera};
        use cascade_pose::track::particle::{ParticleOptions, ParticleTracker};
        let text = std::fs::read_to_string(calibration).map_err(|e| format!("{}: {e}", calibration.display()))?;
        let cal = Calibration::from_json(&text).map_err(|e| format!("{}: {e}", calibration.display()))?;
        let camera = SceneCamera::from_calibration(&cal).map_err(|e| format!("{}: {e}", calibration.display()))?;
        let bytes = std::fs::read(torus).map_err(|e| format!("{}: {e}", torus.display()))?;
        let model = cascade_pose::model::torus::from_bytes(&bytes).map_err(|e| format!("{}: {e}", torus.display()))?;
        let options = ParticleOptions { particles, ..ParticleOptions::default() };
        let tracker = ParticleTracker::new(model, camera, options).map_err(|e| e.to_string())?;
        Ok(Self { tracker, ground: cal.ground().inverse(), unseen: Vec::new() })
    }

    fn step(
        &mut self,
        gray: &GrayImage,
        t: f64,
        found: &[cascade_pose::detect::Detection],
    ) -> Result<Vec<Person>, String> {
        use cascade_pose::track::particle::Estimator;
        // Ground points of the detections' feet.
        let feet: Vec<([f32; 2], f32)> = found
            .iter()
            .filter_map(|d| {
                let b = d.bbox;
                let g = self.ground.apply([f64::from(0.5 * (b[0] + b[2])), f64::from(b[3])])?;
                Some(([g[0] as f32, g[1] as f32], d.theta_rad))
            })
            .collect();
        self.tracker.update(gray, t).map_err(|e| e.to_string())?;
        let (w, h) = (gray.width() as f32, gray.height() as f32);
        let mut drop = Vec::new();
        for p in self.tracker.people() {
            let Some(e) = p.estimate(Estimator::MonteCarlo) else { continue };
            let near = feet.iter().any(|(g, _)| (g[0] - e.state.x).hypot(g[1] - e.state.y) < 1.0);
            let entry = match self.unseen.iter_mut().find(|u| u.0 == p.id()) {
                Some(u) => u,
                None => {
                    self.unseen.push((p.id(), 0));
                    self.unseen.last_mut().ok_or("no entry")?
                }
            };
            entry.1 = if near { 0 } else { entry.1 + 1 };
            let f = e.joints_2d[cascade_pose::skeleton::Joint::LeftAnkle.index()];
            let outside = !(f[0] >= 0.0 && f[1] >= 0.0 && f[0] < w && f[1] < h);
            if outside || entry.1 > 50 {
                drop.push(p.id());
            }
        }
        for id in drop {
            self.tracker.remove(id);
            self.unseen.retain(|u| u.0 != id);
        }
        let mut added: Vec<[f32; 2]> = Vec::new();
        for (g, theta) in feet {
            let near = |x: f32, y: f32| (g[0] - x).hypot(g[1] - y) < 0.7;
            let taken = self
                .tracker
                .people()
                .iter()
                .any(|p| p.estimate(Estimator::MonteCarlo).is_some_and(|e| near(e.state.x, e.state.y)))
                || added.iter().any(|a| near(a[0], a[1]));
            if !taken && self.tracker.people().len() < cascade_pose::track::particle::MAX_PEOPLE {
                self.tracker.add_person(g, theta, std::f32::consts::FRAC_PI_4, 0.2).map_err(|e| e.to_string())?;
                added.push(g);
            }
        }
        Ok(self
            .tracker
            .people()
            .iter()
            .filter_map(|p| {
                let e = p.estimate(Estimator::MonteCarlo)?;
                let mut extra = Map::new();
                extra.insert("id".into(), json!(p.id()));
                extra.insert("theta_rad".into(), json!(e.state.theta));
                extra.insert("mu".into(), json!(e.state.mu));
                extra.insert("ground_m".into(), json!([e.state.x, e.state.y]));
                extra.insert("still".into(), json!(p.is_still()));
                Some(Person {
                    bbox: Some(e.bbox),
                    score: Some(1.0),
                    joints: e.joints_2d.iter().map(|j| [j[0], j[1], 1.0]).collect(),
                    extra,
                })
            })
            .collect())
    }
}

fn run(args: &[String], tracking: bool) -> Result<(), String> {
    use cascade_pose::track::by_detection::{Tracker, TrackerOptions};
    let verb = if tracking { "track" } else { "detect" };
    let mut fps = 25.0f64;
    let mut model: Option<PathBuf> = None;
    let mut json_out: Option<PathBuf> = None;
    let mut draw_dir: Option<PathBuf> = None;
    let mut options = DetectOptions::default();
    // (file to open, `file` string of the output): the same for positional images; for --from, the
    // annotation's string, opened relative to its document's folder when it is relative.
    let mut images: Vec<(PathBuf, String)> = Vec::new();
    let mut calibration: Option<PathBuf> = None;
    let mut torus = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models/torus-v1.bin"));
    let mut particles = 500usize;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--model" => model = Some(PathBuf::from(it.next().ok_or("--model needs a file")?)),
            "--json" => json_out = Some(PathBuf::from(it.next().ok_or("--json needs a file")?)),
            "--draw" => draw_dir = Some(PathBuf::from(it.next().ok_or("--draw needs a folder")?)),
            "--from" => {
                let from = PathBuf::from(it.next().ok_or("--from needs a pose-set file")?);
                let folder = from.parent().map(Path::to_path_buf).unwrap_or_default();
                for image in crate::scores::read_pose_set(&from)?.images {
                    images.push((folder.join(&image.file), image.file));
                }
            }
            "--fps" if tracking => {
                fps = value(a, it.next())?;
                if !(fps.is_finite() && fps > 0.0) {
                    return Err("--fps needs a positive number of frames per second".into());
                }
            }
            "--calibration" if tracking => {
                calibration = Some(PathBuf::from(it.next().ok_or("--calibration needs a JSON file")?))
            }
            "--torus" if tracking => torus = PathBuf::from(it.next().ok_or("--torus needs a model file")?),
            "--particles" if tracking => particles = value(a, it.next())?,
            flag if detector_option(flag, &mut it, &mut options)? => {}
            flag if flag.starts_with("--") => return Err(format!("unknown option `{flag}`\n{}", crate::USAGE)),
            file => images.push((PathBuf::from(file), file.to_string())),
        }
    }
    let path = model.ok_or(format!("{verb} needs --model FILE"))?;
    let json_out = json_out.ok_or(format!("{verb} needs --json OUT.json"))?;
    if images.is_empty() {
        return Err(format!("{verb} needs at least one image (IMAGES... or --from A.json)"));
    }
    let mut tracker = Tracker::new(&TrackerOptions::default()).map_err(|e| e.to_string())?;
    let mut tracks = Vec::new();
    let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let model = blob::from_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut detector = Detector::new(model, &options).map_err(|e| e.to_string())?;
    if let Some(d) = &draw_dir {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let mut calibrated = match &calibration {
        Some(c) => Some(Calibrated::new(c, &torus, particles)?),
        None => None,
    };
    let mut set = PoseSet::new();
    let mut gray = GrayImage::default();
    let mut found = Vec::with_capacity(options.max_people);
    for (frame, (file, name)) in images.iter().enumerate() {
        let decoded = image::open(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let rgba = decoded.to_rgba8();
        let (w, h) = (rgba.width() as usize, rgba.height() as usize);
        let view = RgbaView::new(rgba.as_raw(), w, h).map_err(|e| format!("{}: {e}", file.display()))?;
        let t = Instant::now();
        gray.set_from_rgba(&view);
        if let Err(e) = detector.detect(&gray, &mut found) {
            // One image the detector cannot take (shorter than the smallest person sought) does not
            // stop a batch: it is written with no people and the reason.
            eprintln!("{}: skipped: {e}", file.display());
            let mut extra = Map::new();
            extra.insert("error".into(), json!(e.to_string()));
            set.images.push(PoseImage {
                file: name.clone(),
                width: w as u32,
                height: h as u32,
                people: Vec::new(),
                extra,
            });
            continue;
        }
        let calibrated_people = match calibrated.as_mut() {
            Some(c) => Some(c.step(&gray, frame as f64 / fps, &found)?),
            None => None,
        };
        if tracking && calibrated_people.is_none() {
            // Frames at `fps`, in the order given.
            tracker.update(&found, frame as f64 * 1000.0 / fps, &mut tracks).map_err(|e| e.to_string())?;
        }
        let ms = t.elapsed().as_secs_f64() * 1000.0;
        let people: Vec<Person> = if let Some(p) = calibrated_people {
            p
        } else if tracking {
            tracks.iter().map(tracked_person).collect()
        } else {
            found
                .iter()
                .map(|d| {
                    let mut extra = Map::new();
                    extra.insert("class".into(), json!(d.class));
                    extra.insert("theta_rad".into(), json!(d.theta_rad));
                    extra.insert("mu".into(), json!(d.mu));
                    Person {
                        bbox: Some(d.bbox),
                        score: Some(d.score),
                        joints: d.joints.iter().zip(&d.joint_confidence).map(|(j, &c)| [j[0], j[1], c]).collect(),
                        extra,
                    }
                })
                .collect()
        };
        if let Some(d) = &draw_dir {
            let name = file.file_stem().map_or("image".into(), |s| s.to_string_lossy().to_string());
            draw(&mut decoded.to_rgb8(), &people, &d.join(format!("{name}.png")))?;
        }
        let mut extra = Map::new();
        extra.insert("ms".into(), json!((ms * 100.0).round() / 100.0));
        extra.insert("windows".into(), json!(detector.windows.0));
        eprintln!(
            "{}: {} people in {ms:.1} ms ({} windows, {} past the filter)",
            file.display(),
            people.len(),
            detector.windows.0,
            detector.windows.1
        );
        set.images.push(PoseImage { file: name.clone(), width: w as u32, height: h as u32, people, extra });
    }
    std::fs::write(&json_out, set.to_json()).map_err(|e| format!("{}: {e}", json_out.display()))?;
    println!("wrote {} ({} images)", json_out.display(), set.images.len());
    Ok(())
}
