//! Discriminative gradient maps (thesis sect. 6.2.1, eqs. 6.1-6.6): where in the aligned window the
//! edges of a set of classes B differ from those of a larger set C, so that HOG blocks are sampled
//! where they discriminate.
//!
//! - ∇(I): the edge map of an aligned crop, per orientation channel: the gradient magnitude of each
//!   pixel divided by the crop's largest, in [0, 1], put in the channel of its unsigned orientation
//!   (n_θ channels over [0, π); n_θ = 1 is plain magnitude, what the thesis used on MoBo).
//! - p(E|C) = (1 / |T_C|) Σ ∇(I) over the crops of the classes in C (eq. 6.2); values at or below
//!   τ are set to τ (eq. 6.3 sets them to 0; with 0 the ratio below is 0/0 or x/0 wherever edges
//!   are rare, so we floor at τ instead, which gives L = 0 where neither set has edges).
//! - L_θ(B, C) = log(p_θ(E|B) / p_θ(E|C)) (eq. 6.4), L(B, C) = max_θ L_θ and Θ(B, C) = argmax_θ
//!   (eqs. 6.5-6.6).
//! - The proposal for block positions (eq. 6.7) is max(L, 0) + ε: positive where B has more edges
//!   than C, never zero (the thesis does not say how it floors; documented choice).

use crate::error::{Error, Result};
use crate::train::dataset::{Entry, TrainingSet, CROP_BYTES};
use crate::train::rejectors::{LabelledCrops, BACKGROUND};
use crate::window::{WINDOW_HEIGHT_PX as H, WINDOW_WIDTH_PX as W};

/// The most orientation channels (more than the HOG bins would be pointless).
pub const MAX_CHANNELS: usize = 32;

/// Default τ of eq. 6.3: a pixel whose mean normalised edge strength is below 2 % of a crop's
/// strongest edge is treated as edge-free.
pub const DEFAULT_TAU: f32 = 0.02;

/// Adds the edge map ∇(I) of a 96x160 gray crop into `acc` (`channels` planes of 96x160, channel
/// major).
///
/// # Errors
/// [`Error::InvalidOption`] for 0 or more than [`MAX_CHANNELS`] channels; [`Error::OutputLength`]
/// for a wrong buffer.
pub fn add_edge_map(gray: &[u8], channels: usize, acc: &mut [f32]) -> Result<()> {
    check_channels(channels)?;
    if gray.len() != CROP_BYTES {
        return Err(Error::OutputLength { what: "gray crop", expected: CROP_BYTES, actual: gray.len() });
    }
    if acc.len() != channels * CROP_BYTES {
        return Err(Error::OutputLength {
            what: "edge accumulator",
            expected: channels * CROP_BYTES,
            actual: acc.len(),
        });
    }
    let mut magnitude = [0.0f32; CROP_BYTES];
    let mut channel = [0u8; CROP_BYTES];
    let mut max = 0.0f32;
    for y in 0..H {
        for x in 0..W {
            let g = |xx: usize, yy: usize| f32::from(gray[yy * W + xx]);
            let gx = g((x + 1).min(W - 1), y) - g(x.saturating_sub(1), y);
            let gy = g(x, (y + 1).min(H - 1)) - g(x, y.saturating_sub(1));
            let m = (gx * gx + gy * gy).sqrt();
            let mut a = gy.atan2(gx);
            if a < 0.0 {
                a += std::f32::consts::PI;
            }
            let c = ((a / std::f32::consts::PI * channels as f32) as usize).min(channels - 1);
            magnitude[y * W + x] = m;
            channel[y * W + x] = c as u8;
            max = max.max(m);
        }
    }
    if max > 0.0 {
        for i in 0..CROP_BYTES {
            acc[usize::from(channel[i]) * CROP_BYTES + i] += magnitude[i] / max;
        }
    }
    Ok(())
}

fn check_channels(channels: usize) -> Result<()> {
    if channels == 0 || channels > MAX_CHANNELS {
        return Err(Error::InvalidOption {
            name: "channels",
            value: channels.to_string(),
            expected: "1..=32 orientation channels",
        });
    }
    Ok(())
}

/// Sums of edge maps per class, from which p(E|B) of any set of classes follows.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassEdges {
    channels: usize,
    sums: Vec<Vec<f32>>,
    counts: Vec<usize>,
}

impl ClassEdges {
    /// Accumulates the edge maps of every entry of `set` whose class `class_of` gives, over
    /// `classes` classes.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a bad channel count or a class index out of range.
    pub fn from_set(
        set: &TrainingSet,
        classes: usize,
        channels: usize,
        class_of: impl Fn(&Entry) -> Option<usize>,
    ) -> Result<Self> {
        check_channels(channels)?;
        let mut sums = vec![vec![0.0f32; channels * CROP_BYTES]; classes];
        let mut counts = vec![0usize; classes];
        let mut pixels = vec![0u8; CROP_BYTES];
        for e in &set.entries {
            let Some(c) = class_of(e) else { continue };
            let (Some(sum), Some(count)) = (sums.get_mut(c), counts.get_mut(c)) else {
                return Err(Error::InvalidOption {
                    name: "class",
                    value: c.to_string(),
                    expected: "a class index below the number of classes",
                });
            };
            set.pixels(e, &mut pixels);
            add_edge_map(&pixels, channels, sum)?;
            *count += 1;
        }
        Ok(Self { channels, sums, counts })
    }

    /// Accumulates the edge maps of labelled crops over `classes` classes; background windows
    /// ([`BACKGROUND`]) are left out.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for a bad channel count or a class index out of range.
    pub fn from_crops(crops: &LabelledCrops, classes: usize, channels: usize) -> Result<Self> {
        check_channels(channels)?;
        let mut sums = vec![vec![0.0f32; channels * CROP_BYTES]; classes];
        let mut counts = vec![0usize; classes];
        for (i, &c) in crops.classes.iter().enumerate().filter(|(_, &c)| c != BACKGROUND) {
            let (Some(sum), Some(count)) = (sums.get_mut(c), counts.get_mut(c)) else {
                return Err(Error::InvalidOption {
                    name: "class",
                    value: c.to_string(),
                    expected: "a class index below the number of classes",
                });
            };
            add_edge_map(crops.crop(i), channels, sum)?;
            *count += 1;
        }
        Ok(Self { channels, sums, counts })
    }

    /// Orientation channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Crops per class.
    pub fn counts(&self) -> &[usize] {
        &self.counts
    }

    /// p(E|B) for the classes in `members`, floored at `tau` (eqs. 6.2-6.3). `None` if they have no
    /// crop.
    pub fn probability(&self, members: &[usize], tau: f32) -> Option<Vec<f32>> {
        let n: usize = members.iter().filter_map(|&c| self.counts.get(c)).sum();
        if n == 0 {
            return None;
        }
        let mut p = vec![0.0f32; self.channels * CROP_BYTES];
        for &c in members {
            if let Some(s) = self.sums.get(c) {
                p.iter_mut().zip(s).for_each(|(p, s)| *p += s);
            }
        }
        let inv = 1.0 / n as f32;
        p.iter_mut().for_each(|v| *v = (*v * inv).max(tau));
        Some(p)
    }
}

/// L(B, C) and Θ(B, C) over the window.
#[derive(Debug, Clone, PartialEq)]
pub struct LlrMap {
    /// max over channels of log(p(E|B) / p(E|C)), per pixel, row-major 96x160.
    pub value: Vec<f32>,
    /// The channel of the maximum, per pixel.
    pub orientation: Vec<u8>,
}

impl LlrMap {
    /// The log-likelihood-ratio map of `p_b` against `p_c` (both from [`ClassEdges::probability`]
    /// with the same channels).
    ///
    /// # Errors
    /// [`Error::OutputLength`] if the two have different lengths or are not whole channel planes.
    pub fn new(p_b: &[f32], p_c: &[f32]) -> Result<Self> {
        if p_b.len() != p_c.len() || p_b.is_empty() || p_b.len() % CROP_BYTES != 0 {
            return Err(Error::OutputLength { what: "edge probability maps", expected: p_c.len(), actual: p_b.len() });
        }
        let channels = p_b.len() / CROP_BYTES;
        let mut value = vec![f32::NEG_INFINITY; CROP_BYTES];
        let mut orientation = vec![0u8; CROP_BYTES];
        for c in 0..channels {
            for i in 0..CROP_BYTES {
                let l = (p_b[c * CROP_BYTES + i] / p_c[c * CROP_BYTES + i]).ln();
                if l > value[i] {
                    value[i] = l;
                    orientation[i] = c as u8;
                }
            }
        }
        Ok(Self { value, orientation })
    }

    /// The proposal distribution for block positions: max(L, 0) + `epsilon` per pixel (not
    /// normalised).
    pub fn proposal(&self, epsilon: f32) -> Vec<f32> {
        self.value.iter().map(|&l| l.max(0.0) + epsilon).collect()
    }

    /// The map as a gray picture: 0 at L = 0 and below, 255 at the map's largest L.
    pub fn to_gray(&self) -> Vec<u8> {
        let max = self.value.iter().fold(0.0f32, |m, &v| m.max(v)).max(1e-6);
        self.value.iter().map(|&v| (255.0 * (v.max(0.0) / max)) as u8).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::dataset::Source;
    use crate::train::datasets::Split;

    /// A set of crops of two classes: class 0 has a vertical edge at x = 30, class 1 at x = 60 (both
    /// with a little texture), `n` crops each.
    fn set(n: usize) -> TrainingSet {
        let mut s = TrainingSet::default();
        let mut seed = 7u32;
        for class in 0..2usize {
            for _ in 0..n {
                let edge = if class == 0 { 30 } else { 60 };
                let crop: Vec<u8> = (0..CROP_BYTES)
                    .map(|i| {
                        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        let base = if i % W < edge { 40 } else { 200 };
                        base + (seed >> 29) as u8
                    })
                    .collect();
                s.crops.extend_from_slice(&crop);
                let crop = s.crops.len() / CROP_BYTES - 1;
                s.entries.push(Entry {
                    class: Some(class),
                    ..Entry::unlabelled(Source::Rendered, Split::Train, String::new(), String::new(), crop)
                });
            }
        }
        s
    }

    #[test]
    fn the_llr_map_peaks_where_a_class_has_its_edges() {
        let s = set(5);
        let edges = ClassEdges::from_set(&s, 2, 4, |e| e.class).unwrap();
        assert_eq!(edges.counts(), &[5, 5]);
        let p0 = edges.probability(&[0], DEFAULT_TAU).unwrap();
        let all = edges.probability(&[0, 1], DEFAULT_TAU).unwrap();
        let map = LlrMap::new(&p0, &all).unwrap();
        let row = 80 * W;
        // Class 0's edge columns (29, 30) carry log(1 / 0.5) = ln 2 against both classes. At class 1's
        // edge (column 60) class 0 has fewer edges than the union in the horizontal-gradient channel,
        // but L is the max over channels, and the other channels are edge-free for both: 0.
        for x in [29, 30] {
            assert!((map.value[row + x] - 2f32.ln()).abs() < 0.05, "x = {x}: {}", map.value[row + x]);
        }
        assert!(map.value[row + 60].abs() < 1e-3, "{}", map.value[row + 60]);
        // With a single channel the deficit shows: about log(τ / 0.5) = -3.2 (class 0's texture puts a
        // little above τ there).
        let one = ClassEdges::from_set(&s, 2, 1, |e| e.class).unwrap();
        let single =
            LlrMap::new(&one.probability(&[0], DEFAULT_TAU).unwrap(), &one.probability(&[0, 1], DEFAULT_TAU).unwrap())
                .unwrap();
        assert!(
            single.value[row + 60] < -2.5 && single.value[row + 60] >= (DEFAULT_TAU / 0.5).ln() - 1e-4,
            "{}",
            single.value[row + 60]
        );
        assert!(map.value[row + 45].abs() < 0.3, "flat texture is not discriminative: {}", map.value[row + 45]);
        // A horizontal gradient is channel 0 of 4 (orientations near 0 rad).
        assert_eq!(map.orientation[row + 30], 0);
        // The proposal prefers class 0's edge and is never zero.
        let q = map.proposal(1e-3);
        assert!(q[row + 30] > 100.0 * q[row + 60]);
        assert!(q.iter().all(|&v| v > 0.0 && v.is_finite()));
        assert_eq!(map.to_gray()[row + 30], 255);
    }

    #[test]
    fn the_tau_floor_keeps_the_map_finite() {
        let s = set(2);
        let edges = ClassEdges::from_set(&s, 3, 1, |e| e.class).unwrap();
        // Class 2 has no crop: no probability. Classes with crops give a finite map everywhere.
        assert!(edges.probability(&[2], DEFAULT_TAU).is_none());
        let map = LlrMap::new(
            &edges.probability(&[1], DEFAULT_TAU).unwrap(),
            &edges.probability(&[0, 1], DEFAULT_TAU).unwrap(),
        )
        .unwrap();
        assert!(map.value.iter().all(|v| v.is_finite()));
        assert!(ClassEdges::from_set(&s, 1, 1, |e| e.class).is_err(), "class 1 is out of range");
        assert!(ClassEdges::from_set(&s, 2, 0, |e| e.class).is_err());
        assert!(LlrMap::new(&[0.1; 10], &[0.1; 10]).is_err());
    }
}
