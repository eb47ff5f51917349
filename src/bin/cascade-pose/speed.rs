//! `bench --model`: the detector's time per frame and per stage (pyramid, histograms, cascades,
//! peaks) on image files, single-threaded.

use cascade_pose::detect::{DetectOptions, Detector};
use cascade_pose::image::{GrayImage, RgbaView};
use cascade_pose::model::cascades as blob;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `bench --model FILE IMAGES... [--frames ROUNDS] [detector options]`.
pub fn bench(args: &[String]) -> Result<(), String> {
    let mut model: Option<PathBuf> = None;
    let mut images: Vec<PathBuf> = Vec::new();
    let mut options = DetectOptions::default();
    let mut rounds = 200usize;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--model" => model = Some(PathBuf::from(it.next().ok_or("--model needs a file")?)),
            "--frames" => {
                rounds = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|&n| n > 0)
                    .ok_or("--frames needs a positive integer")?
            }
            f if crate::detection::detector_option(f, &mut it, &mut options)? => {}
            f if f.starts_with("--") => return Err(format!("unknown option `{f}`\n{}", crate::USAGE)),
            file => images.push(PathBuf::from(file)),
        }
    }
    let model = model.ok_or("bench needs --model FILE")?;
    bench_detector(&model, &images, &options, rounds)
}

/// Times `rounds` passes over `images` (after one warm-up pass) and prints the median and 90th
/// percentile ms of each stage, per image size.
fn bench_detector(model: &Path, images: &[PathBuf], options: &DetectOptions, rounds: usize) -> Result<(), String> {
    if images.is_empty() {
        return Err("bench --model needs at least one image (frames of the size to measure)".into());
    }
    let bytes = std::fs::read(model).map_err(|e| format!("{}: {e}", model.display()))?;
    let cascades = blob::from_bytes(&bytes).map_err(|e| format!("{}: {e}", model.display()))?;
    let mut frames: Vec<GrayImage> = Vec::with_capacity(images.len());
    for file in images {
        let rgba = image::open(file).map_err(|e| format!("{}: {e}", file.display()))?.to_rgba8();
        let (w, h) = (rgba.width() as usize, rgba.height() as usize);
        let view = RgbaView::new(rgba.as_raw(), w, h).map_err(|e| format!("{}: {e}", file.display()))?;
        let mut g = GrayImage::default();
        g.set_from_rgba(&view);
        frames.push(g);
    }
    let mut sizes: Vec<(usize, usize)> = frames.iter().map(|f| (f.width(), f.height())).collect();
    sizes.sort_unstable();
    sizes.dedup();
    println!(
        "cascade-pose {} bench: {} frames x {rounds} rounds, single thread; model {} (histogram grid {} px), \
         {} cascades, filter {}, stride {} px, scale step {}, {}",
        cascade_pose::VERSION,
        frames.len(),
        model.display(),
        cascades.hist_grid_px(),
        options.cascades,
        options.filter_cascades,
        options.stride_px,
        options.scale_step,
        options.online_seed.map_or("stored ensemble".to_string(), |s| format!("on-line cascades (seed {s})"))
    );
    println!(
        "{:<10} {:>16} {:>16} {:>16} {:>16} {:>16} {:>9} {:>8} {:>10} {:>7}",
        "frame",
        "pyramid ms",
        "histograms ms",
        "cascades ms",
        "peaks ms",
        "total ms",
        "windows",
        "passed",
        "blocks/win",
        "people"
    );
    let mut detector = Detector::new(cascades, options).map_err(|e| e.to_string())?;
    let mut found = Vec::with_capacity(options.max_people);
    let start = Instant::now();
    for size in sizes {
        let mut times: [Vec<f64>; 5] = Default::default();
        let (mut windows, mut passed, mut people, mut n, mut blocks) = (0usize, 0usize, 0usize, 0usize, 0usize);
        for round in 0..=rounds {
            for frame in frames.iter().filter(|f| (f.width(), f.height()) == size) {
                let s = detector
                    .detect_timed(frame, &mut found, &mut || start.elapsed().as_secs_f64() * 1e3)
                    .map_err(|e| e.to_string())?;
                if round == 0 {
                    // The warm-up pass allocates the buffers.
                    continue;
                }
                for (t, v) in times.iter_mut().zip([s.pyramid, s.histograms, s.cascades, s.peaks, s.total()]) {
                    t.push(v);
                }
                windows += detector.windows.0;
                passed += detector.windows.1;
                blocks += detector.evaluations;
                people += found.len();
                n += 1;
            }
        }
        let cell = |v: &[f64]| {
            let (p50, p90) = crate::percentiles(v);
            format!("{p50:.2} / {p90:.2}")
        };
        println!(
            "{:<10} {:>16} {:>16} {:>16} {:>16} {:>16} {:>9} {:>8} {:>10.2} {:>7.2}",
            format!("{}x{}", size.0, size.1),
            cell(&times[0]),
            cell(&times[1]),
            cell(&times[2]),
            cell(&times[3]),
            cell(&times[4]),
            windows / n.max(1),
            passed / n.max(1),
            blocks as f64 / windows.max(1) as f64,
            people as f64 / n.max(1) as f64
        );
    }
    Ok(())
}
