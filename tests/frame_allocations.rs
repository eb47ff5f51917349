//! The per-frame path allocates nothing: after the first frame of a size, `FrameProcessor::process`
//! and a pyramid rebuild make no allocation. Native only (counting allocator).
#![cfg(not(target_arch = "wasm32"))]

mod support;
use support::allocations;

use cascade_pose::image::GrayImage;
use cascade_pose::pipeline::{FrameOptions, FrameProcessor};
use cascade_pose::pyramid::{Pyramid, PyramidOptions, PyramidSpec};

#[test]
fn processing_frames_of_a_seen_size_allocates_nothing() {
    let mut p = FrameProcessor::new(&FrameOptions::default()).unwrap();
    p.set_frame_size(320, 240).unwrap();
    for (i, b) in p.input_mut().iter_mut().enumerate() {
        *b = (i * 31 % 251) as u8;
    }
    p.process().unwrap();
    for frame in 0..3u8 {
        p.input_mut().iter_mut().for_each(|b| *b = b.wrapping_add(frame));
        let (result, n) = allocations(|| p.process());
        result.unwrap();
        assert_eq!(n, 0, "frame {frame} allocated {n} times");
    }
    // A smaller frame reuses the buffers too.
    let (result, n) = allocations(|| p.set_frame_size(160, 120).and_then(|()| p.process()));
    result.unwrap();
    assert_eq!(n, 0);
}

#[test]
fn rebuilding_a_pyramid_allocates_nothing() {
    let spec = PyramidSpec::from_options(&PyramidOptions::default()).unwrap();
    let mut pyramid = Pyramid::new(spec);
    let base = GrayImage::from_vec(640, 480, (0..640 * 480).map(|i| (i % 256) as u8).collect()).unwrap();
    pyramid.build(&base);
    let (_, n) = allocations(|| pyramid.build(&base));
    assert_eq!(n, 0);
    assert!(pyramid.levels().len() >= 5);
}

#[test]
fn detecting_in_frames_of_a_seen_size_allocates_nothing() {
    use cascade_pose::detect::{DetectOptions, Detector};
    let model = cascade_pose::model::cascades::from_bytes(include_bytes!("../models/cascades-v3.bin")).unwrap();
    // A low score, so that the frames have candidates and kept people to allocate for.
    let options =
        DetectOptions { cascades: 20, filter_cascades: 5, stride_px: 16, min_score: 0.05, ..DetectOptions::default() };
    let mut d = Detector::new(model, &options).unwrap();
    let frame = |k: usize| {
        GrayImage::from_vec(200, 240, (0..200 * 240).map(|i| ((i * 31 + k * 7) % 251) as u8).collect()).unwrap()
    };
    let mut out = Vec::with_capacity(16);
    d.detect(&frame(0), &mut out).unwrap();
    let mut found = 0;
    for k in 1..6 {
        let f = frame(k);
        let (result, n) = allocations(|| d.detect(&f, &mut out));
        result.unwrap();
        assert_eq!(n, 0, "frame {k} allocated {n} times");
        found += out.len();
    }
    // The path that keeps people ran too.
    assert!(found > 0);
}
