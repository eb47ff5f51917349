//! The shipped cascades blob, `models/cascades-v1.bin`: it loads, has the shape its model card
//! states, classifies without allocating after the first window, and gives the golden votes that
//! `tests/web.rs` checks again in the browser (so native and wasm builds agree to the vote).
//!
//! Set `CASCADE_POSE_BLESS=1` to rewrite `tests/golden/cascades-v1.votes` after retraining (a new
//! blob gets a new version number, so this only happens with a new file).
#![cfg(not(target_arch = "wasm32"))]

#[path = "support/scene.rs"]
mod scene;
mod support;

use cascade_pose::cascade::Scratch;
use cascade_pose::image::GrayImage;
use cascade_pose::model::cascades::from_bytes;
use support::allocations;

const BLOB: &[u8] = include_bytes!("../models/cascades-v1.bin");
const GOLDEN: &str = include_str!("golden/cascades-v1.votes");

#[test]
fn the_shipped_blob_has_the_shape_of_its_card() {
    assert!(BLOB.len() <= 2 * 1024 * 1024, "{} bytes is over the 2 MB budget", BLOB.len());
    let m = from_bytes(BLOB).unwrap();
    assert_eq!(m.classes().len(), 64);
    assert_eq!(m.grid(), (8, 8));
    assert_eq!(m.ensemble().len(), 300);
    assert_eq!(m.binning().bins(), 9);
    assert!(m.pool_sizes().iter().all(|&n| n == 0 || n == 100));
    assert_eq!(cascade_pose::model::cascades::to_bytes(&m).unwrap(), BLOB);
}

#[test]
fn the_shipped_blob_gives_the_golden_votes_without_allocating() {
    let m = from_bytes(BLOB).unwrap();
    let (w, h) = scene::SCENE;
    let img = GrayImage::from_vec(w, h, scene::scene()).unwrap();
    let mut hist = m.histogram();
    hist.compute(&img);
    let mut scratch = Scratch::default();
    m.classify(&hist, 0, 0, 300, &mut scratch).unwrap();
    // Room for the results, so that only the classification is counted.
    let mut all = vec![vec![0u32; 64]; scene::WINDOWS.len()];
    let ((), allocated) = allocations(|| {
        for (out, &(x, y)) in all.iter_mut().zip(&scene::WINDOWS) {
            if let Ok(votes) = m.classify(&hist, x, y, 300, &mut scratch) {
                out.copy_from_slice(votes);
            }
        }
    });
    assert_eq!(allocated, 0, "classifying windows allocated");
    let lines: Vec<String> =
        all.iter().map(|v| v.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")).collect();
    let text = lines.join("\n") + "\n";
    if std::env::var_os("CASCADE_POSE_BLESS").is_some() {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/cascades-v1.votes"), &text).unwrap();
        return;
    }
    assert_eq!(text, GOLDEN, "votes differ from tests/golden/cascades-v1.votes");
    // The figure's window gets votes.
    let first: Vec<u32> = GOLDEN.lines().next().unwrap().split(' ').map(|v| v.parse().unwrap()).collect();
    assert!(first.iter().sum::<u32>() > 0);
}
