//! `train cascades` and `eval classes`: the pose classifier of thesis ch. 6, trained on and measured
//! against the crops of `train data` (rebuilt in memory from the same seed).

use cascade_pose::cascade::Cascades;
use cascade_pose::model::cascades as blob;
use cascade_pose::train::cascade_sheets;
use cascade_pose::train::cascades::{self, class_set, CascadeOptions, ClassSet, Group, SweepRow};
use cascade_pose::train::classes::TorusGrid;
use cascade_pose::train::dataset::{self, DataOptions, DataSources, TrainingSet};
use cascade_pose::train::datasets::{Dataset, Split};
use cascade_pose::train::hierarchy::HierarchyOptions;
use std::path::PathBuf;
use std::time::Instant;

pub(crate) fn number(flag: &str, v: Option<&String>) -> Result<usize, String> {
    v.ok_or_else(|| format!("{flag} needs a value"))?
        .parse()
        .map_err(|_| format!("{flag} needs a non-negative integer"))
}

fn list(flag: &str, v: Option<&String>) -> Result<Vec<usize>, String> {
    v.ok_or_else(|| format!("{flag} needs a value"))?
        .split(',')
        .map(|x| x.trim().parse().map_err(|_| format!("{flag} needs a comma-separated list of integers")))
        .collect()
}

/// Where the crops come from: the data folder and the options of `train data`.
pub(crate) struct DataArgs {
    pub(crate) root: PathBuf,
    pub(crate) options: DataOptions,
}

/// Rendered people per class of the data set's 192 classes for the classifier: three times the
/// `train data` default, about 210 training crops in each of the classifier's 64 classes (with
/// 16, about 75; the held-out exact-class rate went from 30.7 % to 34.4 % in one run).
pub const RENDERS_PER_CLASS: usize = 48;

impl DataArgs {
    pub(crate) fn new() -> Self {
        Self {
            root: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")),
            options: DataOptions { renders_per_class: RENDERS_PER_CLASS, ..DataOptions::default() },
        }
    }

    /// Takes a data flag; false if `flag` is not one.
    pub(crate) fn take(&mut self, flag: &str, it: &mut std::slice::Iter<'_, String>) -> Result<bool, String> {
        match flag {
            "--data" => self.root = PathBuf::from(it.next().ok_or("--data needs a folder")?),
            "--data-seed" => self.options.seed = number(flag, it.next())? as u64,
            "--renders-per-class" => self.options.renders_per_class = number(flag, it.next())?,
            _ => return Ok(false),
        }
        Ok(true)
    }

    pub(crate) fn build(&self) -> Result<(DataSources, TrainingSet), String> {
        let t = Instant::now();
        let (sources, notes) = DataSources::load(&self.root).map_err(|e| e.to_string())?;
        for n in &notes {
            eprintln!("note: {n}");
        }
        let set = dataset::build(&sources, &self.options, &crate::progress_bar()).map_err(|e| e.to_string())?;
        let leaks = dataset::split_leaks(&set);
        if !leaks.is_empty() {
            return Err(format!("{} groups are in both splits, e.g. {:?}", leaks.len(), leaks[0]));
        }
        eprintln!("training set: {} entries in {:.1} s", set.entries.len(), t.elapsed().as_secs_f32());
        Ok((sources, set))
    }
}

fn print_sweep(rows: &[SweepRow]) {
    println!(
        "{:<9} {:>5} {:>5} {:>6} {:>8} {:>8} {:>6} {:>8} {:>8} {:>9}",
        "set", "n_h", "n_c", "crops", "exact %", "neigh %", "view %", "novote %", "joint px", "ms/crop"
    );
    for r in rows {
        let m = &r.metrics;
        println!(
            "{:<9} {:>5} {:>5} {:>6} {:>8.1} {:>8.1} {:>6.1} {:>8.1} {:>8.2} {:>9.3}",
            r.set,
            r.keep,
            r.cascades,
            m.crops,
            100.0 * m.exact,
            100.0 * m.neighbour,
            100.0 * m.view,
            100.0 * m.no_vote,
            m.joint_error_px,
            r.ms_per_crop
        );
    }
}

/// The held-out sets: rendered people, real TUD people, and background windows (scored as right
/// when no class gets a vote).
fn test_sets(set: &TrainingSet, grid: &TorusGrid) -> Vec<(&'static str, ClassSet)> {
    vec![
        ("rendered", class_set(set, grid, Split::Test, Group::Rendered)),
        ("real-tud", class_set(set, grid, Split::Test, Group::Real)),
        ("backgrnd", class_set(set, grid, Split::Test, Group::Background)),
    ]
}

fn sweep(
    model: &Cascades,
    sets: &[(&'static str, ClassSet)],
    keeps: &[usize],
    counts: &[usize],
    seed: u64,
) -> Result<(), String> {
    let named: Vec<(&str, &ClassSet)> =
        sets.iter().filter(|(_, s)| !s.truth.is_empty()).map(|(n, s)| (*n, s)).collect();
    let rows = cascades::sweep(model, &named, keeps, counts, seed).map_err(|e| e.to_string())?;
    print_sweep(&rows);
    Ok(())
}

pub fn train_cascades(args: &[String]) -> Result<(), String> {
    let mut data = DataArgs::new();
    let mut options = CascadeOptions::default();
    let mut out: Option<PathBuf> = None;
    let (mut views, mut phases) = (options.grid.views(), options.grid.phases());
    let mut ship_keep = 100;
    let mut hard_passes = 0usize;
    let mut person_negatives = false;
    let mut sheets: Option<PathBuf> = None;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        if data.take(flag, &mut it)? {
            continue;
        }
        let r = &mut options.rejectors;
        match flag.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a file")?)),
            "--seed" => r.seed = number(flag, it.next())? as u64,
            "--views" => views = number(flag, it.next())?,
            "--phases" => phases = number(flag, it.next())?,
            "--candidates" => r.candidates = number(flag, it.next())?,
            "--keep" => r.keep = number(flag, it.next())?,
            "--ship-keep" => ship_keep = number(flag, it.next())?,
            "--sheets" => sheets = Some(PathBuf::from(it.next().ok_or("--sheets needs a folder")?)),
            "--per-class" => r.max_per_class = number(flag, it.next())?,
            "--background" => r.max_background = number(flag, it.next())?,
            "--hard-negatives" => hard_passes = number(flag, it.next())?,
            "--person-negatives" => person_negatives = true,
            "--cascades" => options.cascades = number(flag, it.next())?,
            "--threads" => r.threads = number(flag, it.next())?,
            "--hist-grid" => r.hist_grid_px = number(flag, it.next())?,
            "--orientations" => r.orientations = number(flag, it.next())?,
            "--max-branches" => {
                let k = number(flag, it.next())?;
                options.hierarchy = HierarchyOptions { max_branches: (k > 0).then_some(k), ..options.hierarchy };
            }
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let out = out.ok_or("train cascades needs --out FILE")?;
    options.grid = TorusGrid::new(views, phases).map_err(|e| e.to_string())?;
    let start = Instant::now();
    let (sources, set) = data.build()?;
    let mut train = class_set(&set, &options.grid, Split::Train, Group::All);
    if options.rejectors.max_background > 0 {
        train.push_background(&class_set(&set, &options.grid, Split::Train, Group::Background).crops);
    }
    let tests = test_sets(&set, &options.grid);
    println!(
        "classifier crops: {} train ({} classes, background windows included), {} rendered test, {} real test, {} background test",
        train.truth.len(),
        options.grid.len(),
        tests[0].1.truth.len(),
        tests[1].1.truth.len(),
        tests[2].1.truth.len()
    );
    let progress = crate::progress_bar();
    let mut trained = cascades::train(&train, &options, &progress).map_err(|e| e.to_string())?;
    if hard_passes > 0 {
        if options.rejectors.max_background == 0 {
            return Err("--hard-negatives needs --background N: the cascades must learn to reject".into());
        }
        let passes = Passes { count: hard_passes, around_people: person_negatives };
        trained = hard_negative_passes(&sources, trained, &mut train, &mut options, passes, &tests)?;
    }
    let h = &trained.hierarchy;
    let inner = h.nodes.iter().filter(|n| !n.children.is_empty()).count();
    println!(
        "hierarchy: {} levels, {} branches, {} inner nodes, {} under the root ({:.1} s)",
        h.levels,
        h.branches().len(),
        inner,
        h.nodes[h.root()].children.len(),
        trained.seconds.0
    );
    let best: Vec<f32> = trained.pools.iter().map(|p| p.rejectors[0].distance).collect();
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
    let kept_mean: Vec<f32> =
        trained.pools.iter().map(|p| mean(&p.rejectors.iter().map(|s| s.distance).collect::<Vec<_>>())).collect();
    println!(
        "rejectors: {} branches x {} candidates in {:.1} s; OOB ROC distance to (0,1): best per branch mean {:.3} (worst branch {:.3}), kept mean {:.3}",
        trained.pools.len(),
        options.rejectors.candidates,
        trained.seconds.1,
        mean(&best),
        best.iter().fold(0.0f32, |m, &v| m.max(v)),
        mean(&kept_mean)
    );
    let shipped = cascades::truncated(&trained.model, ship_keep, options.cascades, options.rejectors.seed ^ 0x5EED)
        .map_err(|e| e.to_string())?;
    let bytes = blob::to_bytes(&shipped).map_err(|e| e.to_string())?;
    std::fs::write(&out, &bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    let loaded = blob::from_bytes(&bytes).map_err(|e| e.to_string())?;
    println!(
        "wrote {} ({} bytes, {} rejectors, {} cascades); total training {:.1} s",
        out.display(),
        bytes.len(),
        loaded.rejector_count(),
        loaded.ensemble().len(),
        start.elapsed().as_secs_f32()
    );
    println!("held-out accuracy of the full model (f32 weights, pools of {}):", options.rejectors.keep);
    let keeps: Vec<usize> = [10, 50, 100, 400].into_iter().filter(|&k| k <= options.rejectors.keep).collect();
    sweep(&trained.model, &tests, &keeps, &[1, 10, 100, 1000], 7)?;
    println!("held-out accuracy of the written blob (8-bit weights, its stored ensemble and pools):");
    sweep(&loaded, &tests, &[ship_keep], &[1, 10, 100, options.cascades], 7)?;
    if let Some(dir) = sheets {
        let named: Vec<(&str, &ClassSet)> = tests.iter().map(|(n, s)| (*n, s)).collect();
        let paths = cascade_sheets::write(&dir, &train, &trained, &named, options.rejectors.tau, 7)
            .map_err(|e| e.to_string())?;
        println!("pictures: {}", paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "));
    }
    Ok(())
}

/// Photos in gray, and the boxes of their people.
pub(crate) type BoxedPhotos = (Vec<cascade_pose::image::GrayImage>, Vec<Vec<[f32; 4]>>);

/// The TUD training photos in gray, and the boxes of their people.
pub(crate) fn tud_training_photos(sources: &DataSources) -> Result<BoxedPhotos, String> {
    let mut people_photos: Vec<(std::path::PathBuf, Vec<[f32; 4]>)> = Vec::new();
    for p in sources.people.iter().filter(|p| p.dataset == Dataset::Tud && p.split == Split::Train) {
        let Some(b) = p.bbox else { continue };
        match people_photos.iter_mut().find(|(path, _)| *path == p.image_path) {
            Some((_, boxes)) => boxes.push(b),
            None => people_photos.push((p.image_path.clone(), vec![b])),
        }
    }
    if people_photos.is_empty() {
        return Err("no TUD training photos with boxed people (../shared/data/tud-pedestrians)".into());
    }
    let mut photos = Vec::with_capacity(people_photos.len());
    for (path, _) in &people_photos {
        let rgb = cascade_pose::train::datasets::load_rgb(path).map_err(|e| e.to_string())?;
        let rgba = image::DynamicImage::ImageRgb8(rgb).to_rgba8();
        let view = cascade_pose::image::RgbaView::new(rgba.as_raw(), rgba.width() as usize, rgba.height() as usize)
            .map_err(|e| e.to_string())?;
        let mut g = cascade_pose::image::GrayImage::default();
        g.set_from_rgba(&view);
        photos.push(g);
    }
    Ok((photos, people_photos.into_iter().map(|(_, b)| b).collect()))
}

/// How many hard-negative passes, and whether they also mine photos with people.
struct Passes {
    count: usize,
    around_people: bool,
}

/// Passes of hard-negative mining (thesis sect. 7.2): each scans the training background images with
/// the current cascades, adds the false detections to the background crops (all of them taking
/// part at every node) and retrains; prints the learning curve.
fn hard_negative_passes(
    sources: &DataSources,
    mut trained: cascades::Trained,
    train: &mut ClassSet,
    options: &mut CascadeOptions,
    passes: Passes,
    tests: &[(&'static str, ClassSet)],
) -> Result<cascades::Trained, String> {
    use cascade_pose::train::hard_negatives::{false_positives, load_gray, mine, mine_around, MiningOptions};
    let (around_people, passes) = (passes.around_people, passes.count);
    let negatives = sources.negatives.as_ref().ok_or("hard negatives need the INRIA background images")?;
    let load = |split: Split| -> Result<Vec<_>, String> {
        negatives.split(split).map(|i| load_gray(i).map_err(|e| e.to_string())).collect()
    };
    let (train_images, test_images) = (load(Split::Train)?, load(Split::Test)?);
    // The TUD training photos, with their people's boxes: --person-negatives mines them too.
    let (photos, boxes) = if around_people { tud_training_photos(sources)? } else { (Vec::new(), Vec::new()) };
    let mining = MiningOptions::default();
    let measure =
        cascade_pose::detect::DetectOptions { cascades: 100, ..cascade_pose::detect::DetectOptions::default() };
    let metrics = |t: &cascades::Trained, set: &ClassSet| -> Result<cascades::Metrics, String> {
        let hists = cascades::integrals(set, &t.model.histogram());
        let grid = TorusGrid::new(t.model.grid().0, t.model.grid().1).map_err(|e| e.to_string())?;
        cascades::evaluate(&t.model, t.model.ensemble(), 100, set, &hists, &grid).map_err(|e| e.to_string())
    };
    println!(
        "hard negatives: {} train and {} test background images; false positives per test image with 100 cascades:",
        train_images.len(),
        test_images.len()
    );
    for pass in 0..=passes {
        let t = Instant::now();
        let fp = false_positives(&trained.model, &test_images, &measure).map_err(|e| e.to_string())?;
        let (people, background) = (metrics(&trained, &tests[0].1)?, metrics(&trained, &tests[2].1)?);
        println!(
            "  pass {pass}: {fp:.2} false positives per test image; held-out background windows without a vote {:.1} %; \
             rendered people with a vote {:.1} %, exact class {:.1} % ({:.1} s)",
            100.0 * background.no_vote,
            100.0 * (1.0 - people.no_vote),
            100.0 * people.exact,
            t.elapsed().as_secs_f32()
        );
        if pass == passes {
            break;
        }
        let t = Instant::now();
        let mined = mine(&trained.model, &train_images, &mining).map_err(|e| e.to_string())?;
        train.push_background(&mined.crops);
        options.rejectors.max_background += mined.crops.len();
        let around = if photos.is_empty() {
            None
        } else {
            let around = mine_around(&trained.model, &photos, &boxes, &mining).map_err(|e| e.to_string())?;
            train.push_background(&around.crops);
            options.rejectors.max_background += around.crops.len();
            Some(around)
        };
        println!(
            "  mined {} false detections in {} windows of {} images, kept {} ({:.1} s)",
            mined.detections,
            mined.windows,
            mined.images,
            mined.crops.len(),
            t.elapsed().as_secs_f32(),
        );
        if let Some(around) = around {
            println!(
                "  and {} detections that are none of the people of {} TUD training photos (parts, wrong scales, elsewhere)",
                around.crops.len(),
                around.images
            );
        }
        println!("  retraining with up to {} background windows a node", options.rejectors.max_background);
        trained = cascades::train(train, options, &crate::progress_bar()).map_err(|e| e.to_string())?;
    }
    Ok(trained)
}

pub fn eval_classes(args: &[String]) -> Result<(), String> {
    let mut data = DataArgs::new();
    let mut model: Option<PathBuf> = None;
    let mut retrain = false;
    let mut baselines = false;
    let mut trees = 1000usize;
    let mut keeps = vec![10, 50, 100, 400];
    let mut counts = vec![1, 10, 100, 1000];
    let mut seed = 7u64;
    let mut orientations = 1usize;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        if data.take(flag, &mut it)? {
            continue;
        }
        match flag.as_str() {
            "--model" => model = Some(PathBuf::from(it.next().ok_or("--model needs a file")?)),
            "--keeps" => keeps = list(flag, it.next())?,
            "--counts" => counts = list(flag, it.next())?,
            "--seed" => seed = number(flag, it.next())? as u64,
            "--train" => retrain = true,
            "--baselines" => baselines = true,
            "--trees" => trees = number(flag, it.next())?,
            "--orientations" => orientations = number(flag, it.next())?,
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let (_, set) = data.build()?;
    let (path, model, cascade_seconds) = match (model, retrain) {
        (Some(path), false) => {
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let model = blob::from_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            (path.display().to_string(), model, None)
        }
        (None, true) => {
            let mut options = CascadeOptions::default();
            options.rejectors.orientations = orientations;
            let train = class_set(&set, &options.grid, Split::Train, Group::All);
            let t = Instant::now();
            let trained = cascades::train(&train, &options, &crate::progress_bar()).map_err(|e| e.to_string())?;
            let s = t.elapsed().as_secs_f32();
            println!("cascades trained in this run in {s:.1} s (default options, f32 weights)");
            ("cascades trained in this run".to_string(), trained.model, Some(s))
        }
        _ => return Err("eval classes needs either --model FILE or --train".into()),
    };
    let grid = TorusGrid::new(model.grid().0, model.grid().1).map_err(|e| e.to_string())?;
    let largest = model.pool_sizes().into_iter().max().unwrap_or(0);
    println!(
        "{}: {} classes ({}x{}), {} rejectors, pools of up to {largest}",
        path,
        model.classes().len(),
        grid.views(),
        grid.phases(),
        model.rejector_count()
    );
    if keeps.iter().any(|&k| k > largest) {
        println!("note: n_h above {largest} uses the whole pool");
    }
    let tests = test_sets(&set, &grid);
    sweep(&model, &tests, &keeps, &counts, seed)?;
    if baselines {
        use cascade_pose::train::baselines::{self, BaselineOptions};
        use cascade_pose::train::forest::ForestOptions;
        let train = class_set(&set, &grid, Split::Train, Group::All);
        let options = BaselineOptions {
            forest: ForestOptions { trees, ..ForestOptions::default() },
            ..BaselineOptions::default()
        };
        let named: Vec<(&str, &ClassSet)> =
            tests.iter().filter(|(_, s)| !s.truth.is_empty()).map(|(n, s)| (*n, s)).collect();
        let infos = model.classes().to_vec();
        let results = baselines::run(&train, &named, &grid, model.binning(), &infos, &options, &|m| eprintln!("{m}"))
            .map_err(|e| e.to_string())?;
        let most = counts.iter().copied().max().unwrap_or(1);
        let cascade_rows = cascades::sweep(&model, &named, &[largest], &[most], seed).map_err(|e| e.to_string())?;
        println!("baselines on dense HOG grids 4x4 + 5x5 + 7x12 (4,500 features), same crops:");
        println!(
            "{:<22} {:>9} {:<9} {:>8} {:>8} {:>6} {:>8}",
            "classifier", "train s", "set", "exact %", "neigh %", "view %", "joint px"
        );
        let cascade_name = format!("cascades n_h {largest} n_c {most}");
        let cascade_time = cascade_seconds.map_or("-".to_string(), |s| format!("{s:.1}"));
        for r in &cascade_rows {
            let m = &r.metrics;
            println!(
                "{:<22} {:>9} {:<9} {:>8.1} {:>8.1} {:>6.1} {:>8.2}",
                cascade_name,
                cascade_time,
                r.set,
                100.0 * m.exact,
                100.0 * m.neighbour,
                100.0 * m.view,
                m.joint_error_px
            );
        }
        for b in &results {
            for (set, m) in &b.metrics {
                println!(
                    "{:<22} {:>9.1} {:<9} {:>8.1} {:>8.1} {:>6.1} {:>8.2}",
                    b.name,
                    b.train_seconds,
                    set,
                    100.0 * m.exact,
                    100.0 * m.neighbour,
                    100.0 * m.view,
                    m.joint_error_px
                );
            }
        }
    }
    Ok(())
}
