//! The torus blob (`models/torus-vN.bin`, model kind 2): a [`TorusModel`] in the container of
//! [`crate::model`].
//!
//! # Sections, in this order
//!
//! ```text
//!  tag   content
//!  ────  ─────────────────────────────────────────────────────────────────────────────────────────
//!  HEAD  u32 landmarks N_l, u32 upper split a, u32 upper split b, u32 views N_v
//!  POSE  the pose regressor (39 outputs), as a regressor below
//!  VIEW  per view: f32 θ_v (rad), then its silhouette regressor (2 x (N_l + 13) outputs)
//! ```
//!
//! A regressor is f32 γ, u32 centres M, u32 outputs D, then M x 3 f32 centres, D f32 bias and
//! M x D f32 weights (row-major), every value finite. Weights stay `f32`: the whole model is
//! about 100 KB, and 8 bits would move landmarks by millimetres for a few KB.

use crate::error::{Error, Result};
use crate::model::{Container, ContainerWriter, ModelKind, Reader, Writer};
use crate::regress::{RbfRegressor, MAX_CENTRES, MAX_OUTPUTS};
use crate::track::torus_model::{TorusModel, ViewModel, MAX_LANDMARKS, MAX_VIEWS};

fn put_regressor(w: &mut Writer, r: &RbfRegressor) -> Result<()> {
    w.put_f32(r.gamma());
    w.put_count(r.centres().len(), "regressor centres", MAX_CENTRES)?;
    w.put_count(r.outputs(), "regressor outputs", MAX_OUTPUTS)?;
    for c in r.centres() {
        w.put_f32_slice(c);
    }
    w.put_f32_slice(r.bias()).put_f32_slice(r.weights());
    Ok(())
}

fn read_regressor(r: &mut Reader<'_>, what: &str) -> Result<RbfRegressor> {
    let gamma = r.finite_f32("kernel gamma")?;
    let centres = r.count("regressor centres", MAX_CENTRES)?;
    let outputs = r.count("regressor outputs", MAX_OUTPUTS)?;
    let flat = r.finite_f32_vec(centres * 3, "regressor centres", MAX_CENTRES * 3)?;
    let bias = r.finite_f32_vec(outputs, "regressor bias", MAX_OUTPUTS)?;
    let weights = r.finite_f32_vec(centres * outputs, "regressor weights", MAX_CENTRES * MAX_OUTPUTS)?;
    let centres = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    RbfRegressor::new(gamma, centres, bias, weights).map_err(|e| Error::Malformed { reason: format!("{what}: {e}") })
}

/// The blob of `model`.
///
/// # Errors
/// [`Error::LimitExceeded`] if a count or the blob is larger than the format allows.
pub fn to_bytes(model: &TorusModel) -> Result<Vec<u8>> {
    let mut head = Writer::new();
    head.put_count(model.landmarks(), "landmarks", MAX_LANDMARKS)?;
    head.put_u32(model.upper_split().0 as u32).put_u32(model.upper_split().1 as u32);
    head.put_count(model.views().len(), "views", MAX_VIEWS)?;
    let mut pose = Writer::new();
    put_regressor(&mut pose, model.pose_regressor())?;
    let mut view = Writer::new();
    for v in model.views() {
        view.put_f32(v.theta_rad);
        put_regressor(&mut view, &v.silhouette)?;
    }
    let mut out = ContainerWriter::new(ModelKind::Torus);
    for (tag, w) in [(b"HEAD", head), (b"POSE", pose), (b"VIEW", view)] {
        out.add_section(tag, w.into_bytes())?;
    }
    Ok(out.to_bytes())
}

/// Loads a torus blob.
///
/// # Errors
/// Every container error of [`Container::parse_kind`], [`Error::Truncated`] /
/// [`Error::LimitExceeded`] / [`Error::Malformed`] for a section that does not hold what its
/// header says, and every check of [`TorusModel::new`]. Nothing panics on any input.
pub fn from_bytes(bytes: &[u8]) -> Result<TorusModel> {
    let blob = Container::parse_kind(bytes, ModelKind::Torus)?;
    let mut head = blob.section_reader(b"HEAD")?;
    let landmarks = head.count("landmarks", MAX_LANDMARKS)?;
    let upper = (head.count("upper split", MAX_LANDMARKS)?, head.count("upper split", MAX_LANDMARKS)?);
    let views = head.count("views", MAX_VIEWS)?;
    head.finish()?;
    let mut pose = blob.section_reader(b"POSE")?;
    let pose_regressor = read_regressor(&mut pose, "pose regressor")?;
    pose.finish()?;
    let mut view = blob.section_reader(b"VIEW")?;
    let mut list = Vec::with_capacity(views);
    for v in 0..views {
        let theta_rad = view.finite_f32("view angle")?;
        let silhouette = read_regressor(&mut view, &format!("view {v}"))?;
        list.push(ViewModel { theta_rad, silhouette });
    }
    view.finish()?;
    TorusModel::new(landmarks, upper, pose_regressor, list).map_err(|e| Error::Malformed { reason: e.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::JOINT_COUNT;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    /// A small model with arbitrary values.
    pub(crate) fn sample_model() -> TorusModel {
        let regressor = |outputs: usize, seed: usize| {
            let centres: Vec<[f32; 3]> =
                (0..5).map(|i| crate::torus::torus_point(i as f32 / 5.0, seed as f32 * 0.7 - 2.0)).collect();
            let bias = (0..outputs).map(|k| (k as f32 * 0.1).sin()).collect();
            let weights = (0..5 * outputs).map(|k| ((k + seed) as f32 * 0.37).cos() * 0.05).collect();
            RbfRegressor::new(3.0, centres, bias, weights).unwrap()
        };
        let landmarks = 6;
        let views = (0..4)
            .map(|v| ViewModel {
                theta_rad: -std::f32::consts::PI + v as f32 * std::f32::consts::FRAC_PI_2,
                silhouette: regressor(2 * (landmarks + JOINT_COUNT), v + 1),
            })
            .collect();
        TorusModel::new(landmarks, (2, 4), regressor(3 * JOINT_COUNT, 0), views).unwrap()
    }

    #[test]
    fn a_model_round_trips_byte_for_byte() {
        let m = sample_model();
        let bytes = to_bytes(&m).unwrap();
        let back = from_bytes(&bytes).unwrap();
        assert_eq!(back, m);
        assert_eq!(to_bytes(&back).unwrap(), bytes);
    }

    #[test]
    fn every_truncation_and_bit_flip_is_an_error() {
        let bytes = to_bytes(&sample_model()).unwrap();
        for len in 0..bytes.len() {
            assert!(from_bytes(&bytes[..len]).is_err(), "length {len}");
        }
        for i in (0..bytes.len()).step_by(7) {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(from_bytes(&b).is_err(), "byte {i}");
        }
    }

    #[test]
    fn a_cascades_blob_is_the_wrong_kind() {
        let mut w = ContainerWriter::new(ModelKind::Cascades);
        w.add_section(b"HEAD", vec![0; 16]).unwrap();
        assert!(matches!(from_bytes(&w.to_bytes()), Err(Error::WrongKind { .. })));
    }

    /// Valid container, edited payloads: named errors, never a panic.
    #[test]
    fn edited_sections_give_named_errors() {
        let m = sample_model();
        let good = to_bytes(&m).unwrap();
        let c = Container::parse(&good).unwrap();
        let sections: Vec<([u8; 4], Vec<u8>)> = c.sections().map(|(t, b)| (t, b.to_vec())).collect();
        let rebuild = |edit: &dyn Fn(&[u8; 4], &mut Vec<u8>)| {
            let mut w = ContainerWriter::new(ModelKind::Torus);
            for (t, b) in &sections {
                let mut b = b.clone();
                edit(t, &mut b);
                w.add_section(t, b).unwrap();
            }
            from_bytes(&w.to_bytes())
        };
        // Views in the wrong order.
        assert!(rebuild(&|t, b| if t == b"VIEW" {
            b[..4].copy_from_slice(&3.0f32.to_le_bytes())
        })
        .is_err());
        // An upper split past the landmarks.
        assert!(rebuild(&|t, b| if t == b"HEAD" {
            b[8..12].copy_from_slice(&99u32.to_le_bytes())
        })
        .is_err());
        // A NaN weight.
        assert!(rebuild(&|t, b| if t == b"POSE" {
            let n = b.len();
            b[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes())
        })
        .is_err());
        // A trailing byte.
        assert!(rebuild(&|t, b| if t == b"POSE" {
            b.extend_from_slice(&[0; 4])
        })
        .is_err());
        // A huge centre count.
        assert!(matches!(
            rebuild(&|t, b| if t == b"POSE" {
                b[4..8].copy_from_slice(&u32::MAX.to_le_bytes())
            }),
            Err(Error::LimitExceeded { .. })
        ));
    }
}
