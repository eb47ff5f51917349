//! Hard-negative mining (thesis sect. 7.2, fig. 7.1): the detector is run over person-free images,
//! and the windows it fires on are added to the background negatives of the rejectors for the next
//! round of training.
//!
//! [`mine`] scans every image with a [`Detector`] and keeps, per image, its strongest detections
//! (all of them false, since the images hold no person) as 96x160 gray crops of the pyramid level
//! they were found at. [`false_positives`] counts the detections per image on held-out images, the
//! learning curve's measure. [`mine_around`] does the same on photos *with* people, keeping only
//! the detections that are not one of them (elsewhere, or at the wrong scale: the legs or the torso
//! of a larger person), which person-free photos never show the rejectors.

use crate::cascade::Cascades;
use crate::detect::{iou, DetectOptions, Detector};
use crate::error::{Error, Result};
use crate::image::{GrayImage, RgbaView};
use crate::train::dataset::CROP_BYTES;
use crate::train::negatives::NegativeImage;
use crate::train::rejectors::{LabelledCrops, BACKGROUND};

/// Options of [`mine`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MiningOptions {
    /// The scan (its `max_people` caps the windows kept per image).
    pub detect: DetectOptions,
    /// The most windows kept over all images.
    pub max_windows: usize,
}

impl Default for MiningOptions {
    /// A light scan (20 cascades, 5 to filter, stride 8), a low score so that near misses count
    /// too, at most 4 windows an image and 3,000 in all.
    fn default() -> Self {
        Self {
            detect: DetectOptions {
                cascades: 20,
                filter_cascades: 5,
                min_score: 0.1,
                max_people: 4,
                ..DetectOptions::default()
            },
            max_windows: 3000,
        }
    }
}

/// Decodes an image file into gray the way frames are converted.
///
/// # Errors
/// [`Error::ImageFile`] if it cannot be decoded.
pub fn load_gray(image: &NegativeImage) -> Result<GrayImage> {
    let err =
        |e: &dyn std::fmt::Display| Error::ImageFile { file: image.path.display().to_string(), reason: e.to_string() };
    let rgba = ::image::open(&image.path).map_err(|e| err(&e))?.to_rgba8();
    let view = RgbaView::new(rgba.as_raw(), rgba.width() as usize, rgba.height() as usize)?;
    let mut gray = GrayImage::default();
    gray.set_from_rgba(&view);
    Ok(gray)
}

/// What a mining pass found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mined {
    /// The false detections as background crops, strongest images first within the cap.
    pub crops: LabelledCrops,
    /// Images scanned.
    pub images: usize,
    /// False detections found (before the cap).
    pub detections: usize,
    /// Windows classified.
    pub windows: usize,
}

/// Runs `model` over `images` (person-free) and keeps the false detections.
///
/// # Errors
/// The errors of [`Detector::new`] and of decoding the images.
pub fn mine(model: &Cascades, images: &[GrayImage], options: &MiningOptions) -> Result<Mined> {
    mine_around(model, images, &[], options)
}

/// Whether a detection's box `d` is none of the people `people`: it overlaps each at an IoU under
/// 0.3, or under 0.5 with a height off by more than half (a part of the person, or the person
/// inside a much larger window).
pub fn is_false(d: &[f32; 4], people: &[[f32; 4]]) -> bool {
    people.iter().all(|p| {
        let overlap = iou(d, p);
        let ratio = (d[3] - d[1]) / (p[3] - p[1]).max(1.0);
        overlap < 0.3 || (overlap < 0.5 && !(0.67..=1.5).contains(&ratio))
    })
}

/// As [`mine`] on photos whose people are boxed (`people[i]` for `images[i]`; missing entries mean
/// no people): only the detections [`is_false`] says are none of them are kept.
///
/// # Errors
/// As [`mine`].
pub fn mine_around(
    model: &Cascades,
    images: &[GrayImage],
    people: &[Vec<[f32; 4]>],
    options: &MiningOptions,
) -> Result<Mined> {
    let mut detector = Detector::new(model.clone(), &options.detect)?;
    let mut out = Mined::default();
    let mut found = Vec::with_capacity(options.detect.max_people);
    let mut px = vec![0u8; CROP_BYTES];
    let mut all: Vec<(f32, Vec<u8>)> = Vec::new();
    for img in images {
        detector.detect(img, &mut found)?;
        out.images += 1;
        out.windows += detector.windows.0;
        let boxes = people.get(out.images - 1).map_or(&[][..], Vec::as_slice);
        for d in found.iter().filter(|d| is_false(&d.bbox, boxes)) {
            out.detections += 1;
            detector.window_pixels(d.window, &mut px)?;
            all.push((d.score, px.clone()));
        }
    }
    // The strongest first, so the cap keeps the hardest.
    all.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, p) in all.iter().take(options.max_windows) {
        out.crops.push(p, BACKGROUND);
    }
    Ok(out)
}

/// Detections per image of `model` on person-free `images` (every one a false positive).
///
/// # Errors
/// The errors of [`Detector::new`].
pub fn false_positives(model: &Cascades, images: &[GrayImage], detect: &DetectOptions) -> Result<f32> {
    let mut detector = Detector::new(model.clone(), detect)?;
    let mut found = Vec::with_capacity(detect.max_people);
    let mut n = 0usize;
    for img in images {
        detector.detect(img, &mut found)?;
        n += found.len();
    }
    Ok(n as f32 / images.len().max(1) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use crate::train::cascades::{tests::crop, tests::set, train, CascadeOptions};
    use crate::train::classes::TorusGrid;
    use crate::train::hierarchy::HierarchyOptions;
    use crate::train::rejectors::RejectorOptions;

    #[test]
    fn detections_of_the_person_are_not_false_but_parts_and_misses_are() {
        let person = [100.0, 50.0, 180.0, 250.0];
        // The person itself, a bit off: not false.
        assert!(!is_false(&[104.0, 56.0, 176.0, 246.0], &[person]));
        // Its legs at half its height: a part, false.
        assert!(is_false(&[115.0, 150.0, 165.0, 250.0], &[person]));
        // Elsewhere: false; and anything is false in a photo without people.
        assert!(is_false(&[300.0, 50.0, 380.0, 250.0], &[person]));
        assert!(is_false(&person, &[]));
        // Near another person of two: not false.
        assert!(!is_false(&[302.0, 52.0, 378.0, 248.0], &[person, [300.0, 50.0, 380.0, 250.0]]));
    }

    #[test]
    fn a_pose_only_model_fires_on_backgrounds_and_mining_keeps_those_windows() {
        let options = CascadeOptions {
            grid: TorusGrid::new(2, 2).unwrap(),
            hierarchy: HierarchyOptions { threshold: None, max_branches: Some(2) },
            rejectors: RejectorOptions { candidates: 30, keep: 8, ..RejectorOptions::default() },
            cascades: 20,
        };
        let trained = train(&set(15, 1), &options, &|_, _, _| {}).unwrap();
        // Backgrounds holding a striped square, which the pose-only model takes for a class.
        let mut rng = Rng::new(3);
        let images: Vec<GrayImage> = (0..3)
            .map(|k| {
                let mut px: Vec<u8> = (0..160 * 200).map(|_| 100 + rng.below(30) as u8).collect();
                let c = crop(k % 4, &mut rng);
                for y in 0..160 {
                    px[(y + 20) * 160 + 30..(y + 20) * 160 + 126].copy_from_slice(&c[y * 96..(y + 1) * 96]);
                }
                GrayImage::from_vec(160, 200, px).unwrap()
            })
            .collect();
        let mining = MiningOptions { max_windows: 5, ..MiningOptions::default() };
        let mined = mine(&trained.model, &images, &mining).unwrap();
        assert_eq!(mined.images, 3);
        assert!(mined.detections > 0 && mined.windows > 0, "{mined:?}");
        assert_eq!(mined.crops.len(), mined.detections.min(5));
        assert!(mined.crops.classes.iter().all(|&c| c == BACKGROUND));
        assert_eq!(mined.crops.pixels.len(), mined.crops.len() * CROP_BYTES);
        assert!(false_positives(&trained.model, &images, &mining.detect).unwrap() > 0.0);
    }
}
