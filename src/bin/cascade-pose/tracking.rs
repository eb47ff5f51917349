//! `eval tracker`: the calibrated particle filter on rendered walking sequences seen by a tilted
//! camera, measured as the thesis did (sect. 5.4.2, tables 5.2-5.4): lost tracks and valid
//! localisations against the number of particles for homographic and similarity alignment, and
//! the 2D pose error of the best particle and of each state estimator.

use crate::classifier::number;
use cascade_pose::geometry::calibration::{Calibration, SceneCamera};
use cascade_pose::model::torus as torus_blob;
use cascade_pose::track::particle::{Alignment, Estimator, ParticleOptions, ParticleTracker};
use cascade_pose::train::body::{walking_pose, BodyParams};
use cascade_pose::train::dataset::with_head_top;
use cascade_pose::train::gait::{self, GaitOptions};
use cascade_pose::train::mocap::{self, Pose3d};
use cascade_pose::train::walk_scenes::{render_walk, standard_paths, SceneOptions, WalkScene};
use std::path::PathBuf;
use std::time::Instant;

/// What one run of one sequence measured.
#[derive(Debug, Clone, Default)]
struct RunResult {
    lost: bool,
    valid_frames: usize,
    frames: usize,
    /// Sums over frames of the 2D joint RMSE: best particle, then each estimator.
    best_px: f64,
    estimator_px: [f64; 4],
    estimator_frames: [usize; 4],
    ms: f64,
}

fn rmse(a: &[[f32; 2]; 13], b: &[[f32; 2]; 13]) -> f64 {
    let s: f64 = a.iter().zip(b).map(|(p, q)| f64::from((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))).sum();
    (s / 13.0).sqrt()
}

/// The truth's feet pixel and pixels per metre in frame `k`.
fn truth_px(scene: &WalkScene, camera: &SceneCamera, k: usize) -> ([f32; 2], f32) {
    let g = scene.truth[k].ground;
    let feet = camera.project(g[0], g[1], 0.0).unwrap_or([f32::NAN; 2]);
    let head = camera.project(g[0], g[1], 1.7).unwrap_or([f32::NAN; 2]);
    (feet, (head[0] - feet[0]).hypot(head[1] - feet[1]) / 1.7)
}

fn run(
    model: &cascade_pose::track::torus_model::TorusModel,
    scene: &WalkScene,
    camera: SceneCamera,
    options: ParticleOptions,
    image_plane: bool,
) -> Result<RunResult, String> {
    let t0 = scene.truth[0];
    // Sect. 5.4.1: the ground position from the truth in the first frame, every pose, and the
    // viewpoints plausible for the way the person enters (here: within 45° of the true one). In
    // the image plane: the truth's feet pixel and scale.
    let mut tracker = if image_plane {
        let mut t = ParticleTracker::image_plane(model.clone(), options).map_err(|e| e.to_string())?;
        let (feet, ppm) = truth_px(scene, &camera, 0);
        t.add_person_in_image(feet, ppm, t0.theta, std::f32::consts::FRAC_PI_4, 0.2 * ppm)
            .map_err(|e| e.to_string())?;
        t
    } else {
        let mut t = ParticleTracker::new(model.clone(), camera, options).map_err(|e| e.to_string())?;
        t.add_person(t0.ground, t0.theta, std::f32::consts::FRAC_PI_4, 0.2).map_err(|e| e.to_string())?;
        t
    };
    let mut r = RunResult { frames: scene.frames.len(), ..RunResult::default() };
    let (mut run_lost, mut longest) = (0usize, 0usize);
    let mut last_far = false;
    let start = Instant::now();
    let mut measure_ms = 0.0;
    for (k, (frame, truth)) in scene.frames.iter().zip(&scene.truth).enumerate() {
        tracker.update(frame, k as f64 / 25.0).map_err(|e| e.to_string())?;
        let m0 = Instant::now();
        let person = &tracker.people()[0];
        let particles = person.particles().to_vec();
        let estimates: Vec<Option<[[f32; 2]; 13]>> =
            Estimator::ALL.iter().map(|&e| person.estimate(e).map(|e| e.joints_2d)).collect();
        // Metres; in the image plane, pixels over the truth's pixels per metre.
        let (feet, ppm) = truth_px(scene, &camera, k);
        let d_min = particles
            .iter()
            .map(|p| {
                if image_plane {
                    (p.x - feet[0]).hypot(p.y - feet[1]) / ppm
                } else {
                    (p.x - truth.ground[0]).hypot(p.y - truth.ground[1])
                }
            })
            .fold(f32::INFINITY, f32::min);
        let far = d_min > 1.0;
        if far {
            run_lost += 1;
            longest = longest.max(run_lost);
        } else {
            run_lost = 0;
            r.valid_frames += 1;
        }
        last_far = far;
        let best = particles
            .iter()
            .map(|p| rmse(&tracker.pose(p).joints_2d, &truth.joints_2d))
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min);
        if best.is_finite() {
            r.best_px += best;
        }
        for (i, e) in estimates.iter().enumerate() {
            if let Some(j) = e {
                let v = rmse(j, &truth.joints_2d);
                if v.is_finite() {
                    r.estimator_px[i] += v;
                    r.estimator_frames[i] += 1;
                }
            }
        }
        measure_ms += m0.elapsed().as_secs_f64() * 1e3;
    }
    r.lost = longest >= 20 && last_far;
    r.ms = (start.elapsed().as_secs_f64() * 1e3 - measure_ms) / scene.frames.len() as f64;
    Ok(r)
}

pub fn eval_tracker(args: &[String]) -> Result<(), String> {
    let mut model_path = PathBuf::from("models/torus-v1.bin");
    let mut data = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    let mut counts: Vec<usize> = vec![20, 50, 100, 200, 500, 1000, 2000];
    let mut runs = 3usize;
    let mut frames = 100usize;
    let mut viterbi_max = 1000usize;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--model" => model_path = PathBuf::from(it.next().ok_or("--model needs a file")?),
            "--data" => data = PathBuf::from(it.next().ok_or("--data needs a folder")?),
            "--runs" => runs = number(flag, it.next())?.max(1),
            "--frames" => frames = number(flag, it.next())?.max(2),
            "--viterbi-max" => viterbi_max = number(flag, it.next())?,
            "--particles" => {
                counts = it
                    .next()
                    .ok_or("--particles needs N,N,...")?
                    .split(',')
                    .map(|s| s.trim().parse().map_err(|_| format!("--particles: `{s}` is not a count")))
                    .collect::<Result<_, _>>()?
            }
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let bytes = std::fs::read(&model_path).map_err(|e| format!("{}: {e}", model_path.display()))?;
    let model = torus_blob::from_bytes(&bytes).map_err(|e| format!("{}: {e}", model_path.display()))?;
    // The walkers' gaits: each mocap subject's own mean cycle, or without the data a synthetic gait.
    let mocap_dir = data.join("mocap");
    let cycles: Vec<(String, Vec<Pose3d>)> = if mocap_dir.is_dir() {
        let clips = mocap::load_cmu_mocap(&mocap_dir).map_err(|e| e.to_string())?;
        let mut analyses = Vec::new();
        for clip in clips.iter().filter(|c| !c.name.contains("jog")) {
            analyses
                .push((clip.subject.clone(), gait::analyse(clip, &GaitOptions::default()).map_err(|e| e.to_string())?));
        }
        gait::subject_mean_cycles(analyses.iter().map(|(s, a)| (s.as_str(), a)))
            .map_err(|e| e.to_string())?
            .into_iter()
            .map(|(s, m)| (format!("CMU subject {s}"), m.poses.iter().map(with_head_top).collect()))
            .collect()
    } else {
        vec![("synthetic gait".into(), (0..100).map(|k| walking_pose(k as f32 / 100.0, 1.75)).collect())]
    };
    let scene_options = SceneOptions { frames, ..SceneOptions::default() };
    let start = Instant::now();
    let mut rng = cascade_pose::rng::Rng::new(11);
    let mut scenes = Vec::new();
    for (i, path) in standard_paths().iter().enumerate() {
        let (who, cycle) = &cycles[i % cycles.len()];
        let body = BodyParams::sample(&mut rng);
        let scene = render_walk(cycle, &body, path, &scene_options, 100 + i as u64).map_err(|e| e.to_string())?;
        let cal = Calibration::from_doc(scene.calibration.clone()).map_err(|e| e.to_string())?;
        let camera = SceneCamera::from_calibration(&cal).map_err(|e| e.to_string())?;
        println!(
            "sequence {}: {who}, {} frames, start {:?}, heading {:.0}°",
            i + 1,
            frames,
            path.start,
            path.heading_rad.to_degrees()
        );
        scenes.push((scene, camera));
    }
    println!("rendered {} sequences in {:.1} s", scenes.len(), start.elapsed().as_secs_f32());

    // Homographic and similarity alignment in the calibrated scene, then the image-plane mode (no
    // calibration: similarity by construction).
    // (name, alignment, in the image plane).
    let modes = [
        ("homography", Alignment::Homography, false),
        ("similarity", Alignment::Similarity, false),
        ("image plane", Alignment::Similarity, true),
    ];
    // results[alignment][count] = runs over all sequences.
    let mut results: Vec<Vec<Vec<RunResult>>> = vec![vec![Vec::new(); counts.len()]; modes.len()];
    let sequences = scenes.len();
    let jobs: Vec<(usize, usize, usize, usize)> = (0..modes.len())
        .flat_map(|a| {
            (0..counts.len()).flat_map(move |c| (0..sequences).flat_map(move |s| (0..runs).map(move |r| (a, c, s, r))))
        })
        .collect();
    let out = std::sync::Mutex::new(Vec::new());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let bar = crate::progress_bar();
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| loop {
                let j = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&(a, c, s, r)) = jobs.get(j) else { break };
                let options = ParticleOptions {
                    particles: counts[c],
                    alignment: modes[a].1,
                    viterbi: counts[c] <= viterbi_max,
                    seed: 1000 + r as u64,
                    ..ParticleOptions::default()
                };
                let result = run(&model, &scenes[s].0, scenes[s].1, options, modes[a].2);
                let mut o = out.lock().unwrap_or_else(|p| p.into_inner());
                o.push(((a, c, s, r), result));
                bar("tracking", o.len(), jobs.len());
            });
        }
    });
    for ((a, c, _, _), result) in out.into_inner().unwrap_or_else(|p| p.into_inner()) {
        results[a][c].push(result?);
    }
    println!("\nLost tracks (a track is lost when the nearest particle is over 1 m from the truth for 20+ frames");
    println!("and still is at the last frame) and valid localisations (nearest particle within 1 m), {} runs of", runs);
    println!("{} sequences of {frames} frames (thesis tables 5.2-5.3, fig. 5.8a):\n", scenes.len());
    println!("(image plane: no calibration, distances in metres at the person's true scale)\n");
    println!(
        "| particles | homography: lost | valid | ms/frame | similarity: lost | valid | ms/frame | image plane: lost | valid | ms/frame |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (c, n) in counts.iter().enumerate() {
        let cell = |a: usize| {
            let rs = &results[a][c];
            let lost = rs.iter().filter(|r| r.lost).count() as f64 / rs.len().max(1) as f64;
            let valid = rs.iter().map(|r| r.valid_frames).sum::<usize>() as f64
                / rs.iter().map(|r| r.frames).sum::<usize>().max(1) as f64;
            let ms = rs.iter().map(|r| r.ms).sum::<f64>() / rs.len().max(1) as f64;
            format!("{:.1} % | {:.1} % | {:.2}", 100.0 * lost, 100.0 * valid, ms)
        };
        println!("| {n} | {} | {} | {} |", cell(0), cell(1), cell(2));
    }
    for (a, (name, _, _)) in modes.iter().enumerate() {
        println!("\n2D pose error, RMS over the 13 joints in pixels (people about 90 px tall), {name}");
        println!("(thesis table 5.4 and fig. 5.8b), mean over frames and runs:\n");
        println!("| particles | best particle | MC mean | MAP | Viterbi | Viterbi weighted |");
        println!("|---|---|---|---|---|---|");
        for (c, n) in counts.iter().enumerate() {
            let rs = &results[a][c];
            let frames: usize = rs.iter().map(|r| r.frames).sum();
            let best = rs.iter().map(|r| r.best_px).sum::<f64>() / frames.max(1) as f64;
            let mut row = format!("| {n} | {best:.2}");
            for e in 0..4 {
                let f: usize = rs.iter().map(|r| r.estimator_frames[e]).sum();
                if f == 0 {
                    row += " | -";
                } else {
                    row += &format!(" | {:.2}", rs.iter().map(|r| r.estimator_px[e]).sum::<f64>() / f as f64);
                }
            }
            println!("{row} |");
        }
    }
    println!(
        "\n(ms/frame: the filter's update alone, one thread per run, 2 runs at a time; {:.0} s in all)",
        start.elapsed().as_secs_f32()
    );
    Ok(())
}
