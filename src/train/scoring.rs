//! Scoring predicted people against annotated ones, both as pose-set JSON ([`crate::poseset`]):
//! detection (AP@0.5, detection rate, false positives per image) and 2D pose (PCK@0.2 of the torso
//! size, mean joint error in % of the person's height), per joint group and overall.
//!
//! # Matching
//! - **Images** are matched by their `file` field, as exact strings (no path normalisation: `a/x.jpg`
//!   and `./a/x.jpg` are different images). A prediction for an image the annotations do not have is
//!   an error; an annotated image the predictions do not have counts as an image without detections.
//!   A `file` twice in one document, or an image whose size differs between the two, is an error.
//! - **Joints** are matched by name through each document's `joint_names`; only our 13 joints
//!   ([`crate::skeleton::JOINT_NAMES`]) are scored, and only those both documents name.
//! - **People**, per image: predictions in decreasing score, each to the not yet matched annotated
//!   person with the highest IoU ≥ [`MATCH_IOU`] (ties to the first listed). An annotated person
//!   without a `box` is given the tight box of its labelled joints (visibility > 0, every joint the
//!   document names); one with neither is left out of everything and counted
//!   ([`Report::without_box`]).
//! - **Ignored people** (`"ignore": true`, an extra field of an annotated person) are neither misses
//!   nor, when a prediction lands on them, false positives: a prediction that matches no other person
//!   but overlaps an ignored one by IoU ≥ [`MATCH_IOU`] is left out of every count (an ignored person
//!   may absorb several, as PASCAL VOC's `difficult` objects and COCO's crowds do). Not-ignored people
//!   are tried first.
//!
//! # Numbers
//! - **AP@0.5**: PASCAL VOC's all-point interpolated average precision (VOC 2010 onwards) over the
//!   whole set: every prediction of every image pooled and sorted by score; precision made monotone
//!   from the right, summed over the recall steps. `None` when no person is annotated.
//! - **Detection rate**: matched people / annotated people; **false positives per image**: unmatched
//!   predictions / annotated images. Both for all predictions and, if asked, for the predictions
//!   scoring at least a threshold. Matching goes in decreasing score, so the matches of the
//!   predictions above a threshold are the ones they would get alone: both come from one matching.
//! - **PCK@0.2 (torso)**: over the annotated joints (visibility > 0) of matched people, a joint is
//!   correct if the predicted one is within [`PCK_FRACTION`] x the torso size. Torso size: the
//!   annotated person's extra field `"torso"` (px) if present, else the distance from its
//!   left_shoulder to its right_hip, else from right_shoulder to left_hip; a person with none is left
//!   out of PCK and counted ([`Report::without_torso`]). "PCK of all people" counts the joints of the
//!   unmatched annotated people too, as wrong. A matched prediction without joints gets its joints
//!   wrong. Predicted joints count whatever their confidence.
//! - **Unknown sides**: an annotated person with `"sides_known": false` (TUD's legs, labelled front
//!   and back rather than left and right) is scored against the prediction as it is and with its left
//!   and right swapped, each limb on its own (the arms, shoulder to wrist; the legs, hip to ankle),
//!   keeping for each limb the assignment with the smaller summed joint error, for PCK and error.
//! - **Mean joint error** in % of the annotated person's height: its extra field `"height"` (px) if
//!   present, else the height of its box (or tight box); over the matched people's annotated joints
//!   that the prediction gives, whether or not the person has a torso size.
//! - "Overall" pools every joint of every group (not a mean of the group means).
//! - The predictions' per-image `"ms"` field, where present, is summarised as ms per image.

use std::collections::HashMap;
use std::fmt;

use serde_json::Value;

use crate::detect::iou;
use crate::error::{Error, Result};
use crate::poseset::{Person, PoseImage, PoseSet};
use crate::skeleton::{Joint, JOINT_COUNT};

/// The IoU from which a prediction matches an annotated person: PASCAL VOC's criterion.
pub const MATCH_IOU: f32 = 0.5;

/// PCK's threshold as a fraction of the torso size (PCK@0.2, as in the LSP and MPII literature).
pub const PCK_FRACTION: f32 = 0.2;

/// The joint groups scores are given for; left and right pooled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(missing_docs)] // the names say it
pub enum JointGroup {
    Head,
    Shoulders,
    Elbows,
    Wrists,
    Hips,
    Knees,
    Ankles,
}

impl JointGroup {
    /// The number of groups.
    pub const COUNT: usize = 7;

    /// Every group, head to feet; `ALL[g as usize] == g`.
    pub const ALL: [JointGroup; JointGroup::COUNT] = [
        JointGroup::Head,
        JointGroup::Shoulders,
        JointGroup::Elbows,
        JointGroup::Wrists,
        JointGroup::Hips,
        JointGroup::Knees,
        JointGroup::Ankles,
    ];

    /// The group of a joint.
    pub fn of(joint: Joint) -> JointGroup {
        match joint {
            Joint::Head => JointGroup::Head,
            Joint::LeftShoulder | Joint::RightShoulder => JointGroup::Shoulders,
            Joint::LeftElbow | Joint::RightElbow => JointGroup::Elbows,
            Joint::LeftWrist | Joint::RightWrist => JointGroup::Wrists,
            Joint::LeftHip | Joint::RightHip => JointGroup::Hips,
            Joint::LeftKnee | Joint::RightKnee => JointGroup::Knees,
            Joint::LeftAnkle | Joint::RightAnkle => JointGroup::Ankles,
        }
    }

    /// A lowercase name for tables.
    pub fn name(self) -> &'static str {
        match self {
            JointGroup::Head => "head",
            JointGroup::Shoulders => "shoulders",
            JointGroup::Elbows => "elbows",
            JointGroup::Wrists => "wrists",
            JointGroup::Hips => "hips",
            JointGroup::Knees => "knees",
            JointGroup::Ankles => "ankles",
        }
    }
}

/// A count of successes out of a count of trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ratio {
    /// Successes.
    pub hits: usize,
    /// Trials.
    pub of: usize,
}

impl Ratio {
    /// hits / of, `None` when there was no trial.
    pub fn value(&self) -> Option<f64> {
        (self.of > 0).then(|| self.hits as f64 / self.of as f64)
    }

    /// The pooled ratio of several.
    pub fn pooled(ratios: &[Ratio]) -> Ratio {
        ratios.iter().fold(Ratio::default(), |a, r| Ratio { hits: a.hits + r.hits, of: a.of + r.of })
    }
}

/// A running mean.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Mean {
    /// The sum of the values.
    pub sum: f64,
    /// How many values.
    pub count: usize,
}

impl Mean {
    /// The mean, `None` when there was no value.
    pub fn value(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum / self.count as f64)
    }

    /// The pooled mean of several.
    pub fn pooled(means: &[Mean]) -> Mean {
        means.iter().fold(Mean::default(), |a, m| Mean { sum: a.sum + m.sum, count: a.count + m.count })
    }

    fn add(&mut self, v: f64) {
        self.sum += v;
        self.count += 1;
    }
}

/// Detection counts for a set of predictions (all, or those at or above a score).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Detections {
    /// The threshold, if any: predictions scoring at least this.
    pub min_score: Option<f32>,
    /// The predictions counted.
    pub predictions: usize,
    /// Those that matched an annotated person (true positives; one per person at most).
    pub matched: usize,
    /// Those that matched nobody (false positives).
    pub false_positives: usize,
    /// Those left out because they landed on an ignored person only.
    pub on_ignored: usize,
}

/// Every number of one scoring run; see the module docs for the definitions. Printed as a table by
/// its `Display`.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Annotated images.
    pub images: usize,
    /// Annotated images the predictions do not list (scored as having no detections).
    pub images_without_predictions: usize,
    /// Annotated people scored (not ignored, with a box or a labelled joint).
    pub people: usize,
    /// Annotated people marked `"ignore": true`.
    pub ignored: usize,
    /// Annotated people left out: no box and no labelled joint.
    pub without_box: usize,
    /// AP@0.5 over all predictions; `None` when no person is annotated.
    pub average_precision: Option<f64>,
    /// Counts over all predictions.
    pub all: Detections,
    /// Counts over the predictions at or above the threshold asked for.
    pub thresholded: Option<Detections>,
    /// Our joints named in both documents, in joint order.
    pub joints_scored: Vec<Joint>,
    /// PCK over the matched people, per [`JointGroup`] (index `g as usize`).
    pub pck_found: [Ratio; JointGroup::COUNT],
    /// PCK over all annotated people, the unmatched ones' joints counting as wrong.
    pub pck_all: [Ratio; JointGroup::COUNT],
    /// Mean joint error of the matched people in % of their height, per [`JointGroup`].
    pub error_pct: [Mean; JointGroup::COUNT],
    /// Annotated people (not ignored, boxed) without a torso size, left out of PCK.
    pub without_torso: usize,
    /// Of those, the ones a prediction matched.
    pub without_torso_found: usize,
    /// Matched people whose height is not positive, left out of the mean error.
    pub without_height: usize,
    /// The predictions' per-image `ms` values: mean, median and how many images had one.
    pub ms_per_image: Option<(f64, f64, usize)>,
}

impl Report {
    /// Matched / annotated people for the counts `d`; `None` when no person is annotated.
    pub fn detection_rate(&self, d: &Detections) -> Option<f64> {
        Ratio { hits: d.matched, of: self.people }.value()
    }

    /// False positives per annotated image for the counts `d`; `None` without images.
    pub fn false_positives_per_image(&self, d: &Detections) -> Option<f64> {
        (self.images > 0).then(|| d.false_positives as f64 / self.images as f64)
    }
}

/// How a prediction fared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Matched,
    FalsePositive,
    OnIgnored,
}

/// One annotated person being matched.
struct Truth<'a> {
    person: &'a Person,
    bbox: [f32; 4],
    ignore: bool,
    matched: Option<&'a Person>,
    at: String,
}

/// Scores `predictions` against `annotations` (module docs); with `min_score`, also the counts of the
/// predictions scoring at least that.
///
/// # Errors
/// [`Error::PoseSet`] naming the image (and person) for: a document that breaks the schema, a `file`
/// twice in a document, a prediction for an image not in the annotations, an image whose width or
/// height differ between the two, a prediction without a box or a score, an annotated `"torso"` or
/// `"height"` that is not a positive number, an `"ignore"` that is not true or false.
/// [`Error::InvalidOption`] for a non-finite `min_score`.
pub fn score(annotations: &PoseSet, predictions: &PoseSet, min_score: Option<f32>) -> Result<Report> {
    annotations.validate().map_err(|e| context("annotations", e))?;
    predictions.validate().map_err(|e| context("predictions", e))?;
    if let Some(s) = min_score.filter(|s| !s.is_finite()) {
        return Err(Error::InvalidOption { name: "min_score", value: s.to_string(), expected: "a finite number" });
    }
    let by_file = index_by_file(annotations, "annotations")?;
    // The predictions of each annotated image.
    let mut predicted: Vec<Option<&PoseImage>> = vec![None; annotations.images.len()];
    index_by_file(predictions, "predictions")?;
    for image in &predictions.images {
        let Some(&i) = by_file.get(image.file.as_str()) else {
            return Err(pose_error(
                format!("predictions, image `{}`", image.file),
                "is not in the annotations (images are matched by their exact `file` string)".into(),
            ));
        };
        let truth = &annotations.images[i];
        if (truth.width, truth.height) != (image.width, image.height) {
            return Err(pose_error(
                format!("predictions, image `{}`", image.file),
                format!("is {}x{} but {}x{} in the annotations", image.width, image.height, truth.width, truth.height),
            ));
        }
        predicted[i] = Some(image);
    }

    let ann_joints = annotations.joint_indices();
    let pred_joints = predictions.joint_indices();
    let joints_scored: Vec<Joint> = Joint::ALL
        .into_iter()
        .filter(|j| ann_joints[j.index()].is_some() && pred_joints[j.index()].is_some())
        .collect();

    let mut report = Report {
        images: annotations.images.len(),
        images_without_predictions: predicted.iter().filter(|p| p.is_none()).count(),
        people: 0,
        ignored: 0,
        without_box: 0,
        average_precision: None,
        all: Detections::default(),
        thresholded: min_score.map(|s| Detections { min_score: Some(s), ..Detections::default() }),
        joints_scored,
        pck_found: [Ratio::default(); JointGroup::COUNT],
        pck_all: [Ratio::default(); JointGroup::COUNT],
        error_pct: [Mean::default(); JointGroup::COUNT],
        without_torso: 0,
        without_torso_found: 0,
        without_height: 0,
        ms_per_image: ms_summary(predictions),
    };
    // (score, matched) of every prediction not left out, for the precision-recall curve.
    let mut ranking: Vec<(f32, bool)> = Vec::new();
    for (image, predicted) in annotations.images.iter().zip(&predicted) {
        let mut truths = Vec::with_capacity(image.people.len());
        for (p, person) in image.people.iter().enumerate() {
            let at = format!("annotations, image `{}`, person {p}", image.file);
            let ignore = bool_field(person, "ignore", &at)?.unwrap_or(false);
            let Some(bbox) = person.bbox.or_else(|| tight_box(person)) else {
                report.without_box += 1;
                continue;
            };
            if ignore {
                report.ignored += 1;
            } else {
                report.people += 1;
            }
            truths.push(Truth { person, bbox, ignore, matched: None, at });
        }
        let mut people: Vec<(usize, &Person)> = predicted.map_or(&[][..], |p| &p.people).iter().enumerate().collect();
        for &(p, person) in &people {
            let at = || format!("predictions, image `{}`, person {p}", image.file);
            if person.bbox.is_none() {
                return Err(pose_error(at(), "has no box".into()));
            }
            if person.score.is_none() {
                return Err(pose_error(at(), "has no score".into()));
            }
        }
        people.sort_by(|a, b| score_of(b.1).total_cmp(&score_of(a.1)));
        for (_, person) in people {
            let outcome = match_one(&mut truths, person);
            let s = score_of(person);
            let counts = std::iter::once(&mut report.all)
                .chain(report.thresholded.as_mut().filter(|t| t.min_score.is_some_and(|m| s >= m)));
            for d in counts {
                d.predictions += 1;
                match outcome {
                    Outcome::Matched => d.matched += 1,
                    Outcome::FalsePositive => d.false_positives += 1,
                    Outcome::OnIgnored => d.on_ignored += 1,
                }
            }
            if outcome != Outcome::OnIgnored {
                ranking.push((s, outcome == Outcome::Matched));
            }
        }
        for truth in truths.iter().filter(|t| !t.ignore) {
            tally_pose(&mut report, truth, &ann_joints, &pred_joints)?;
        }
    }
    report.average_precision = average_precision(&mut ranking, report.people);
    Ok(report)
}

/// PASCAL VOC's all-point interpolated AP of `(score, matched)` pairs with `positives` annotated
/// people; sorts `ranking` by decreasing score (stable, so ties keep their order).
fn average_precision(ranking: &mut [(f32, bool)], positives: usize) -> Option<f64> {
    if positives == 0 {
        return None;
    }
    ranking.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut matched = 0usize;
    let mut points: Vec<(f64, f64)> = Vec::with_capacity(ranking.len()); // (recall, precision)
    for (rank, &(_, hit)) in ranking.iter().enumerate() {
        matched += usize::from(hit);
        points.push((matched as f64 / positives as f64, matched as f64 / (rank + 1) as f64));
    }
    // Precision made monotone: at each rank, the best precision at this recall or beyond.
    let mut best = 0.0f64;
    for point in points.iter_mut().rev() {
        best = best.max(point.1);
        point.1 = best;
    }
    let mut previous_recall = 0.0;
    let mut ap = 0.0;
    for (recall, precision) in points {
        ap += (recall - previous_recall) * precision;
        previous_recall = recall;
    }
    Some(ap)
}

/// Matches one prediction (module docs) and marks the person it matched.
fn match_one<'a>(truths: &mut [Truth<'a>], prediction: &'a Person) -> Outcome {
    let Some(bbox) = prediction.bbox else { return Outcome::FalsePositive };
    let best = |ignored: bool, truths: &[Truth<'_>]| {
        let mut best: Option<(usize, f32)> = None;
        for (i, t) in truths.iter().enumerate() {
            if t.ignore != ignored || (!ignored && t.matched.is_some()) {
                continue;
            }
            let overlap = iou(&bbox, &t.bbox);
            if overlap >= MATCH_IOU && best.is_none_or(|(_, b)| overlap > b) {
                best = Some((i, overlap));
            }
        }
        best.map(|(i, _)| i)
    };
    if let Some(i) = best(false, truths) {
        truths[i].matched = Some(prediction);
        Outcome::Matched
    } else if best(true, truths).is_some() {
        Outcome::OnIgnored
    } else {
        Outcome::FalsePositive
    }
}

/// Adds one annotated person's joints to the PCK and error tallies.
fn tally_pose(
    report: &mut Report,
    truth: &Truth<'_>,
    ann_joints: &[Option<usize>; JOINT_COUNT],
    pred_joints: &[Option<usize>; JOINT_COUNT],
) -> Result<()> {
    let person = truth.person;
    let labelled = |j: Joint| {
        let [x, y, v] = *person.joints.get(ann_joints[j.index()]?)?;
        (v > 0.0).then_some([x, y])
    };
    let torso = match positive_field(person, "torso", &truth.at)? {
        Some(t) => Some(t),
        None => [(Joint::LeftShoulder, Joint::RightHip), (Joint::RightShoulder, Joint::LeftHip)]
            .into_iter()
            .find_map(|(a, b)| Some(distance(labelled(a)?, labelled(b)?)))
            .filter(|&t| t > 0.0),
    };
    let height = match positive_field(person, "height", &truth.at)? {
        Some(h) => Some(h),
        None => Some(truth.bbox[3] - truth.bbox[1]).filter(|&h| h > 0.0),
    };
    if torso.is_none() {
        report.without_torso += 1;
        report.without_torso_found += usize::from(truth.matched.is_some());
    }
    if truth.matched.is_some() && height.is_none() {
        report.without_height += 1;
    }
    // The error of each scored joint, the prediction's sides swapped or not.
    let errors = |swapped: bool| -> Vec<Option<f32>> {
        report
            .joints_scored
            .iter()
            .map(|&j| {
                let from = if swapped { j.mirror() } else { j };
                let [x, y, _] = *truth.matched?.joints.get(pred_joints[from.index()]?)?;
                Some(distance(labelled(j)?, [x, y]))
            })
            .collect()
    };
    let mut chosen = errors(false);
    if bool_field(person, "sides_known", &truth.at)? == Some(false) {
        let swapped = errors(true);
        // Per limb (arms, legs): the summed error of its scored joints.
        let limb_sum = |e: &[Option<f32>], limb: u8| -> f32 {
            report.joints_scored.iter().zip(e).filter(|(&j, _)| limb_of(j) == limb).filter_map(|(_, e)| *e).sum()
        };
        for limb in [ARMS, LEGS] {
            if limb_sum(&swapped, limb) < limb_sum(&chosen, limb) {
                for (k, &j) in report.joints_scored.iter().enumerate() {
                    if limb_of(j) == limb {
                        chosen[k] = swapped[k];
                    }
                }
            }
        }
    }
    for (&j, error) in report.joints_scored.iter().zip(chosen) {
        if labelled(j).is_none() {
            continue;
        }
        let g = JointGroup::of(j) as usize;
        if let Some(t) = torso {
            let hit = usize::from(error.is_some_and(|e| e <= PCK_FRACTION * t));
            report.pck_all[g].of += 1;
            report.pck_all[g].hits += hit;
            if truth.matched.is_some() {
                report.pck_found[g].of += 1;
                report.pck_found[g].hits += hit;
            }
        }
        if let (Some(e), Some(h)) = (error, height) {
            report.error_pct[g].add(100.0 * f64::from(e) / f64::from(h));
        }
    }
    Ok(())
}

const ARMS: u8 = 1;
const LEGS: u8 = 2;

/// The limb whose sides are swapped together: the head none (0), shoulders to wrists, hips to ankles.
fn limb_of(j: Joint) -> u8 {
    match JointGroup::of(j) {
        JointGroup::Head => 0,
        JointGroup::Shoulders | JointGroup::Elbows | JointGroup::Wrists => ARMS,
        JointGroup::Hips | JointGroup::Knees | JointGroup::Ankles => LEGS,
    }
}

/// An annotated person's extra flag `name`: `None` if absent, an error unless true or false.
fn bool_field(person: &Person, name: &str, at: &str) -> Result<Option<bool>> {
    match person.extra.get(name) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Bool(b)) => Ok(Some(*b)),
        Some(other) => Err(pose_error(at.to_string(), format!("`{name}` is {other}, not true or false"))),
    }
}

/// An annotated person's extra number `name`: `None` if absent, an error unless positive and finite.
fn positive_field(person: &Person, name: &str, at: &str) -> Result<Option<f32>> {
    match person.extra.get(name) {
        None | Some(Value::Null) => Ok(None),
        Some(v) => match v.as_f64() {
            Some(x) if x.is_finite() && x > 0.0 => Ok(Some(x as f32)),
            _ => Err(pose_error(at.to_string(), format!("`{name}` is {v}, not a positive number of pixels"))),
        },
    }
}

/// The tight box of a person's labelled joints (visibility > 0), if it has any.
fn tight_box(person: &Person) -> Option<[f32; 4]> {
    person.joints.iter().filter(|j| j[2] > 0.0).fold(None, |b, &[x, y, _]| {
        Some(match b {
            None => [x, y, x, y],
            Some([x1, y1, x2, y2]) => [x1.min(x), y1.min(y), x2.max(x), y2.max(y)],
        })
    })
}

fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A prediction's score; checked present before use.
fn score_of(person: &Person) -> f32 {
    person.score.unwrap_or(f32::NEG_INFINITY)
}

/// The index of every image by `file`, refusing duplicates.
fn index_by_file<'a>(set: &'a PoseSet, which: &str) -> Result<HashMap<&'a str, usize>> {
    let mut by_file = HashMap::with_capacity(set.images.len());
    for (i, image) in set.images.iter().enumerate() {
        if by_file.insert(image.file.as_str(), i).is_some() {
            return Err(pose_error(format!("{which}, image `{}`", image.file), "appears twice".into()));
        }
    }
    Ok(by_file)
}

/// Mean, median and count of the images' numeric `ms` fields.
fn ms_summary(set: &PoseSet) -> Option<(f64, f64, usize)> {
    let mut ms: Vec<f64> =
        set.images.iter().filter_map(|i| i.extra.get("ms").and_then(Value::as_f64)).filter(|v| v.is_finite()).collect();
    if ms.is_empty() {
        return None;
    }
    ms.sort_by(f64::total_cmp);
    let n = ms.len();
    let median = if n % 2 == 1 { ms[n / 2] } else { (ms[n / 2 - 1] + ms[n / 2]) / 2.0 };
    Some((ms.iter().sum::<f64>() / n as f64, median, n))
}

fn pose_error(what: String, reason: String) -> Error {
    Error::PoseSet { what, reason }
}

/// Prefixes the document to a schema error.
fn context(which: &str, e: Error) -> Error {
    match e {
        Error::PoseSet { what, reason } => Error::PoseSet { what: format!("{which}, {what}"), reason },
        other => other,
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let opt = |v: Option<f64>, digits: usize| v.map_or("n/a".to_string(), |v| format!("{v:.digits$}"));
        writeln!(f, "{:<28}{} ({} without predictions)", "images", self.images, self.images_without_predictions)?;
        write!(f, "{:<28}{} ({} ignored", "annotated people", self.people, self.ignored)?;
        if self.without_box > 0 {
            write!(f, ", {} left out: no box and no labelled joint", self.without_box)?;
        }
        writeln!(f, ")")?;
        if let Some((mean, median, n)) = self.ms_per_image {
            writeln!(f, "{:<28}mean {mean:.1}, median {median:.1} ({n} images)", "ms per image")?;
        }
        writeln!(f, "{:<28}{}", "AP@0.5 (VOC all-point)", opt(self.average_precision, 3))?;
        writeln!(f)?;
        let columns: Vec<&Detections> = std::iter::once(&self.all).chain(&self.thresholded).collect();
        // Cells padded to 24 characters, the line's trailing blanks cut.
        let row = |f: &mut fmt::Formatter<'_>, name: &str, cell: &dyn Fn(&Detections) -> String| {
            let cells: String = columns.iter().map(|d| format!("{:<24}", cell(d))).collect();
            writeln!(f, "{}", format!("{name:<28}{cells}").trim_end())
        };
        row(f, "", &|d| d.min_score.map_or("all predictions".to_string(), |s| format!("score >= {s}")))?;
        row(f, "predictions", &|d| d.predictions.to_string())?;
        row(f, "detection rate", &|d| format!("{} ({}/{})", opt(self.detection_rate(d), 3), d.matched, self.people))?;
        row(f, "false positives per image", &|d| {
            format!("{} ({})", opt(self.false_positives_per_image(d), 3), d.false_positives)
        })?;
        if self.ignored > 0 {
            row(f, "on ignored people only", &|d| d.on_ignored.to_string())?;
        }
        writeln!(f)?;
        if self.joints_scored.is_empty() {
            return writeln!(f, "pose: not scored, the two documents name none of the same joints");
        }
        let (found, all) = (Ratio::pooled(&self.pck_found), Ratio::pooled(&self.pck_all));
        let error = Mean::pooled(&self.error_pct);
        if all.of == 0 && error.count == 0 {
            return writeln!(f, "pose: not scored, no annotated joint to score");
        }
        writeln!(
            f,
            "pose: PCK@{PCK_FRACTION} of the torso size, mean joint error in % of the person's height; \
             {} joints named in both documents",
            self.joints_scored.len()
        )?;
        if self.without_torso > 0 {
            writeln!(
                f,
                "  {} annotated people ({} of them matched) have no torso size and are left out of PCK",
                self.without_torso, self.without_torso_found
            )?;
        }
        if self.without_height > 0 {
            writeln!(f, "  {} matched people have no height and are left out of the error", self.without_height)?;
        }
        writeln!(f, "{:<12}{:<24}{:<24}error % (joints)", "group", "PCK found people", "PCK all people")?;
        let line = |f: &mut fmt::Formatter<'_>, name: &str, found: Ratio, all: Ratio, error: Mean| {
            if found.of == 0 && all.of == 0 && error.count == 0 {
                return Ok(());
            }
            let found = format!("{} ({}/{})", opt(found.value(), 3), found.hits, found.of);
            let all = format!("{} ({}/{})", opt(all.value(), 3), all.hits, all.of);
            writeln!(f, "{name:<12}{found:<24}{all:<24}{} ({})", opt(error.value(), 1), error.count)
        };
        for g in JointGroup::ALL {
            let i = g as usize;
            line(f, g.name(), self.pck_found[i], self.pck_all[i], self.error_pct[i])?;
        }
        line(f, "overall", found, all, error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Map};

    /// A person standing in the box [x, 0, x + 40, 100]: our 13 joints at fixed places.
    fn pose(x: f32) -> Vec<[f32; 3]> {
        let at = [
            [20.0, 0.0],  // head
            [30.0, 20.0], // left shoulder (the person faces the camera)
            [10.0, 20.0],
            [32.0, 40.0],
            [8.0, 40.0],
            [34.0, 55.0],
            [6.0, 55.0],
            [26.0, 50.0], // left hip
            [14.0, 50.0],
            [27.0, 75.0],
            [13.0, 75.0],
            [28.0, 100.0],
            [12.0, 100.0],
        ];
        at.iter().map(|&[a, b]| [x + a, b, 2.0]).collect()
    }

    fn person(bbox: Option<[f32; 4]>, score: Option<f32>, joints: Vec<[f32; 3]>) -> Person {
        Person { bbox, score, joints, extra: Map::new() }
    }

    fn truth(x: f32) -> Person {
        person(Some([x, 0.0, x + 40.0, 100.0]), None, pose(x))
    }

    fn guess(x: f32, score: f32) -> Person {
        person(Some([x, 0.0, x + 40.0, 100.0]), Some(score), pose(x).iter().map(|j| [j[0], j[1], 0.9]).collect())
    }

    fn image(file: &str, people: Vec<Person>) -> PoseImage {
        PoseImage { file: file.into(), width: 640, height: 480, people, extra: Map::new() }
    }

    fn set(images: Vec<PoseImage>) -> PoseSet {
        PoseSet { images, ..PoseSet::new() }
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn perfect_predictions_score_perfectly() {
        let ann = set(vec![image("a.jpg", vec![truth(0.0), truth(100.0)]), image("b.jpg", vec![truth(300.0)])]);
        let pred = set(vec![
            image("a.jpg", vec![guess(100.0, 0.8), guess(0.0, 0.9)]),
            image("b.jpg", vec![guess(300.0, 0.7)]),
        ]);
        let r = score(&ann, &pred, None).unwrap();
        assert_eq!(r.people, 3);
        assert!(close(r.average_precision, 1.0), "{r:?}");
        assert!(close(r.detection_rate(&r.all), 1.0));
        assert_eq!(r.all.false_positives, 0);
        assert!(close(r.false_positives_per_image(&r.all), 0.0));
        assert_eq!(r.joints_scored.len(), 13);
        let found = Ratio::pooled(&r.pck_found);
        assert_eq!(found, Ratio { hits: 39, of: 39 });
        assert_eq!(Ratio::pooled(&r.pck_all), found);
        assert!(close(Mean::pooled(&r.error_pct).value(), 0.0));
        assert_eq!(r.pck_found[JointGroup::Head as usize], Ratio { hits: 3, of: 3 });
        assert_eq!(r.pck_found[JointGroup::Wrists as usize], Ratio { hits: 6, of: 6 });
        // The table prints.
        let text = r.to_string();
        assert!(text.contains("AP@0.5") && text.contains("overall") && text.contains("1.000 (39/39)"), "{text}");
    }

    #[test]
    fn a_box_shifted_below_iou_half_is_a_false_positive_and_a_miss() {
        let ann = set(vec![image("a.jpg", vec![truth(0.0)])]);
        // Shifted by 14 px of a 40 px wide box: IoU = 26 / 54 < 0.5. By 13: 27 / 53 > 0.5.
        let r = score(&ann, &set(vec![image("a.jpg", vec![guess(14.0, 0.9)])]), None).unwrap();
        assert_eq!((r.all.matched, r.all.false_positives), (0, 1));
        assert!(close(r.average_precision, 0.0));
        assert!(close(r.detection_rate(&r.all), 0.0));
        assert!(close(r.false_positives_per_image(&r.all), 1.0));
        // The miss counts in PCK of all people, not in PCK of found people.
        assert_eq!(Ratio::pooled(&r.pck_found).of, 0);
        assert_eq!(Ratio::pooled(&r.pck_all), Ratio { hits: 0, of: 13 });
        let r = score(&ann, &set(vec![image("a.jpg", vec![guess(13.0, 0.9)])]), None).unwrap();
        assert_eq!((r.all.matched, r.all.false_positives), (1, 0));
    }

    #[test]
    fn average_precision_is_all_point_interpolated_over_pooled_images() {
        // Ranked over both images: TP (0.9, a), FP (0.8, b), TP (0.7, b); 2 people. Precision 1, 1/2,
        // 2/3 at recall 1/2, 1/2, 1: AP = 1/2 · 1 + 1/2 · 2/3 = 0.8333 (11-point would be 0.8485).
        let ann = set(vec![image("a.jpg", vec![truth(0.0)]), image("b.jpg", vec![truth(200.0)])]);
        let pred = set(vec![
            image("a.jpg", vec![guess(0.0, 0.9)]),
            image("b.jpg", vec![guess(400.0, 0.8), guess(200.0, 0.7)]),
        ]);
        let r = score(&ann, &pred, None).unwrap();
        assert!(close(r.average_precision, 0.5 + 0.5 * 2.0 / 3.0), "{:?}", r.average_precision);
        // FP, TP, FP, TP: precision 0, 1/2, 1/3, 1/2; monotone from the right 1/2 at both recall steps.
        let pred = set(vec![
            image("a.jpg", vec![guess(0.0, 0.7), guess(500.0, 0.6)]),
            image("b.jpg", vec![guess(400.0, 0.8), guess(200.0, 0.5)]),
        ]);
        let r = score(&ann, &pred, None).unwrap();
        assert!(close(r.average_precision, 0.5), "{:?}", r.average_precision);
        // TP, FP, FP, TP, TP with 3 people: precision 1, 1/2, 3/5 at the recall steps, made monotone
        // 1, 3/5, 3/5: AP = (1 + 0.6 + 0.6) / 3 = 0.7333 (without the envelope 0.7, 11-point 0.7455).
        let ann = set(vec![image("a.jpg", vec![truth(0.0), truth(100.0), truth(200.0)])]);
        let pred = set(vec![image(
            "a.jpg",
            vec![guess(0.0, 0.9), guess(400.0, 0.8), guess(500.0, 0.7), guess(100.0, 0.6), guess(200.0, 0.5)],
        )]);
        let r = score(&ann, &pred, None).unwrap();
        assert!(close(r.average_precision, 2.2 / 3.0), "{:?}", r.average_precision);
        let ann = set(vec![image("a.jpg", vec![truth(0.0)]), image("b.jpg", vec![truth(200.0)])]);
        // A second prediction on a matched person is a false positive (a duplicate).
        let pred = set(vec![image("a.jpg", vec![guess(0.0, 0.9), guess(2.0, 0.95)])]);
        let r = score(&ann, &pred, None).unwrap();
        assert_eq!((r.all.matched, r.all.false_positives), (1, 1));
        assert_eq!(r.images_without_predictions, 1);
        assert!(close(r.detection_rate(&r.all), 0.5));
        // The higher-scored duplicate took the person: its joints are 2 px off.
        assert!(Mean::pooled(&r.error_pct).value().is_some_and(|e| (e - 2.0).abs() < 1e-6));
    }

    #[test]
    fn a_threshold_counts_the_predictions_at_or_above_it() {
        let ann = set(vec![image("a.jpg", vec![truth(0.0), truth(100.0)])]);
        let pred = set(vec![image("a.jpg", vec![guess(0.0, 0.9), guess(300.0, 0.5), guess(100.0, 0.3)])]);
        let r = score(&ann, &pred, Some(0.5)).unwrap();
        let t = r.thresholded.unwrap();
        assert_eq!((t.predictions, t.matched, t.false_positives), (2, 1, 1));
        assert_eq!((r.all.predictions, r.all.matched, r.all.false_positives), (3, 2, 1));
        assert!(close(r.detection_rate(&t), 0.5));
        assert!(r.to_string().contains("score >= 0.5"));
        assert!(score(&ann, &pred, Some(f32::NAN)).is_err());
    }

    #[test]
    fn pck_counts_an_error_of_exactly_a_fifth_of_the_torso_as_correct() {
        let mut t = truth(0.0);
        t.extra.insert("torso".into(), json!(40.0)); // threshold 8 px
        let ann = set(vec![image("a.jpg", vec![t])]);
        let shifted = |dx: f32| {
            let mut g = guess(0.0, 0.9);
            g.joints[Joint::LeftKnee.index()][0] += dx;
            set(vec![image("a.jpg", vec![g])])
        };
        let knees = JointGroup::Knees as usize;
        let r = score(&ann, &shifted(8.0), None).unwrap();
        assert_eq!(r.pck_found[knees], Ratio { hits: 2, of: 2 });
        let r = score(&ann, &shifted(8.1), None).unwrap();
        assert_eq!(r.pck_found[knees], Ratio { hits: 1, of: 2 });
        assert_eq!(Ratio::pooled(&r.pck_found), Ratio { hits: 12, of: 13 });
        // The error is in % of the box height (100 px): 8.1 px over 2 knee joints.
        assert!(r.error_pct[knees].value().is_some_and(|e| (e - 4.05).abs() < 1e-4));
        // Without "torso", the size is |left_shoulder - right_hip| = |(30, 20) - (14, 50)| = 34 px:
        // 6.8 px is the boundary: 6.7 px is in, 6.9 px out.
        let ann = set(vec![image("a.jpg", vec![truth(0.0)])]);
        assert_eq!(score(&ann, &shifted(6.7), None).unwrap().pck_found[knees].hits, 2);
        assert_eq!(score(&ann, &shifted(6.9), None).unwrap().pck_found[knees].hits, 1);
    }

    #[test]
    fn joints_are_matched_by_name_across_orders_and_subsets() {
        // The annotations name 4 joints, in another order than ours.
        let names = ["right_ankle", "head", "left_hip", "right_shoulder"];
        let full = pose(0.0);
        let mut t = person(
            Some([0.0, 0.0, 40.0, 100.0]),
            None,
            names.iter().map(|n| full[Joint::from_name(n).unwrap().index()]).collect(),
        );
        t.extra.insert("torso".into(), json!(30.0));
        let ann = PoseSet { joint_names: names.map(String::from).to_vec(), ..set(vec![image("a.jpg", vec![t])]) };
        let mut g = guess(0.0, 0.9);
        g.joints[Joint::RightAnkle.index()][1] += 20.0; // wrong
        let pred = set(vec![image("a.jpg", vec![g])]);
        let r = score(&ann, &pred, None).unwrap();
        assert_eq!(r.joints_scored, vec![Joint::Head, Joint::RightShoulder, Joint::LeftHip, Joint::RightAnkle]);
        assert_eq!(r.pck_found[JointGroup::Head as usize], Ratio { hits: 1, of: 1 });
        assert_eq!(r.pck_found[JointGroup::Shoulders as usize], Ratio { hits: 1, of: 1 });
        assert_eq!(r.pck_found[JointGroup::Hips as usize], Ratio { hits: 1, of: 1 });
        assert_eq!(r.pck_found[JointGroup::Ankles as usize], Ratio { hits: 0, of: 1 });
        assert_eq!(r.pck_found[JointGroup::Wrists as usize], Ratio { hits: 0, of: 0 });
        // Predictions in reversed order with reversed names are the same predictions.
        let mut reversed = pred.clone();
        reversed.joint_names.reverse();
        reversed.images[0].people[0].joints.reverse();
        assert_eq!(score(&ann, &reversed, None).unwrap().pck_found, r.pck_found);
        // Predictions without joint names: no pose score, detection still scored.
        let bare =
            PoseSet { joint_names: vec![], ..set(vec![image("a.jpg", vec![person(g_box(), Some(1.0), vec![])])]) };
        let r = score(&ann, &bare, None).unwrap();
        assert!(r.joints_scored.is_empty() && r.all.matched == 1);
        assert!(r.to_string().contains("not scored"));
        // Unlabelled annotated joints (visibility 0) are not scored.
        let mut hidden = ann.clone();
        hidden.images[0].people[0].joints[1][2] = 0.0; // head
        let r = score(&hidden, &pred, None).unwrap();
        assert_eq!(r.pck_found[JointGroup::Head as usize].of, 0);
    }

    fn g_box() -> Option<[f32; 4]> {
        Some([0.0, 0.0, 40.0, 100.0])
    }

    #[test]
    fn people_whose_sides_are_unknown_are_scored_with_the_better_swap() {
        let mut t = truth(0.0);
        t.extra.insert("torso".into(), json!(30.0));
        let mut g = guess(0.0, 0.9);
        // The prediction's legs swapped, 12 to 16 px off each joint (hips at x 26 / 14, knees 27 / 13,
        // ankles 28 / 12; the threshold is 6 px), and its right wrist off by 20 px.
        for (a, b) in [
            (Joint::LeftHip, Joint::RightHip),
            (Joint::LeftKnee, Joint::RightKnee),
            (Joint::LeftAnkle, Joint::RightAnkle),
        ] {
            g.joints.swap(a.index(), b.index());
        }
        g.joints[Joint::RightWrist.index()][1] += 20.0;
        let pred = set(vec![image("a.jpg", vec![g])]);
        let r = score(&set(vec![image("a.jpg", vec![t.clone()])]), &pred, None).unwrap();
        assert_eq!(Ratio::pooled(&r.pck_found), Ratio { hits: 6, of: 13 });
        t.extra.insert("sides_known".into(), json!(false));
        let r = score(&set(vec![image("a.jpg", vec![t.clone()])]), &pred, None).unwrap();
        // The legs swap back; the arms do not (swapping them would put 4 more joints 20 px off).
        assert_eq!(Ratio::pooled(&r.pck_found), Ratio { hits: 12, of: 13 });
        assert_eq!(r.pck_found[JointGroup::Wrists as usize], Ratio { hits: 1, of: 2 });
        assert!(close(r.error_pct[JointGroup::Ankles as usize].value(), 0.0));
        // A correct prediction stays correct.
        let r = score(&set(vec![image("a.jpg", vec![t])]), &set(vec![image("a.jpg", vec![guess(0.0, 0.9)])]), None);
        assert_eq!(Ratio::pooled(&r.unwrap().pck_found), Ratio { hits: 13, of: 13 });
    }

    #[test]
    fn ignored_people_are_neither_misses_nor_false_positives() {
        let mut crowd = truth(200.0);
        crowd.extra.insert("ignore".into(), json!(true));
        let ann = set(vec![image("a.jpg", vec![truth(0.0), crowd])]);
        // Two predictions on the ignored person, one on the other.
        let pred = set(vec![image("a.jpg", vec![guess(0.0, 0.5), guess(200.0, 0.9), guess(202.0, 0.8)])]);
        let r = score(&ann, &pred, None).unwrap();
        assert_eq!((r.people, r.ignored), (1, 1));
        assert_eq!((r.all.matched, r.all.false_positives, r.all.on_ignored), (1, 0, 2));
        assert!(close(r.average_precision, 1.0));
        assert_eq!(Ratio::pooled(&r.pck_all).of, 13);
        // Without predictions, the ignored person is no miss.
        let r = score(&ann, &set(vec![image("a.jpg", vec![guess(0.0, 0.5)])]), None).unwrap();
        assert!(close(r.detection_rate(&r.all), 1.0));
        // Not-ignored people are matched first.
        let mut near = truth(10.0);
        near.extra.insert("ignore".into(), json!(true));
        let ann = set(vec![image("a.jpg", vec![near, truth(0.0)])]);
        let r = score(&ann, &set(vec![image("a.jpg", vec![guess(8.0, 0.5)])]), None).unwrap();
        assert_eq!(r.all.matched, 1);
        let mut bad = truth(0.0);
        bad.extra.insert("ignore".into(), json!("yes"));
        let err = score(&set(vec![image("a.jpg", vec![bad])]), &set(vec![]), None).unwrap_err();
        assert!(err.to_string().contains("`ignore`"), "{err}");
    }

    #[test]
    fn a_person_without_a_box_gets_the_tight_box_of_its_joints() {
        let mut t = truth(0.0);
        t.bbox = None;
        t.joints[Joint::LeftWrist.index()][2] = 0.0; // x 34, the widest joint: not labelled
        t.joints[Joint::RightWrist.index()][2] = 0.0; // x 6
        let ann = set(vec![image("a.jpg", vec![t, person(None, None, vec![])])]);
        let tight = person(Some([8.0, 0.0, 32.0, 100.0]), Some(0.9), vec![]);
        let r = score(&ann, &PoseSet { joint_names: vec![], ..set(vec![image("a.jpg", vec![tight])]) }, None).unwrap();
        assert_eq!((r.people, r.without_box, r.all.matched), (1, 1, 1));
        assert!(r.to_string().contains("1 left out"));
    }

    #[test]
    fn images_are_matched_by_file_and_bad_input_is_named() {
        let ann = set(vec![image("a.jpg", vec![truth(0.0)]), image("b.jpg", vec![])]);
        let err = score(&ann, &set(vec![image("./a.jpg", vec![guess(0.0, 1.0)])]), None).unwrap_err();
        assert!(err.to_string().contains("`./a.jpg`") && err.to_string().contains("not in the annotations"), "{err}");
        let r = score(&ann, &set(vec![image("b.jpg", vec![])]), None).unwrap();
        assert_eq!((r.images, r.images_without_predictions, r.all.matched), (2, 1, 0));
        let cases: Vec<(PoseSet, PoseSet, &str)> = vec![
            (ann.clone(), set(vec![image("b.jpg", vec![]), image("b.jpg", vec![])]), "appears twice"),
            (ann.clone(), set(vec![image("a.jpg", vec![person(None, Some(1.0), pose(0.0))])]), "no box"),
            (ann.clone(), set(vec![image("a.jpg", vec![person(g_box(), None, pose(0.0))])]), "no score"),
            (ann.clone(), set(vec![PoseImage { width: 320, ..image("a.jpg", vec![]) }]), "320x480"),
            (ann.clone(), set(vec![image("a.jpg", vec![person(g_box(), Some(1.0), vec![[0.0; 3]])])]), "1 joints"),
        ];
        for (a, p, needle) in cases {
            let err = score(&a, &p, None).unwrap_err().to_string();
            assert!(err.contains(needle), "`{err}` should say `{needle}`");
        }
        for bad in [json!(0.0), json!(-3), json!("40")] {
            let mut t = truth(0.0);
            t.extra.insert("height".into(), bad);
            let err = score(&set(vec![image("a.jpg", vec![t])]), &set(vec![]), None).unwrap_err();
            assert!(err.to_string().contains("`height`"), "{err}");
        }
    }
}
