//! The `cascade-pose` command line. Verbs so far:
//!
//! ```text
//! cascade-pose bench [--sizes 320x240,640x480] [--frames N]   ms per frame of each HOG stage
//! cascade-pose bench --model FILE IMAGES...                       ms per frame of each detector stage
//! cascade-pose train data --out DIR [--seed N] [--data DIR] ...   the training crops (--features train)
//! cascade-pose train cascades --out FILE [--seed N] ...            the pose classifier (--features train)
//! cascade-pose train verifier --cascades IN --out FILE ...         its window verifier (--features train)
//! cascade-pose train torus --out FILE [--data DIR] ...             the tracker's torus model (--features train)
//! cascade-pose eval classes --model FILE [--data DIR] ...          its accuracy on held-out crops
//! cascade-pose eval sets --out DIR [--data DIR]                    held-out annotation files (pose-set JSON)
//! cascade-pose eval tracker [--particles N,N...] ...                the particle filter on rendered walks
//! cascade-pose eval --annotations A.json --predictions P.json      AP, detection rate, FP/image, PCK
//! cascade-pose detect IMAGES... --model FILE --json OUT.json       people and poses in images
//! cascade-pose detect --from A.json --model FILE --json OUT.json   ... in the images of an annotation file
//! cascade-pose track FRAMES... --model FILE --json OUT.json        ... over frames, with a stable id each
//! cascade-pose version
//! ```
//!

use cascade_pose::pipeline::{FrameOptions, FrameProcessor};
use std::process::ExitCode;
use std::time::Instant;

pub(crate) const USAGE: &str = "usage:
  cascade-pose bench [--sizes WxH[,WxH...]] [--frames N]
      time the HOG stages (gray, gradients + integral histograms, glyph cells) on synthetic textured
      frames; prints the median and 90th percentile ms per stage per size (default 320x240,640x480,
      200 frames)
  cascade-pose bench --model FILE IMAGES... [--frames ROUNDS] [detect's --cascades ... --border options]
      time the detector on image files, single-threaded: the median and 90th percentile ms of each
      stage (pyramid, histograms, cascades, peaks) per image size, over ROUNDS passes (default 200)
      after a warm-up pass (needs --features train for the image decoders)
  cascade-pose train data --out DIR [--seed N] [--data DIR] [--views V] [--phases P]
                          [--renders-per-class K] [--negatives TRAIN,TEST] [--clusters K] [--threads T]
      build the aligned 96x160 training crops and their pose-set manifest from ../shared/data
      (needs a build with --features train)
  cascade-pose train cascades --out FILE [--data DIR] [--seed N] [--data-seed N] [--renders-per-class K]
                              [--views V] [--phases P] [--candidates N] [--keep N] [--ship-keep N]
                              [--per-class N] [--background N] [--hard-negatives PASSES] [--person-negatives]
                              [--cascades N]
                              [--max-branches K] [--hist-grid PX] [--orientations N]
                              [--threads T] [--sheets DIR]
      train the randomized hierarchical cascades (thesis ch. 6) on the rendered and TUD training crops
      (the data set of `train data` with 48 renders per class unless --renders-per-class says otherwise),
      write the blob (pools cut to --ship-keep rejectors, 8-bit weights) and print the report and the
      held-out accuracy sweep; --background N adds up to N background windows to every node's
      negatives, so that the cascades reject windows without a person; --hard-negatives P then runs P
      passes of mining false detections on the INRIA training backgrounds and retraining, printing
      false positives per held-out background image after each; --person-negatives also mines the TUD
      training photos for detections that are none of their people (parts, wrong scales); --hist-grid puts blocks on a grid of PX
      pixels (4 by default, what the detector's fast histograms need; 1: anywhere, as cascades-v1);
      --orientations N gives the LLR maps N orientation channels (1 by default, as the thesis on MoBo)
      (needs --features train)
  cascade-pose train verifier --cascades IN --out FILE [--hard-negatives PASSES] [--c C (0.1)] [--jitter K]
                              [--seed N] [--data DIR] [--data-seed N] [--threads T]
      add a window verifier to the cascades model IN (a dense linear HOG template that re-scores the
      windows the cascades propose, and the box scale): a linear SVM on the training set's people
      (and K jittered copies of each, default 0: scaled up to 1.1 times either way, moved up to 4 px) against its background windows and the detector's false detections on the INRIA training
      backgrounds and the TUD training photos, mined again after each of PASSES (default 4) retrainings;
      prints false positives per held-out background image after each (needs --features train)
  cascade-pose train torus --out FILE [--data DIR] [--views V (8)] [--phases P (100)]
                           [--pose-views V (32)] [--pose-phases P (26)] [--landmarks A,B,C (20,24,20)]
      the tracker's torus model (thesis sect. 5.2): the mean walking cycle of the mocap walks rendered
      from V level views, each silhouette cut into A + B + C contour landmarks, and RVM regressors from
      the pose-viewpoint torus to every view's landmarks and 2D joints and to the oriented 3D pose;
      prints each regressor's kernel width, relevance vectors and held-out error (needs --features train)
  cascade-pose eval classes (--model FILE | --train) [--baselines] [--trees N] [--data DIR]
                            [--data-seed N] [--renders-per-class K] [--keeps 10,50,100,400]
                            [--counts 1,10,100,1000] [--seed N] [--orientations N]
      held-out accuracy of a cascades blob (or of cascades trained in this run, timed, with N
      orientation channels in the LLR maps) on rendered and
      real (TUD) test crops, per n_h and n_c; with --baselines, next to one-vs-all SVMs, a random
      forest and PSH trained in the same run on the same crops (needs --features train)
  cascade-pose eval tracker [--model models/torus-v1.bin] [--particles 20,50,100,200,500,1000,2000] [--runs R (3)]
                            [--frames F (100)] [--viterbi-max N (1000)] [--data DIR]
      the calibrated particle filter on six rendered walks (CMU subjects' gaits, sampled bodies) seen by a
      camera 35° down, started from the true ground point of the first frame: lost tracks, valid
      localisations and ms per frame against the number of particles for homographic and similarity
      alignment, and the 2D pose error of the best particle and of each estimator (the Viterbi ones up to
      N particles) (thesis tables 5.2-5.4) (needs --features train)
  cascade-pose eval sets --out DIR [--data DIR]
      write the held-out annotation files, pose-set JSON with absolute image paths: tud-test.json (the
      held-out TUD sequences), lsp-test.json (LSP im1001-im2000) and inria-neg-test.json (the held-out
      INRIA person-free images, for false positives per image) (needs --features train)
  cascade-pose eval --annotations A.json --predictions P.json [--min-score F]
      score predictions against annotations, both pose-set JSON, images matched by their exact `file`:
      AP@0.5 (VOC all-point), detection rate, false positives per image (also for the predictions
      scoring at least F), PCK@0.2 of the torso size and mean joint error in % of the person's height
      per joint group, and ms per image if the predictions have it (needs --features train)
  cascade-pose detect [IMAGES...] [--from A.json] --model FILE --json OUT.json [--draw DIR] [--cascades N]
                      [--filter N] [--stride PX] [--scale-step S] [--min-score F] [--max-people N] [--seed N]
                      [--max-overlap F] [--border PX] [--min-height PX]
      people in image files: boxes, scores, 13 joints, viewpoint and phase as pose-set JSON, with ms
      per image; --from adds the images of a pose-set file, in its order and with its `file` strings
      (relative ones are opened from the file's folder), so that `eval --annotations A.json` can
      score the output; --draw writes each image with its people drawn; --seed draws the cascades
      on line; --border adds PX of replicated border so that people filling the image are found;
      --min-height is the smallest person sought (32-192 px, default 96; below 96 the image is
      enlarged) (needs --features train for the image decoders; the model must be trained with
      --background)
  cascade-pose track [FRAMES...] [--from A.json] --model FILE --json OUT.json [--fps F] [detect's options]
                     [--calibration C.json [--torus FILE] [--particles N]]
      the images as consecutive frames (in the order given, at F frames per second, default 25):
      detect's output with tracking by detection (a Kalman filter per person, greedy IoU matching):
      every person has an `id`, stable while the track lasts, and the filtered box and smoothed
      joints; with --calibration C.json (the format of geometry::calibration, head points needed) the
      calibrated particle filter instead (thesis ch. 5: --particles N per person, default 500, on the
      torus model --torus FILE, default models/torus-v1.bin), started from the detections: each person
      gets an id, the Monte Carlo estimate's joints and box, θ, µ and `ground_m` (needs --features train)
  cascade-pose version";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("bench") => bench(&args[1..]),
        Some("train") => train(&args[1..]),
        Some("eval") => eval(&args[1..]),
        Some("detect") => detect(&args[1..]),
        Some("track") => track(&args[1..]),
        Some("version") => {
            println!("cascade-pose {}", cascade_pose::VERSION);
            Ok(())
        }
        Some("-h" | "--help" | "help") => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown verb `{other}`\n{USAGE}")),
        None => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("cascade-pose: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(not(feature = "train"))]
fn train(_: &[String]) -> Result<(), String> {
    Err("this build has no training tools: build with `cargo run --release --features train --bin cascade-pose`".into())
}

#[cfg(not(feature = "train"))]
fn detect(_: &[String]) -> Result<(), String> {
    Err("this build cannot decode images: build with `cargo run --release --features train --bin cascade-pose`".into())
}

#[cfg(feature = "train")]
fn detect(args: &[String]) -> Result<(), String> {
    detection::detect(args)
}

#[cfg(not(feature = "train"))]
fn track(_: &[String]) -> Result<(), String> {
    detect(&[])
}

#[cfg(feature = "train")]
fn track(args: &[String]) -> Result<(), String> {
    detection::track(args)
}

#[cfg(feature = "train")]
#[path = "cascade-pose/detect.rs"]
mod detection;

#[cfg(not(feature = "train"))]
fn eval(_: &[String]) -> Result<(), String> {
    Err("this build has no evaluation tools: build with `cargo run --release --features train --bin cascade-pose`"
        .into())
}

#[cfg(feature = "train")]
fn train(args: &[String]) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("data") => train_data(&args[1..]),
        Some("cascades") => classifier::train_cascades(&args[1..]),
        Some("verifier") => verifier::train_verifier(&args[1..]),
        Some("torus") => torus::train_torus(&args[1..]),
        Some(other) => Err(format!("unknown training verb `{other}` (known: data, cascades, verifier, torus)")),
        None => Err(USAGE.to_string()),
    }
}

#[cfg(feature = "train")]
fn eval(args: &[String]) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("classes") => classifier::eval_classes(&args[1..]),
        Some("sets") => scores::eval_sets(&args[1..]),
        Some("tracker") => tracking::eval_tracker(&args[1..]),
        Some(flag) if flag.starts_with("--") => scores::eval_scores(args),
        Some(other) => Err(format!("unknown evaluation verb `{other}` (known: classes, sets, tracker, --annotations)")),
        None => Err(USAGE.to_string()),
    }
}

#[cfg(feature = "train")]
#[path = "cascade-pose/scoring.rs"]
mod scores;

/// A progress bar on stderr, redrawn at most every 200 ms.
#[cfg(feature = "train")]
fn progress_bar() -> impl Fn(&str, usize, usize) + Sync {
    use std::io::Write;
    let last = std::sync::Mutex::new(Instant::now());
    move |stage: &str, done: usize, total: usize| {
        let mut last = last.lock().unwrap_or_else(|p| p.into_inner());
        if done == total || last.elapsed().as_millis() > 200 {
            *last = Instant::now();
            let width = 30;
            let filled = (done * width).checked_div(total).unwrap_or(width).min(width);
            eprint!("\r{stage:<16} [{}{}] {done}/{total}   ", "#".repeat(filled), " ".repeat(width - filled));
            if done == total {
                eprintln!();
            }
            let _ = std::io::stderr().flush();
        }
    }
}

#[cfg(feature = "train")]
#[path = "cascade-pose/classifier.rs"]
mod classifier;

#[cfg(feature = "train")]
#[path = "cascade-pose/verifier.rs"]
mod verifier;

#[cfg(feature = "train")]
#[path = "cascade-pose/torus.rs"]
mod torus;

#[cfg(feature = "train")]
#[path = "cascade-pose/tracking.rs"]
mod tracking;

#[cfg(feature = "train")]
fn train_data(args: &[String]) -> Result<(), String> {
    use cascade_pose::train::classes::TorusGrid;
    use cascade_pose::train::dataset::{self, DataOptions, DataSources};
    use std::path::PathBuf;

    let mut options = DataOptions::default();
    let mut out: Option<PathBuf> = None;
    let mut data = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    let (mut views, mut phases) = (options.grid.views(), options.grid.phases());
    let mut it = args.iter();
    let number = |flag: &str, v: Option<&String>| -> Result<usize, String> {
        v.ok_or_else(|| format!("{flag} needs a value"))?
            .parse()
            .map_err(|_| format!("{flag} needs a non-negative integer"))
    };
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a folder")?)),
            "--data" => data = PathBuf::from(it.next().ok_or("--data needs a folder")?),
            "--seed" => options.seed = number(flag, it.next())? as u64,
            "--views" => views = number(flag, it.next())?,
            "--phases" => phases = number(flag, it.next())?,
            "--renders-per-class" => options.renders_per_class = number(flag, it.next())?,
            "--clusters" => options.clusters = number(flag, it.next())?,
            "--threads" => options.threads = number(flag, it.next())?,
            "--negatives" => {
                let v = it.next().ok_or("--negatives needs TRAIN,TEST")?;
                let (a, b) = v.split_once(',').ok_or("--negatives needs TRAIN,TEST")?;
                options.negatives = (number(flag, Some(&a.to_string()))?, number(flag, Some(&b.to_string()))?);
            }
            other => return Err(format!("unknown option `{other}`\n{USAGE}")),
        }
    }
    let out = out.ok_or("train data needs --out DIR")?;
    options.grid = TorusGrid::new(views, phases).map_err(|e| e.to_string())?;
    let start = Instant::now();
    let (sources, notes) = DataSources::load(&data).map_err(|e| e.to_string())?;
    for n in &notes {
        eprintln!("note: {n}");
    }
    eprintln!(
        "loaded in {:.1} s: {} walk cycles, {} labelled people, {} INRIA crops, {} background images",
        start.elapsed().as_secs_f32(),
        sources.cycles.len(),
        sources.people.len(),
        sources.inria_positives.len(),
        sources.negatives.as_ref().map_or(0, |n| n.images.len()),
    );
    let progress = progress_bar();
    let set = dataset::build(&sources, &options, &progress).map_err(|e| e.to_string())?;
    dataset::write(&set, &options, &out).map_err(|e| e.to_string())?;
    let sheets = dataset::write_sheets(&set, &options, &out).map_err(|e| e.to_string())?;
    for n in &set.notes {
        eprintln!("note: {n}");
    }
    println!(
        "wrote {} entries ({} stored crops) to {} in {:.1} s",
        set.entries.len(),
        set.crops.len() / dataset::CROP_BYTES,
        out.display(),
        start.elapsed().as_secs_f32()
    );
    for ((source, split), n) in set.counts() {
        println!("  {source:<9} {split:<5} {n}");
    }
    println!("pictures: {}", sheets.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "));
    // How far rendered people are from real ones, next to how far two real data sets are from each
    // other (the baseline a domain gap should be compared with), all in the same run.
    {
        use cascade_pose::train::dataset::{Entry, Source};
        use cascade_pose::train::datasets::Dataset;
        use cascade_pose::train::domain_gap::separability;
        let side = |e: &Entry| {
            e.source == Source::Rendered
                && e.elevation_rad == Some(0.0)
                && e.torus.is_some_and(|(_, t)| (t.abs() - std::f32::consts::FRAC_PI_2).abs() < 0.5)
        };
        let is = |s: Source| move |e: &Entry| e.source == s;
        println!("linear HOG classifier telling two groups apart (held-out accuracy; 50 % = indistinguishable):");
        for (name, sep) in [
            ("rendered vs INRIA people", separability(&set, is(Source::Rendered), is(Source::Inria), options.seed)),
            (
                "rendered side views (level) vs TUD",
                separability(&set, side, is(Source::Real(Dataset::Tud)), options.seed),
            ),
            (
                "baseline, real vs real: TUD vs INRIA",
                separability(&set, is(Source::Real(Dataset::Tud)), is(Source::Inria), options.seed),
            ),
        ] {
            match sep {
                Some(s) => println!(
                    "  {name:<38} {:5.1} % (train {:5.1} %, {} + {} train / {} + {} test)",
                    100.0 * s.test_accuracy,
                    100.0 * s.train_accuracy,
                    s.train_per_group,
                    s.train_per_group,
                    s.test_per_group,
                    s.test_per_group
                ),
                None => println!("  {name:<38} not measured: a group is missing from a split"),
            }
        }
    }
    // The bottom-up class hierarchy of the rendered train crops (algorithm 6, one orientation
    // channel as the thesis used), as a first look at what the cascades will be built on.
    {
        use cascade_pose::train::dataset::Source;
        use cascade_pose::train::datasets::Split;
        use cascade_pose::train::hierarchy;
        use cascade_pose::train::llr::{ClassEdges, LlrMap, DEFAULT_TAU};
        let t = Instant::now();
        let edges = ClassEdges::from_set(&set, options.grid.len(), 1, |e| {
            (e.source == Source::Rendered && e.split == Split::Train).then_some(e.class).flatten()
        })
        .map_err(|e| e.to_string())?;
        let all: Vec<usize> = (0..options.grid.len()).collect();
        if let Some(p_all) = edges.probability(&all, DEFAULT_TAU) {
            let llr = |classes: &[usize]| {
                let p = edges.probability(classes, DEFAULT_TAU)?;
                LlrMap::new(&p, &p_all).ok().map(|m| m.value)
            };
            match hierarchy::build(options.grid.len(), llr, &hierarchy::HierarchyOptions::default()) {
                Ok(h) => println!(
                    "class hierarchy of the rendered train crops: {} levels, {} branches, {} under the root ({:.1} s)",
                    h.levels,
                    h.branches().len(),
                    h.nodes[h.root()].children.len(),
                    t.elapsed().as_secs_f32()
                ),
                Err(e) => println!("class hierarchy not built: {e}"),
            }
        }
    }
    let leaks = dataset::split_leaks(&set);
    if !leaks.is_empty() {
        return Err(format!("{} groups are in both splits, e.g. {:?}", leaks.len(), leaks[0]));
    }
    Ok(())
}

/// Parses `WxH[,WxH...]`.
fn parse_sizes(text: &str) -> Result<Vec<(usize, usize)>, String> {
    text.split(',')
        .map(|s| {
            let (w, h) = s.split_once('x').ok_or_else(|| format!("size `{s}` is not WxH"))?;
            let w = w.parse().map_err(|_| format!("width in `{s}` is not a number"))?;
            let h = h.parse().map_err(|_| format!("height in `{s}` is not a number"))?;
            cascade_pose::image::check_frame_size(w, h).map_err(|e| e.to_string())?;
            Ok((w, h))
        })
        .collect()
}

#[cfg(feature = "train")]
#[path = "cascade-pose/speed.rs"]
mod speed;

fn bench(args: &[String]) -> Result<(), String> {
    let mut sizes = vec![(320, 240), (640, 480)];
    let mut frames = 200usize;
    if args.iter().any(|a| a == "--model") {
        #[cfg(feature = "train")]
        return speed::bench(args);
        #[cfg(not(feature = "train"))]
        return Err("bench --model needs the image decoders: build with `--features train`".into());
    }
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--sizes" => sizes = parse_sizes(value()?)?,
            "--frames" => {
                frames = value()?.parse().map_err(|_| "--frames needs a positive integer".to_string())?;
                if frames == 0 {
                    return Err("--frames needs a positive integer".into());
                }
            }
            other => return Err(format!("unknown option `{other}`\n{USAGE}")),
        }
    }
    println!("cascade-pose {} bench: {frames} frames per size, single thread", cascade_pose::VERSION);
    println!("{:<10} {:>22} {:>22} {:>22} {:>22}", "frame", "gray ms (p50/p90)", "integral ms", "cells ms", "total ms");
    for (w, h) in sizes {
        let mut p = FrameProcessor::new(&FrameOptions::default()).map_err(|e| e.to_string())?;
        p.set_frame_size(w, h).map_err(|e| e.to_string())?;
        let mut times = [Vec::with_capacity(frames), Vec::with_capacity(frames), Vec::with_capacity(frames)];
        let mut seed = 0x2545_F491u32;
        for frame in 0..frames + 5 {
            // A textured frame that changes every frame (a moving ramp plus noise).
            for (i, px) in p.input_mut().chunks_exact_mut(4).enumerate() {
                seed ^= seed << 13;
                seed ^= seed >> 17;
                seed ^= seed << 5;
                let (x, y) = (i % w, i / w);
                let v = ((x * 3 + y * 5 + frame * 7) % 256) as u32 + (seed >> 28);
                let v = v.min(255) as u8;
                px.copy_from_slice(&[v, v, v, 255]);
            }
            let t0 = Instant::now();
            p.stage_gray().map_err(|e| e.to_string())?;
            let t1 = Instant::now();
            p.stage_integral();
            let t2 = Instant::now();
            p.stage_cells().map_err(|e| e.to_string())?;
            let t3 = Instant::now();
            if frame >= 5 {
                // The first frames warm caches and allocate the buffers.
                times[0].push((t1 - t0).as_secs_f64() * 1e3);
                times[1].push((t2 - t1).as_secs_f64() * 1e3);
                times[2].push((t3 - t2).as_secs_f64() * 1e3);
            }
        }
        let total: Vec<f64> = (0..frames).map(|i| times.iter().map(|t| t[i]).sum()).collect();
        let cell = |v: &[f64]| {
            let (p50, p90) = percentiles(v);
            format!("{p50:.3} / {p90:.3}")
        };
        println!(
            "{:<10} {:>22} {:>22} {:>22} {:>22}",
            format!("{w}x{h}"),
            cell(&times[0]),
            cell(&times[1]),
            cell(&times[2]),
            cell(&total)
        );
    }
    Ok(())
}

/// Median and 90th percentile.
fn percentiles(v: &[f64]) -> (f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.9))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_are_named() {
        assert_eq!(parse_sizes("320x240,8x8").unwrap(), vec![(320, 240), (8, 8)]);
        assert!(parse_sizes("320").unwrap_err().contains("not WxH"));
        assert!(parse_sizes("ax2").unwrap_err().contains("width"));
        assert!(parse_sizes("0x2").unwrap_err().contains("frame size"));
        assert!(parse_sizes("9000x2").is_err());
    }

    #[test]
    fn percentiles_of_a_known_list() {
        let v: Vec<f64> = (1..=11).map(f64::from).collect();
        assert_eq!(percentiles(&v), (6.0, 10.0));
    }
}
