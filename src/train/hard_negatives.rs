//! Hard-negative mining (thesis sect. 7.2, fig. 7.1): the detector is run over person-free images,
//! and the windows it fires on are added to the background negatives of the rejectors for the next
//! round of training.
//!
//! [`mine`] scans every image with a [`Detector`] and keeps, per image, its strongest detections
//! (all of them false, since the images hold no person) as 96x160 gray crops of the pyramid level
//! they were found at. [`false_positives`] counts the detections per image on held-out images, the
//! learning curve's measure.

use crate::cascade::Cascades;
use crate::detect::{DetectOptions, Detector};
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
    let mut detector = Detector::new(model.clone(), &options.detect)?;
    let mut out = Mined::default();
    let mut found = Vec::with_capacity(options.detect.max_people);
    let mut px = vec![0u8; CROP_BYTES];
    let mut all: Vec<(f32, Vec<u8>)> = Vec::new();
    for img in images {
        detector.detect(img, &mut found)?;
        out.images += 1;
        out.windows += detector.windows.0;
        out.detections += found.len();
        for d in &found {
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
