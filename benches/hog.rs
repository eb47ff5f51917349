//! Speed of the HOG stages per frame size: gray conversion, gradients + integral orientation
//! histograms, block extraction (every thesis block shape at a 8 px grid of positions, as a detector
//! window scan would read them), and the cell grid the demo draws.
//!
//! `cargo bench --bench hog` prints criterion's figures; compare stages within one run (the machines
//! are shared and noisy).

use cascade_pose::gradient::{row_votes, Binning, BinningOptions, Vote};
use cascade_pose::hog::{l2_hys, BlockShape, IntegralHistogram};
use cascade_pose::image::{GrayImage, RgbaView};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;

/// A deterministic textured RGBA frame (smooth gradients plus noise), so the kernels see every
/// orientation.
fn frame(w: usize, h: usize) -> Vec<u8> {
    let mut s = 0x9E37_79B9u32;
    let mut out = Vec::with_capacity(w * h * 4);
    for y in 0..h {
        for x in 0..w {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            let base = ((x * 3 + y * 5) % 256) as u32;
            let v = ((base + (s >> 28)) % 256) as u8;
            out.extend_from_slice(&[v, v.wrapping_add(40), v / 2, 255]);
        }
    }
    out
}

fn stages(c: &mut Criterion) {
    let binning = Binning::from_options(&BinningOptions::default()).unwrap();
    for (w, h) in [(320usize, 240usize), (640, 480)] {
        let label = format!("{w}x{h}");
        let rgba = frame(w, h);
        let view = RgbaView::new(&rgba, w, h).unwrap();
        let mut gray = GrayImage::default();
        gray.set_from_rgba(&view);
        let mut ih = IntegralHistogram::new(binning);
        ih.compute(&gray);

        let mut group = c.benchmark_group("hog");
        group.throughput(Throughput::Elements((w * h) as u64));
        group.bench_function(BenchmarkId::new("gray", &label), |b| b.iter(|| gray.set_from_rgba(black_box(&view))));
        // One pyramid step of the detector (scale 1.2), bilinear in fixed point.
        let mut smaller = GrayImage::new(w * 5 / 6, h * 5 / 6).unwrap();
        group.bench_function(BenchmarkId::new("resample to 5/6", &label), |b| {
            b.iter(|| smaller.resample_from(black_box(&gray)))
        });
        let mut votes = vec![Vote::default(); w];
        group.bench_function(BenchmarkId::new("gradients+votes", &label), |b| {
            b.iter(|| {
                for y in 0..h {
                    row_votes(black_box(&gray), y, &binning, &mut votes).unwrap();
                }
                black_box(&votes);
            })
        });
        group.bench_function(BenchmarkId::new("gradients+integral", &label), |b| {
            b.iter(|| ih.compute(black_box(&gray)))
        });
        // The detector's models read a 4 px grid: the same votes, a table 16 times smaller.
        let mut grid4 = IntegralHistogram::with_grid(binning, 4).unwrap();
        group.bench_function(BenchmarkId::new("gradients+integral, 4 px grid", &label), |b| {
            b.iter(|| grid4.compute(black_box(&gray)))
        });
        let shapes: Vec<BlockShape> = BlockShape::thesis_space().collect();
        let mut desc = vec![0.0f32; 3 * 3 * 9];
        let positions: Vec<(usize, usize)> =
            (0..h - 64).step_by(8).flat_map(|y| (0..w - 32).step_by(8).map(move |x| (x, y))).collect();
        group.throughput(Throughput::Elements((positions.len() * shapes.len()) as u64));
        group.bench_function(BenchmarkId::new("blocks(18 shapes, 8px grid)", &label), |b| {
            b.iter(|| {
                for &(x, y) in &positions {
                    for s in &shapes {
                        let d = &mut desc[..s.descriptor_len(9)];
                        ih.block(x, y, s, d).unwrap();
                        black_box(&d);
                    }
                }
            })
        });
        // Baseline for the integral histogram: the same 32x32 2x2-cell blocks summed pixel by pixel
        // from precomputed votes (what a detector without integral histograms does per block).
        let shape =
            shapes.iter().find(|s| s.width_px() == 32 && s.height_px() == 32 && s.cells() == 2).copied().unwrap();
        let mut all_votes = vec![Vote::default(); w * h];
        for (y, row) in all_votes.chunks_exact_mut(w).enumerate() {
            row_votes(&gray, y, &binning, row).unwrap();
        }
        group.throughput(Throughput::Elements(positions.len() as u64));
        group.bench_function(BenchmarkId::new("blocks 32x32 by integral", &label), |b| {
            b.iter(|| {
                for &(x, y) in &positions {
                    ih.block(x, y, &shape, &mut desc[..36]).unwrap();
                    black_box(&desc);
                }
            })
        });
        group.bench_function(BenchmarkId::new("blocks 32x32 by direct sum (baseline)", &label), |b| {
            b.iter(|| {
                for &(x, y) in &positions {
                    let d = &mut desc[..36];
                    d.fill(0.0);
                    for py in y..y + 32 {
                        for (px, v) in all_votes[py * w + x..py * w + x + 32].iter().enumerate() {
                            let cell = ((py - y) / 16 * 2 + px / 16) * 9;
                            d[cell + v.bin as usize] += v.w0 as f32;
                            d[cell + (v.bin as usize + 1) % 9] += v.w1 as f32;
                        }
                    }
                    l2_hys(d);
                    black_box(&d);
                }
            })
        });
        let mut cells = vec![0.0f32; (w / 8) * (h / 8) * 9];
        group.throughput(Throughput::Elements((w * h) as u64));
        group.bench_function(BenchmarkId::new("cell grid 8px", &label), |b| {
            b.iter(|| ih.cell_grid(8, black_box(&mut cells)).unwrap())
        });
        group.finish();
    }
}

criterion_group!(benches, stages);
criterion_main!(benches);
