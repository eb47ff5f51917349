//! `train verifier`: the window verifier ([`cascade_pose::verify`]) of a cascades model, trained on
//! the people of the training set against background windows and the detector's own false
//! detections, written into a copy of the model.

use crate::classifier::{number, tud_training_photos, DataArgs};
use cascade_pose::cascade::Cascades;
use cascade_pose::detect::{DetectOptions, Detector};
use cascade_pose::image::GrayImage;
use cascade_pose::model::cascades as blob;
use cascade_pose::train::dataset::{Source, CROP_BYTES};
use cascade_pose::train::datasets::Split;
use cascade_pose::train::hard_negatives::{false_positives, load_gray, mine_around, MiningOptions};
use cascade_pose::train::rejectors::LabelledCrops;
use cascade_pose::train::verifier::{self, VerifierOptions, Windows};
use std::path::PathBuf;
use std::time::Instant;

/// The detections of `model` (default options) on `photos`.
fn detections(model: &Cascades, photos: &[GrayImage]) -> Result<Vec<Vec<cascade_pose::detect::Detection>>, String> {
    let mut d = Detector::new(model.clone(), &DetectOptions::default()).map_err(|e| e.to_string())?;
    let mut all = Vec::with_capacity(photos.len());
    for p in photos {
        let mut found = Vec::new();
        d.detect(p, &mut found).map_err(|e| e.to_string())?;
        all.push(found);
    }
    Ok(all)
}

/// Detected people over all people of `photos`, with the best detection at IoU ≥ 0.5.
fn detection_rate(found: &[Vec<cascade_pose::detect::Detection>], people: &[Vec<[f32; 4]>]) -> f32 {
    let (mut hit, mut all) = (0usize, 0usize);
    for (dets, boxes) in found.iter().zip(people) {
        for p in boxes {
            all += 1;
            hit += usize::from(dets.iter().any(|d| cascade_pose::detect::iou(&d.bbox, p) >= 0.5));
        }
    }
    hit as f32 / all.max(1) as f32
}

pub fn train_verifier(args: &[String]) -> Result<(), String> {
    let mut data = DataArgs::new();
    // The people are what matters here, not many renders of each class.
    data.options.renders_per_class = cascade_pose::train::dataset::DataOptions::default().renders_per_class;
    let mut options = VerifierOptions::default();
    let (mut input, mut out): (Option<PathBuf>, Option<PathBuf>) = (None, None);
    let mut passes = 4usize;
    // Jittered copies measured worse (held-out TUD AP 0.71 against 0.76, twice the false
    // positives on held-out backgrounds at score 0.2): off by default.
    let mut jitter = 0usize;
    let mut threads = 2usize;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        if data.take(flag, &mut it)? {
            continue;
        }
        match flag.as_str() {
            "--cascades" => input = Some(PathBuf::from(it.next().ok_or("--cascades needs a model file")?)),
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a file")?)),
            "--seed" => options.seed = number(flag, it.next())? as u64,
            "--hard-negatives" => passes = number(flag, it.next())?,
            "--threads" => threads = number(flag, it.next())?.max(1),
            "--jitter" => jitter = number(flag, it.next())?,
            "--c" => {
                options.c = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|c: &f32| c.is_finite() && *c > 0.0)
                    .ok_or("--c needs a positive number")?
            }
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let input = input.ok_or("train verifier needs --cascades FILE (the model to add a verifier to)")?;
    let out = out.ok_or("train verifier needs --out FILE")?;
    let start = Instant::now();
    let bytes = std::fs::read(&input).map_err(|e| format!("{}: {e}", input.display()))?;
    let cascades = blob::from_bytes(&bytes).map_err(|e| format!("{}: {e}", input.display()))?.without_verifier();
    let template = cascades.histogram();
    let bins = cascades.binning().bins();
    let (sources, set) = data.build()?;

    // People: every training crop with a person in it; background: the training set's windows.
    let (mut people, mut background) = (LabelledCrops::default(), LabelledCrops::default());
    let mut px = vec![0u8; CROP_BYTES];
    for e in set.entries.iter().filter(|e| e.split == Split::Train) {
        set.pixels(e, &mut px);
        match e.source {
            Source::Negative => background.push(&px, 0),
            _ => people.push(&px, 0),
        }
    }
    let mut windows = Windows::default();
    windows.push_crops(&people, true, &template, threads).map_err(|e| e.to_string())?;
    // Off-alignment copies: the pyramid steps by 1.2 and the scan by half its stride.
    let jittered = verifier::jitter_crops(&people, jitter, options.seed ^ 0x0071_77E4);
    windows.push_crops(&jittered, true, &template, threads).map_err(|e| e.to_string())?;
    windows.push_crops(&background, false, &template, threads).map_err(|e| e.to_string())?;
    println!(
        "verifier windows: {} people (rendered and real training crops, {jitter} jittered copies of each), {} background ({:.1} s)",
        people.len() * (1 + jitter),
        background.len(),
        start.elapsed().as_secs_f32()
    );

    let negatives = sources.negatives.as_ref().ok_or("the verifier needs the INRIA background images")?;
    let load = |split: Split| -> Result<Vec<_>, String> {
        negatives.split(split).map(|i| load_gray(i).map_err(|e| e.to_string())).collect()
    };
    let (train_images, test_images) = (load(Split::Train)?, load(Split::Test)?);
    let (photos, boxes) = tud_training_photos(&sources)?;
    // The cascades alone find people at a smaller box than theirs (they vote more where the
    // person overflows the window): the box scale, measured on the TUD training photos.
    let found = detections(&cascades, &photos)?;
    let scale0 = verifier::box_scale(&found, &boxes).unwrap_or(1.0);
    println!(
        "cascades alone: TUD training photos {:.3} detection rate, person height / box height {scale0:.3}; {:.2} false positives per held-out background image",
        detection_rate(&found, &boxes),
        false_positives(&cascades, &test_images, &DetectOptions::default()).map_err(|e| e.to_string())?
    );
    let mining = MiningOptions { max_windows: 4000, ..MiningOptions::default() };
    let mut current = cascades.clone();
    let mut trained = None;
    for pass in 0..=passes {
        let t = Instant::now();
        // False detections of the current detector: on person-free photos, and on the TUD photos
        // those that are none of their people (parts, wrong scales).
        let mut mined = mine_around(&current, &train_images, &[], &mining).map_err(|e| e.to_string())?.crops;
        let around = mine_around(&current, &photos, &boxes, &mining).map_err(|e| e.to_string())?.crops;
        for i in 0..around.len() {
            mined.push(around.crop(i), 0);
        }
        windows.push_crops(&mined, false, &template, threads).map_err(|e| e.to_string())?;
        let (v, report) = verifier::train(&windows, bins, &options).map_err(|e| e.to_string())?;
        let v = v.with_box_scale(scale0).map_err(|e| e.to_string())?;
        current = cascades.clone().with_verifier(v.clone()).map_err(|e| e.to_string())?;
        let fp = false_positives(&current, &test_images, &DetectOptions::default()).map_err(|e| e.to_string())?;
        println!(
            "  pass {pass}: mined {} false detections ({} on TUD photos), {} windows; held-out third: people {:.1} % and others {:.1} % above 0 ({} solver iterations{}); {fp:.2} false positives per held-out background image ({:.1} s)",
            mined.len(),
            around.len(),
            windows.len(),
            100.0 * report.true_positive_rate,
            100.0 * report.false_positive_rate,
            report.iterations,
            if report.converged { "" } else { ", not converged" },
            t.elapsed().as_secs_f32()
        );
        trained = Some(v);
    }
    let v = trained.ok_or("no pass ran")?;
    // The box scale of the verified detector (its windows are not the cascades').
    let unscaled = cascades
        .clone()
        .with_verifier(v.clone().with_box_scale(1.0).map_err(|e| e.to_string())?)
        .map_err(|e| e.to_string())?;
    let found = detections(&unscaled, &photos)?;
    let scale = verifier::box_scale(&found, &boxes).unwrap_or(1.0);
    let v = v.with_box_scale(scale).map_err(|e| e.to_string())?;
    let model = cascades.with_verifier(v).map_err(|e| e.to_string())?;
    let found = detections(&model, &photos)?;
    println!(
        "verified: TUD training photos {:.3} detection rate, box scale {scale:.3}",
        detection_rate(&found, &boxes)
    );
    let bytes = blob::to_bytes(&model).map_err(|e| e.to_string())?;
    std::fs::write(&out, &bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    let loaded = blob::from_bytes(&bytes).map_err(|e| e.to_string())?;
    println!(
        "wrote {} ({} bytes, verifier of {} weights); {:.2} false positives per held-out background image from the blob; total {:.1} s",
        out.display(),
        bytes.len(),
        loaded.verifier().map_or(0, |v| v.weights().len()),
        false_positives(&loaded, &test_images, &DetectOptions::default()).map_err(|e| e.to_string())?,
        start.elapsed().as_secs_f32()
    );
    Ok(())
}
