//! `train torus`: the tracker's torus model ([`cascade_pose::track::torus_model`]) from the mean
//! walking cycle of the mocap subjects (thesis sect. 5.2, 5.4.1).

use crate::classifier::number;
use cascade_pose::model::torus as blob;
use cascade_pose::train::dataset::with_head_top;
use cascade_pose::train::gait::{self, GaitOptions};
use cascade_pose::train::mocap;
use cascade_pose::train::torus_regressors::{self, TorusOptions};
use std::path::PathBuf;
use std::time::Instant;

pub fn train_torus(args: &[String]) -> Result<(), String> {
    let mut options = TorusOptions::default();
    let mut data = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    let mut out: Option<PathBuf> = None;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a file")?)),
            "--data" => data = PathBuf::from(it.next().ok_or("--data needs a folder")?),
            "--views" => options.views = number(flag, it.next())?,
            "--phases" => options.phases = number(flag, it.next())?,
            "--pose-views" => options.pose_views = number(flag, it.next())?,
            "--pose-phases" => options.pose_phases = number(flag, it.next())?,
            "--landmarks" => {
                let v: Vec<usize> = it
                    .next()
                    .ok_or("--landmarks needs A,B,C")?
                    .split(',')
                    .map(|s| s.trim().parse().map_err(|_| format!("--landmarks: `{s}` is not a count")))
                    .collect::<Result<_, _>>()?;
                options.runs = v.try_into().map_err(|_| "--landmarks needs three counts A,B,C")?;
            }
            other => return Err(format!("unknown option `{other}`\n{}", crate::USAGE)),
        }
    }
    let out = out.ok_or("train torus needs --out FILE")?;
    let start = Instant::now();
    let mocap_dir = data.join("mocap");
    if !mocap_dir.is_dir() {
        return Err(format!("{} not found: the torus model is trained from the mocap walks", mocap_dir.display()));
    }
    let clips = mocap::load_cmu_mocap(&mocap_dir).map_err(|e| e.to_string())?;
    let mut analyses = Vec::new();
    for clip in clips.iter().filter(|c| !c.name.contains("jog")) {
        analyses.push((clip.subject.clone(), gait::analyse(clip, &GaitOptions::default()).map_err(|e| e.to_string())?));
    }
    let per_subject =
        gait::subject_mean_cycles(analyses.iter().map(|(s, a)| (s.as_str(), a))).map_err(|e| e.to_string())?;
    let mean = gait::mean_over_subjects(&per_subject).map_err(|e| e.to_string())?;
    let cycle: Vec<_> = mean.poses.iter().map(with_head_top).collect();
    println!(
        "mean cycle: {} samples from {} cycles of {} subjects ({:.1} s)",
        cycle.len(),
        mean.cycles,
        mean.subjects,
        start.elapsed().as_secs_f32()
    );
    println!(
        "{:<16} {:>6} {:>10} {:>16} {:>22}",
        "regressor", "sigma", "relevant", "held-out RMS cm", "between views RMS cm"
    );
    let mut report = |r: &torus_regressors::FitReport| {
        let between = r.between_views_rms_m.map_or("-".to_string(), |v| format!("{:.2}", 100.0 * v));
        println!(
            "{:<16} {:>6.2} {:>5}/{:<4} {:>16.2} {:>22}",
            r.name,
            r.sigma,
            r.relevant,
            r.points,
            100.0 * r.held_out_rms_m,
            between
        );
        eprintln!("  ({:.1} s)", start.elapsed().as_secs_f32());
    };
    let (model, _) = torus_regressors::train(&cycle, &options, &mut report).map_err(|e| e.to_string())?;
    let bytes = blob::to_bytes(&model).map_err(|e| e.to_string())?;
    // A loaded blob must be the model written.
    if blob::from_bytes(&bytes).map_err(|e| e.to_string())? != model {
        return Err("the written blob does not load back as the model".into());
    }
    std::fs::write(&out, &bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!(
        "wrote {} ({} bytes: {} landmarks, {} views) in {:.1} s",
        out.display(),
        bytes.len(),
        model.landmarks(),
        model.views().len(),
        start.elapsed().as_secs_f32()
    );
    Ok(())
}
