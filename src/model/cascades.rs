//! The cascades blob (`models/cascades-vN.bin`, model kind 1): a [`Cascades`] in the container of
//! [`crate::model`].
//!
//! # Sections, in this order
//!
//! ```text
//!  tag   content
//!  ────  ─────────────────────────────────────────────────────────────────────────────────────────
//!  HEAD  u32 classes, u32 torus views, u32 torus phases (0, 0 when the classes are no grid),
//!        u8 HOG bins, u8 signed (0/1), u16 histogram grid in px (0 for 1: per-pixel corners, as in
//!        cascades-v1), u32 tree nodes
//!  CLAS  per class 67 finite f32: µ, θ (rad), 13 x (x, y) mean 2D pose in window px,
//!        13 x (x, y, z) mean 3D pose in metres
//!  TREE  per node: u32 child count, then that many u32 child node indices
//!  POOL  per node: u32 pool size, then per rejector u16 x, u16 y, u16 block width, u16 block height,
//!        u8 cells per side, u8 zero, u16 zero, f32 cut, f32 weight scale
//!  WGHT  u32 count, then the weights of every rejector in pool order as i8 (-127..=127);
//!        weight = i8 x scale
//!  ENSM  u32 cascades, then per cascade one u16 Φ entry per node
//!  VRFY  optional (cascades-v3 on): the window verifier of [`crate::verify`]: f32 bias, f32
//!        Platt a, f32 Platt b, f32 box scale, f32 weight scale, u32 weight count, then the
//!        template as i8 (weight = i8 x scale)
//! ```
//!
//! A blob without `VRFY` (cascades-v1, cascades-v2) loads as a model without a verifier.
//!
//! Weights are quantised to 8 bits with one power-of-two scale per rejector: the scale is the
//! smallest power of two with max |w| / scale ≤ 127, so a loaded model writes back the same bytes
//! (a power of two times an integer is exact in `f32`). What quantisation costs in accuracy is
//! measured by `cascade-pose eval classes` on the blob itself.

use crate::cascade::{
    Cascades, ClassInfo, Ensemble, Rejector, Tree, MAX_CASCADES, MAX_CLASSES, MAX_NODES, MAX_POOL, MAX_WEIGHTS,
};
use crate::error::{Error, Result};
use crate::gradient::{Binning, BinningOptions, MAX_BINS};
use crate::hog::{BlockAspect, BlockShape, BlockShapeOptions};
use crate::model::{Container, ContainerWriter, ModelKind, Writer};
use crate::skeleton::JOINT_COUNT;
use crate::verify::Verifier;

/// f32 values per class in `CLAS`.
const CLASS_VALUES: usize = 2 + 2 * JOINT_COUNT + 3 * JOINT_COUNT;

/// The power-of-two scale and the 8-bit weights of `w`.
fn quantise(w: &[f32]) -> (f32, Vec<i8>) {
    let max = w.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    // Weights this small are zero for every descriptor (whose values are at most 1).
    if max < 1e-30 {
        return (0.0, vec![0; w.len()]);
    }
    let scale = (max / 127.0).log2().ceil().exp2();
    // Rounding in log2 can leave max / scale a hair above 127; one doubling fixes it.
    let scale = if max / scale > 127.0 { scale * 2.0 } else { scale };
    (scale, w.iter().map(|v| (v / scale).round().clamp(-127.0, 127.0) as i8).collect())
}

/// The blob of `model`, its weights quantised to 8 bits.
///
/// # Errors
/// [`Error::LimitExceeded`] if the blob would be larger than the container allows.
pub fn to_bytes(model: &Cascades) -> Result<Vec<u8>> {
    let nodes = model.tree().children.len();
    let mut head = Writer::new();
    head.put_u32(model.classes().len() as u32)
        .put_u32(model.grid().0 as u32)
        .put_u32(model.grid().1 as u32)
        .put_u8(model.binning().bins() as u8)
        .put_u8(u8::from(model.binning().signed()))
        .put_u16(if model.hist_grid_px() == 1 { 0 } else { model.hist_grid_px() as u16 })
        .put_u32(nodes as u32);
    let mut clas = Writer::new();
    for c in model.classes() {
        clas.put_f32(c.mu).put_f32(c.theta_rad);
        for p in &c.pose_2d {
            clas.put_f32(p[0]).put_f32(p[1]);
        }
        for p in &c.pose_3d {
            clas.put_f32(p[0]).put_f32(p[1]).put_f32(p[2]);
        }
    }
    let mut tree = Writer::new();
    for kids in &model.tree().children {
        tree.put_u32(kids.len() as u32);
        for &k in kids {
            tree.put_u32(k as u32);
        }
    }
    let mut pool = Writer::new();
    let mut weights: Vec<u8> = Vec::new();
    for p in model.pools() {
        pool.put_u32(p.len() as u32);
        for r in p {
            let (scale, q) = quantise(&r.weights);
            pool.put_u16(r.x as u16)
                .put_u16(r.y as u16)
                .put_u16(r.shape.width_px() as u16)
                .put_u16(r.shape.height_px() as u16)
                .put_u8(r.shape.cells() as u8)
                .put_u8(0)
                .put_u16(0)
                .put_f32(r.cut)
                .put_f32(scale);
            weights.extend(q.iter().map(|&v| v as u8));
        }
    }
    let mut wght = Writer::new();
    wght.put_u32(weights.len() as u32).put_bytes(&weights);
    let mut ensm = Writer::new();
    ensm.put_u32(model.ensemble().len() as u32).put_u16_slice(model.ensemble().phi());
    let mut out = ContainerWriter::new(ModelKind::Cascades);
    for (tag, w) in
        [(b"HEAD", head), (b"CLAS", clas), (b"TREE", tree), (b"POOL", pool), (b"WGHT", wght), (b"ENSM", ensm)]
    {
        out.add_section(tag, w.into_bytes())?;
    }
    if let Some(v) = model.verifier() {
        let (scale, weights) = quantise(v.weights());
        let mut vrfy = Writer::new();
        vrfy.put_f32(v.bias())
            .put_f32(v.platt().0)
            .put_f32(v.platt().1)
            .put_f32(v.box_scale())
            .put_f32(scale)
            .put_u32(weights.len() as u32)
            .put_bytes(&weights.iter().map(|&w| w as u8).collect::<Vec<u8>>());
        out.add_section(b"VRFY", vrfy.into_bytes())?;
    }
    Ok(out.to_bytes())
}

fn malformed(reason: String) -> Error {
    Error::Malformed { reason }
}

/// Whether `scale` and the 8-bit weights `q` are the one encoding [`quantise`] gives: scale 0 with
/// zero weights, or a normal power of two with the largest |weight| in 64..=127 steps (so that a
/// loaded model writes back the same bytes); the reason if not.
fn canonical(scale: f32, q: &[u8]) -> std::result::Result<(), String> {
    let largest = q.iter().map(|&v| (v as i8).unsigned_abs()).max().unwrap_or(0);
    // +0 only: -0.0 == 0.0, but it would be written back as +0.
    let ok = if scale.to_bits() == 0 {
        largest == 0
    } else {
        scale.is_normal() && scale > 0.0 && scale.to_bits() & 0x007F_FFFF == 0 && (64..=127).contains(&largest)
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "weight scale {scale} with largest step {largest} is not the canonical quantisation (a power of two \
             with steps up to 64..=127, or 0 with zero weights)"
        ))
    }
}

/// Loads a cascades blob.
///
/// # Errors
/// Every container error of [`Container::parse_kind`], [`Error::Truncated`] /
/// [`Error::LimitExceeded`] / [`Error::Malformed`] for a section that does not hold what its
/// header says, and every check of [`Cascades::new`]. Nothing panics on any input.
pub fn from_bytes(bytes: &[u8]) -> Result<Cascades> {
    let blob = Container::parse_kind(bytes, ModelKind::Cascades)?;
    let mut head = blob.section_reader(b"HEAD")?;
    let classes = head.count("classes", MAX_CLASSES)?;
    let views = head.count("torus views", MAX_CLASSES)?;
    let phases = head.count("torus phases", MAX_CLASSES)?;
    let bins = usize::from(head.u8("HOG bins")?);
    let signed = match head.u8("signed flag")? {
        0 => false,
        1 => true,
        v => return Err(malformed(format!("signed flag {v}, expected 0 or 1"))),
    };
    // 1 is written as 0 (the one encoding: blobs from before the field read as they did).
    let hist_grid = match head.u16("histogram grid")? {
        0 => 1,
        1 => return Err(malformed("histogram grid 1 is written as 0".into())),
        g => usize::from(g),
    };
    let nodes = head.count("tree nodes", MAX_NODES)?;
    head.finish()?;
    let binning =
        Binning::from_options(&BinningOptions { bins, signed }).map_err(|e| malformed(format!("HOG binning: {e}")))?;

    let mut clas = blob.section_reader(b"CLAS")?;
    let values = clas.finite_f32_vec(classes * CLASS_VALUES, "class values", MAX_CLASSES * CLASS_VALUES)?;
    clas.finish()?;
    let classes: Vec<ClassInfo> = values
        .chunks_exact(CLASS_VALUES)
        .map(|v| {
            let mut pose_2d = [[0.0; 2]; JOINT_COUNT];
            let mut pose_3d = [[0.0; 3]; JOINT_COUNT];
            for j in 0..JOINT_COUNT {
                pose_2d[j] = [v[2 + 2 * j], v[3 + 2 * j]];
                let o = 2 + 2 * JOINT_COUNT + 3 * j;
                pose_3d[j] = [v[o], v[o + 1], v[o + 2]];
            }
            ClassInfo { mu: v[0], theta_rad: v[1], pose_2d, pose_3d }
        })
        .collect();

    let mut tree = blob.section_reader(b"TREE")?;
    let mut children = Vec::with_capacity(nodes);
    let mut links = 0usize;
    for _ in 0..nodes {
        let n = tree.count("child count", MAX_NODES)?;
        links += n;
        if links > MAX_NODES {
            return Err(Error::LimitExceeded { what: "tree links", value: links as u64, limit: MAX_NODES as u64 });
        }
        let kids = tree.u32_vec(n, "child indices", MAX_NODES)?;
        children.push(kids.into_iter().map(|k| k as usize).collect());
    }
    tree.finish()?;

    let mut pool = blob.section_reader(b"POOL")?;
    let mut wght = blob.section_reader(b"WGHT")?;
    let weight_count = wght.count("weights", MAX_WEIGHTS)?;
    let all_weights = wght.bytes(weight_count, "weights")?;
    wght.finish()?;
    let mut used = 0usize;
    let mut pools = Vec::with_capacity(nodes);
    for b in 0..nodes {
        let n = pool.count("pool size", MAX_POOL)?;
        // Each rejector takes 20 bytes: check before allocating.
        if n.saturating_mul(20) > pool.remaining() {
            return Err(Error::Truncated {
                what: "rejectors",
                offset: pool.position(),
                needed: n.saturating_mul(20),
                available: pool.remaining(),
            });
        }
        let mut rejectors = Vec::with_capacity(n);
        for i in 0..n {
            let x = usize::from(pool.u16("block x")?);
            let y = usize::from(pool.u16("block y")?);
            let w = usize::from(pool.u16("block width")?);
            let h = usize::from(pool.u16("block height")?);
            let cells = usize::from(pool.u8("block cells")?);
            if pool.u8("reserved")? != 0 || pool.u16("reserved")? != 0 {
                return Err(malformed(format!("rejector {i} of branch {b}: reserved bytes are not zero")));
            }
            let cut = pool.finite_f32("cut")?;
            let scale = pool.finite_f32("weight scale")?;
            let aspect = if h == w {
                BlockAspect::Square
            } else if h == 2 * w {
                BlockAspect::Tall
            } else if h == w / 2 {
                BlockAspect::Wide
            } else {
                return Err(malformed(format!("rejector {i} of branch {b}: a {w}x{h} block is no aspect of Ψ")));
            };
            let shape = BlockShape::from_options(&BlockShapeOptions { width_px: w, cells, aspect })
                .map_err(|e| malformed(format!("rejector {i} of branch {b}: {e}")))?;
            let len = shape.descriptor_len(bins);
            let q = all_weights.get(used..used + len).ok_or_else(|| {
                malformed(format!("rejector {i} of branch {b} needs weights past the {weight_count} stored"))
            })?;
            used += len;
            canonical(scale, q).map_err(|e| malformed(format!("rejector {i} of branch {b}: {e}")))?;
            let weights = q.iter().map(|&v| f32::from(v as i8) * scale).collect();
            rejectors.push(Rejector { x, y, shape, weights, cut });
        }
        pools.push(rejectors);
    }
    pool.finish()?;
    if used != weight_count {
        return Err(malformed(format!("{} stored weights are not used by any rejector", weight_count - used)));
    }

    let mut ensm = blob.section_reader(b"ENSM")?;
    let count = ensm.count("cascades", MAX_CASCADES)?;
    let phi = ensm.u16_vec(count.saturating_mul(nodes), "cascade entries", MAX_CASCADES * MAX_NODES)?;
    ensm.finish()?;
    let ensemble = Ensemble::from_phi(nodes.max(1), phi)?;
    let model = Cascades::new(binning, (views, phases), classes, Tree { children }, pools, ensemble)?
        .with_hist_grid(hist_grid)?;
    if blob.sections().all(|(t, _)| &t != b"VRFY") {
        return Ok(model);
    }
    let mut vrfy = blob.section_reader(b"VRFY")?;
    let bias = vrfy.finite_f32("verifier bias")?;
    let platt = (vrfy.finite_f32("verifier Platt a")?, vrfy.finite_f32("verifier Platt b")?);
    let box_scale = vrfy.finite_f32("verifier box scale")?;
    let scale = vrfy.finite_f32("verifier weight scale")?;
    let count = vrfy.count("verifier weights", Verifier::dims(MAX_BINS))?;
    let q = vrfy.bytes(count, "verifier weights")?;
    canonical(scale, q).map_err(|e| malformed(format!("window verifier: {e}")))?;
    let weights: Vec<f32> = q.iter().map(|&b| f32::from(b as i8) * scale).collect();
    vrfy.finish()?;
    let bins = model.binning().bins();
    model.with_verifier(Verifier::new(bins, weights, bias, platt, box_scale)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    #[test]
    fn quantised_weights_are_stable_and_close() {
        let w: Vec<f32> = (0..81).map(|i| ((i as f32) * 0.37).sin() * 0.8).collect();
        let (scale, q) = quantise(&w);
        assert_eq!(scale.log2().fract(), 0.0, "scale {scale} is not a power of two");
        let back: Vec<f32> = q.iter().map(|&v| f32::from(v) * scale).collect();
        for (a, b) in w.iter().zip(&back) {
            assert!((a - b).abs() <= scale / 2.0 + 1e-7);
        }
        assert!(q.iter().any(|&v| v.unsigned_abs() > 63));
        assert_eq!(quantise(&back), (scale, q));
        assert_eq!(quantise(&[0.0, 0.0]), (0.0, vec![0, 0]));
    }

    /// The toy model of the cascade tests with arbitrary weights on its rejectors.
    fn model() -> Cascades {
        let toy = crate::cascade::tests::toy();
        let pools = toy
            .pools()
            .iter()
            .enumerate()
            .map(|(b, p)| {
                p.iter()
                    .enumerate()
                    .map(|(i, r)| Rejector {
                        weights: (0..r.weights.len())
                            .map(|k| ((k + 7 * b + 3 * i) as f32 * 0.91).cos() * 0.3)
                            .collect(),
                        ..r.clone()
                    })
                    .collect()
            })
            .collect();
        Cascades::new(*toy.binning(), (1, 3), toy.classes().to_vec(), toy.tree().clone(), pools, toy.ensemble().clone())
            .unwrap()
    }

    /// `model()` with a window verifier of arbitrary weights.
    fn verified() -> Cascades {
        let m = model();
        let bins = m.binning().bins();
        let w = (0..Verifier::dims(bins)).map(|k| ((k as f32) * 0.37).sin() * 0.05).collect();
        m.with_verifier(Verifier::new(bins, w, -0.5, (1.5, 0.25), 1.2).unwrap()).unwrap()
    }

    #[test]
    fn a_verifier_round_trips_and_its_section_is_checked() {
        let m = verified();
        let bytes = to_bytes(&m).unwrap();
        let back = from_bytes(&bytes).unwrap();
        let (v, u) = (m.verifier().unwrap(), back.verifier().unwrap());
        assert_eq!((u.bias(), u.platt(), u.box_scale()), (-0.5, (1.5, 0.25), 1.2));
        for (a, b) in v.weights().iter().zip(u.weights()) {
            assert!((a - b).abs() <= 0.05 / 127.0, "{a} vs {b}");
        }
        assert_eq!(to_bytes(&back).unwrap(), bytes);
        // Without the section, the same model without a verifier.
        assert_eq!(from_bytes(&to_bytes(&model()).unwrap()).unwrap().verifier(), None);
        let good = Container::parse(&bytes).unwrap().section(b"VRFY").unwrap().to_vec();
        let with = |vrfy: Vec<u8>| {
            let c = Container::parse(&bytes).unwrap();
            let mut w = ContainerWriter::new(ModelKind::Cascades);
            for (t, b) in c.sections() {
                w.add_section(&t, if &t == b"VRFY" { vrfy.clone() } else { b.to_vec() }).unwrap();
            }
            from_bytes(&w.to_bytes())
        };
        assert!(with(good.clone()).is_ok());
        // A weight short, a NaN bias, Platt's a negative, a box scale of 5, a count past the limit.
        let mut short = good.clone();
        let n = u32::from_le_bytes(short[20..24].try_into().unwrap());
        short[20..24].copy_from_slice(&(n - 1).to_le_bytes());
        short.pop();
        assert!(matches!(with(short), Err(Error::Malformed { .. })));
        let mut nan = good.clone();
        nan[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(with(nan).is_err());
        let mut negative = good.clone();
        negative[4..8].copy_from_slice(&(-1.0f32).to_le_bytes());
        assert!(matches!(with(negative), Err(Error::Malformed { .. })));
        let mut big = good.clone();
        big[12..16].copy_from_slice(&5.0f32.to_le_bytes());
        assert!(matches!(with(big), Err(Error::Malformed { .. })));
        let mut huge = good.clone();
        huge[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(with(huge).is_err());
        // A scale that is not a power of two, or a step past 127: not what `quantise` writes.
        let mut odd = good.clone();
        let scale = f32::from_le_bytes(odd[16..20].try_into().unwrap());
        odd[16..20].copy_from_slice(&(scale * 3.0).to_le_bytes());
        assert!(matches!(with(odd), Err(Error::Malformed { .. })));
        let mut step = good.clone();
        step[24] = 0x80;
        assert!(matches!(with(step), Err(Error::Malformed { .. })));
        let mut long = good;
        long.push(0);
        assert!(with(long).is_err());
    }

    /// The blob of `model()` with section `tag` replaced by `bytes`.
    fn with_section(tag: &[u8; 4], bytes: Vec<u8>) -> Vec<u8> {
        let good = to_bytes(&model()).unwrap();
        let c = Container::parse(&good).unwrap();
        let mut w = ContainerWriter::new(ModelKind::Cascades);
        for (t, b) in c.sections() {
            w.add_section(&t, if &t == tag { bytes.clone() } else { b.to_vec() }).unwrap();
        }
        w.to_bytes()
    }

    fn section(tag: &[u8; 4]) -> Vec<u8> {
        let good = to_bytes(&model()).unwrap();
        Container::parse(&good).unwrap().section(tag).unwrap().to_vec()
    }

    #[test]
    fn a_model_round_trips_through_its_blob() {
        let m = model();
        let bytes = to_bytes(&m).unwrap();
        let back = from_bytes(&bytes).unwrap();
        // Quantisation moves weights by at most half a step; everything else is exact.
        assert_eq!(
            (back.tree(), back.classes(), back.ensemble(), back.grid()),
            (m.tree(), m.classes(), m.ensemble(), m.grid())
        );
        for (p, q) in m.pools().iter().zip(back.pools()) {
            for (a, b) in p.iter().zip(q) {
                assert_eq!((a.x, a.y, a.shape, a.cut), (b.x, b.y, b.shape, b.cut));
                let step = a.weights.iter().fold(0.0f32, |m, v| m.max(v.abs())) / 64.0;
                for (u, v) in a.weights.iter().zip(&b.weights) {
                    assert!((u - v).abs() <= step, "{u} vs {v}");
                }
            }
        }
        // A loaded model writes the same bytes back.
        assert_eq!(to_bytes(&back).unwrap(), bytes);
        // The toy model (zero weights) is exact.
        let toy = crate::cascade::tests::toy();
        assert_eq!(from_bytes(&to_bytes(&toy).unwrap()).unwrap(), toy);
    }

    #[test]
    fn the_histogram_grid_round_trips_and_must_fit_the_blocks() {
        let m = model().with_hist_grid(4).unwrap();
        let bytes = to_bytes(&m).unwrap();
        let back = from_bytes(&bytes).unwrap();
        assert_eq!(back.hist_grid_px(), 4);
        assert_eq!(to_bytes(&back).unwrap(), bytes);
        // Grid 1 is the zero of older blobs, and has one encoding.
        assert_eq!(section(b"HEAD")[14..16], [0, 0]);
        let mut head = section(b"HEAD");
        head[14] = 1;
        assert!(matches!(from_bytes(&with_section(b"HEAD", head.clone())), Err(Error::Malformed { .. })));
        // The toy's blocks sit at (8, 8) and (40, 72): off a 16 px grid.
        head[14] = 16;
        let err = from_bytes(&with_section(b"HEAD", head)).unwrap_err();
        assert!(err.to_string().contains("off the 16 px grid"), "{err}");
        assert!(model().with_hist_grid(0).is_err());
    }

    #[test]
    fn every_truncation_and_the_wrong_kind_are_rejected() {
        let bytes = to_bytes(&model()).unwrap();
        for n in 0..bytes.len() {
            assert!(from_bytes(&bytes[..n]).is_err(), "a blob cut to {n} bytes loaded");
        }
        let mut w = ContainerWriter::new(ModelKind::Torus);
        w.add_section(b"HEAD", vec![0; 4]).unwrap();
        assert!(matches!(from_bytes(&w.to_bytes()), Err(Error::WrongKind { .. })));
    }

    #[test]
    fn inconsistent_sections_are_named_errors() {
        let malformed = |b: Vec<u8>| matches!(from_bytes(&b), Err(Error::Malformed { .. }));
        // HEAD: signed flag 2; a binning of 1 bin.
        let mut head = section(b"HEAD");
        head[13] = 2;
        assert!(malformed(with_section(b"HEAD", head)));
        let mut head = section(b"HEAD");
        head[12] = 1;
        assert!(malformed(with_section(b"HEAD", head)));
        // HEAD claims more classes than CLAS holds.
        let mut head = section(b"HEAD");
        head[0] = 4;
        assert!(from_bytes(&with_section(b"HEAD", head)).is_err());
        // CLAS: a NaN.
        let mut clas = section(b"CLAS");
        clas[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(malformed(with_section(b"CLAS", clas)));
        // TREE: the root's second child made a leaf that is already a child of node 3.
        let mut tree = section(b"TREE");
        let n = tree.len();
        tree[n - 4..].copy_from_slice(&1u32.to_le_bytes());
        assert!(malformed(with_section(b"TREE", tree)));
        // POOL: the first rejector's x moved outside the window; a 16x20 block.
        let mut pool = section(b"POOL");
        pool[4..6].copy_from_slice(&90u16.to_le_bytes());
        assert!(malformed(with_section(b"POOL", pool)));
        let mut pool = section(b"POOL");
        pool[10..12].copy_from_slice(&20u16.to_le_bytes());
        assert!(malformed(with_section(b"POOL", pool)));
        // POOL: a pool size far larger than the section.
        let mut pool = section(b"POOL");
        pool[0..4].copy_from_slice(&60_000u32.to_le_bytes());
        assert!(matches!(from_bytes(&with_section(b"POOL", pool)), Err(Error::Truncated { .. })));
        // WGHT: one weight too many, one too few.
        let mut wght = section(b"WGHT");
        let count = u32::from_le_bytes(wght[0..4].try_into().unwrap());
        wght[0..4].copy_from_slice(&(count + 1).to_le_bytes());
        wght.push(0);
        assert!(malformed(with_section(b"WGHT", wght)));
        let mut wght = section(b"WGHT");
        wght[0..4].copy_from_slice(&(count - 1).to_le_bytes());
        wght.pop();
        assert!(malformed(with_section(b"WGHT", wght)));
        // ENSM: a Φ entry past its pool; a count above the limit.
        let mut ensm = section(b"ENSM");
        ensm[4..6].copy_from_slice(&9u16.to_le_bytes());
        assert!(malformed(with_section(b"ENSM", ensm)));
        let mut ensm = section(b"ENSM");
        ensm[0..4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(from_bytes(&with_section(b"ENSM", ensm)), Err(Error::LimitExceeded { .. })));
        // A missing section.
        let good = to_bytes(&model()).unwrap();
        let c = Container::parse(&good).unwrap();
        let mut w = ContainerWriter::new(ModelKind::Cascades);
        for (t, b) in c.sections().filter(|(t, _)| t != b"ENSM") {
            w.add_section(&t, b.to_vec()).unwrap();
        }
        assert!(from_bytes(&w.to_bytes()).is_err());
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Any change to any payload byte, with the checksum made right again so that the parser
        /// itself has to judge it, loads or fails with an error, never a panic; what loads writes
        /// back to the same bytes.
        #[test]
        fn edited_payloads_never_panic(section in 0usize..7, at in any::<prop::sample::Index>(), value in any::<u8>()) {
            let toy = crate::cascade::tests::toy();
            let bins = toy.binning().bins();
            let w = (0..Verifier::dims(bins)).map(|k| ((k as f32) * 0.37).sin() * 0.05).collect();
            let toy = toy.with_verifier(Verifier::new(bins, w, -0.5, (1.5, 0.25), 1.2).unwrap()).unwrap();
            let good = to_bytes(&toy).unwrap();
            let c = Container::parse(&good).unwrap();
            let mut w = ContainerWriter::new(ModelKind::Cascades);
            for (i, (t, b)) in c.sections().enumerate() {
                let mut b = b.to_vec();
                if i == section && !b.is_empty() {
                    let k = at.index(b.len());
                    b[k] = value;
                }
                w.add_section(&t, b).unwrap();
            }
            let bytes = w.to_bytes();
            if let Ok(m) = from_bytes(&bytes) {
                prop_assert_eq!(to_bytes(&m).unwrap(), bytes);
            }
        }
    }
}
