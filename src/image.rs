//! Frame views and gray images: the borrowed RGBA frame that enters the library, its conversion to
//! 8-bit gray, and bilinear resampling.
//!
//! Coordinates are pixels, x right, y down, with the origin at the top-left corner of the top-left
//! pixel; pixel (x, y) covers [x, x+1) x [y, y+1) and its centre is (x + 0.5, y + 0.5).

use crate::error::{Error, Result};

/// The largest frame side accepted, in pixels. 8192 covers 8K video; the cap keeps a bad width or height
/// from JS (say 2^31) from turning into a multi-gigabyte allocation inside wasm's 4 GiB address space.
pub const MAX_FRAME_SIDE_PX: usize = 8192;

/// Checks that a frame of `width` x `height` pixels is one the library accepts.
///
/// # Errors
/// [`Error::FrameSize`] if a side is zero or above [`MAX_FRAME_SIDE_PX`].
pub fn check_frame_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_FRAME_SIDE_PX || height > MAX_FRAME_SIDE_PX {
        return Err(Error::FrameSize { width, height, max: MAX_FRAME_SIDE_PX });
    }
    Ok(())
}

/// A borrowed, tightly packed RGBA frame (4 bytes per pixel, rows top to bottom), as in a browser's
/// `ImageData`. Validated on construction: its size is usable and the buffer holds exactly
/// `width * height * 4` bytes.
#[derive(Debug, Clone, Copy)]
pub struct RgbaView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
}

impl<'a> RgbaView<'a> {
    /// Wraps `data` as a `width` x `height` RGBA frame.
    ///
    /// # Errors
    /// [`Error::FrameSize`] for an unusable size, [`Error::BufferLength`] if `data` is not exactly
    /// `width * height * 4` bytes long.
    pub fn new(data: &'a [u8], width: usize, height: usize) -> Result<Self> {
        check_frame_size(width, height)?;
        let expected = width * height * 4;
        if data.len() != expected {
            return Err(Error::BufferLength { width, height, expected, actual: data.len() });
        }
        Ok(Self { data, width, height })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The RGBA bytes, row-major.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
}

/// An owned 8-bit gray image whose buffer is reused when it is resized, so per-frame code allocates
/// only when a frame is larger than any before it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl GrayImage {
    /// A black image of the given size.
    ///
    /// # Errors
    /// [`Error::FrameSize`] for an unusable size.
    pub fn new(width: usize, height: usize) -> Result<Self> {
        check_frame_size(width, height)?;
        Ok(Self { width, height, data: vec![0; width * height] })
    }

    /// Wraps row-major gray bytes.
    ///
    /// # Errors
    /// [`Error::FrameSize`] for an unusable size, [`Error::BufferLength`] if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self> {
        check_frame_size(width, height)?;
        if data.len() != width * height {
            return Err(Error::BufferLength { width, height, expected: width * height, actual: data.len() });
        }
        Ok(Self { width, height, data })
    }

    /// Changes the size, keeping the allocation when it is large enough. Pixel values are unspecified
    /// afterwards (callers overwrite them).
    ///
    /// # Errors
    /// [`Error::FrameSize`] for an unusable size; the image is unchanged then.
    pub fn resize(&mut self, width: usize, height: usize) -> Result<()> {
        check_frame_size(width, height)?;
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
        Ok(())
    }

    /// Width in pixels (0 for a default-constructed image).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels (0 for a default-constructed image).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major pixels.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Row-major pixels, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Row `y`. Panics if `y >= height` (an internal index, never user input).
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// The pixel at (x, y). Panics out of bounds (an internal index, never user input).
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    /// Converts an RGBA frame to gray into `self` (resized to the frame), with the BT.601 luma weights
    /// in 8.8 fixed point: `(77 R + 150 G + 29 B + 128) >> 8`. Alpha is ignored.
    ///
    /// # Allocations
    /// None unless the frame is larger than any this image held before.
    pub fn set_from_rgba(&mut self, frame: &RgbaView<'_>) {
        // The view was validated, so its size is usable.
        self.width = frame.width();
        self.height = frame.height();
        self.data.resize(self.width * self.height, 0);
        for (g, px) in self.data.iter_mut().zip(frame.data().chunks_exact(4)) {
            let luma = 77 * u32::from(px[0]) + 150 * u32::from(px[1]) + 29 * u32::from(px[2]) + 128;
            *g = (luma >> 8) as u8;
        }
    }

    /// Resamples `src` into `self` at `self`'s current size with bilinear interpolation between pixel
    /// centres (edge pixels replicated). Meant for downscaling by factors up to 2 (pyramid steps);
    /// larger factors alias.
    ///
    /// Fixed point: source positions in 16.16, weights in 1/256, rounded once at the end; integer
    /// arithmetic, so every platform gets the same pixels.
    ///
    /// # Allocations
    /// Its row buffers; [`GrayImage::resample_from_with`] reuses a [`Resampler`]'s.
    pub fn resample_from(&mut self, src: &GrayImage) {
        self.resample_from_with(src, &mut Resampler::default());
    }

    /// As [`GrayImage::resample_from`], with the row buffers of `scratch` (which grow only for a
    /// wider image than any before). Separable: each source row is blended across once into 16-bit
    /// sums, and each output row is the blend of two of those, a loop the compiler vectorises;
    /// the pixels are exactly those of blending the four neighbours of every output pixel.
    pub fn resample_from_with(&mut self, src: &GrayImage, scratch: &mut Resampler) {
        let (sw, sh) = (src.width, src.height);
        let (dw, dh) = (self.width, self.height);
        if dw == 0 || dh == 0 || sw == 0 || sh == 0 {
            return;
        }
        // Position of destination pixel centre i in the source, 16.16: (i + 0.5) * s - 0.5,
        // clamped to the first and last pixel centres.
        let position = |i: usize, src_len: usize, dst_len: usize| -> (usize, usize, u32) {
            let p = ((2 * i as i64 + 1) * ((src_len as i64) << 16) / (2 * dst_len as i64) - (1 << 15))
                .clamp(0, ((src_len as i64) - 1) << 16);
            let p0 = (p >> 16) as usize;
            (p0, (p0 + 1).min(src_len - 1), ((p >> 8) & 0xFF) as u32)
        };
        let Resampler { columns, rows, held } = scratch;
        columns.clear();
        columns.extend((0..dw).map(|x| {
            let (x0, x1, wx) = position(x, sw, dw);
            (x0 as u32, x1 as u32, wx)
        }));
        rows.resize(2 * dw, 0);
        *held = [usize::MAX; 2];
        for y in 0..dh {
            let (y0, y1, wy) = position(y, sh, dh);
            // Source rows y0 and y1 blended across into the two row buffers; y0 and y1 never
            // decrease, so a row is blended once unless the scale is below 1/2.
            for (slot, want) in [(0usize, y0), (1, y1)] {
                if held[slot] == want {
                    continue;
                }
                let other = 1 - slot;
                if held[other] == want {
                    let (a, b) = rows.split_at_mut(dw);
                    if slot == 0 {
                        a.copy_from_slice(b);
                    } else {
                        b.copy_from_slice(a);
                    }
                } else {
                    let r = src.row(want);
                    let out = &mut rows[slot * dw..(slot + 1) * dw];
                    for (o, &(x0, x1, wx)) in out.iter_mut().zip(columns.iter()) {
                        *o = u32::from(r[x0 as usize]) * (256 - wx) + u32::from(r[x1 as usize]) * wx;
                    }
                }
                held[slot] = want;
            }
            let (top, bottom) = rows.split_at(dw);
            let out = &mut self.data[y * dw..(y + 1) * dw];
            for ((o, &t), &b) in out.iter_mut().zip(top.iter()).zip(bottom.iter()) {
                *o = ((t * (256 - wy) + b * wy + (1 << 15)) >> 16) as u8;
            }
        }
    }
}

/// The row buffers of [`GrayImage::resample_from_with`], kept from frame to frame.
#[derive(Debug, Clone, Default)]
pub struct Resampler {
    /// Per output column: the two source columns and the weight of the second, in 1/256.
    columns: Vec<(u32, u32, u32)>,
    /// Two source rows blended across, in 1/256 (`[top | bottom]`, each the output's width).
    rows: Vec<u32>,
    /// Which source rows `rows` holds.
    held: [usize; 2],
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    #[test]
    fn rejects_bad_sizes_and_lengths() {
        assert!(matches!(RgbaView::new(&[], 0, 0), Err(Error::FrameSize { .. })));
        assert!(matches!(RgbaView::new(&[0; 4], 1, 0), Err(Error::FrameSize { .. })));
        assert!(matches!(RgbaView::new(&[0; 4], MAX_FRAME_SIDE_PX + 1, 1), Err(Error::FrameSize { .. })));
        assert_eq!(
            RgbaView::new(&[0; 15], 2, 2).unwrap_err(),
            Error::BufferLength { width: 2, height: 2, expected: 16, actual: 15 }
        );
        assert!(RgbaView::new(&[0; 17], 2, 2).is_err());
        assert!(RgbaView::new(&[0; 16], 2, 2).is_ok());
        assert!(GrayImage::from_vec(3, 1, vec![0; 2]).is_err());
    }

    #[test]
    fn gray_uses_bt601_weights() {
        let rgba = [255, 0, 0, 255, 0, 255, 0, 0, 0, 0, 255, 7, 255, 255, 255, 0];
        let view = RgbaView::new(&rgba, 2, 2).unwrap();
        let mut gray = GrayImage::default();
        gray.set_from_rgba(&view);
        // 77*255+128 >> 8 = 77, 150*255+128 >> 8 = 149, 29*255+128 >> 8 = 29, 256*255+128 >> 8 = 255.
        assert_eq!(gray.data(), &[77, 149, 29, 255]);
        assert_eq!((gray.width(), gray.height()), (2, 2));
    }

    #[test]
    fn resample_keeps_constant_and_halves_a_ramp() {
        let mut dst = GrayImage::new(4, 2).unwrap();
        dst.resample_from(&GrayImage::from_vec(8, 4, vec![90; 32]).unwrap());
        assert!(dst.data().iter().all(|&v| v == 90));

        // A horizontal ramp 0, 10, ..., 70 halved: output centres fall between input pixel pairs.
        let ramp: Vec<u8> = (0..8).map(|x| (x * 10) as u8).collect();
        let mut half = GrayImage::new(4, 1).unwrap();
        half.resample_from(&GrayImage::from_vec(8, 1, ramp).unwrap());
        assert_eq!(half.data(), &[5, 25, 45, 65]);
    }

    #[test]
    fn resampling_gives_the_pixels_of_the_per_pixel_division_at_any_sizes() {
        // The reference: every position by its own division, as the function is specified.
        fn reference(src: &GrayImage, w: usize, h: usize) -> Vec<u8> {
            let position = |i: usize, src_len: usize, dst_len: usize| {
                let p = ((2 * i as i64 + 1) * ((src_len as i64) << 16) / (2 * dst_len as i64) - (1 << 15))
                    .clamp(0, ((src_len as i64) - 1) << 16);
                let p0 = (p >> 16) as usize;
                (p0, (p0 + 1).min(src_len - 1), ((p >> 8) & 0xFF) as u32)
            };
            let mut out = Vec::with_capacity(w * h);
            for y in 0..h {
                let (y0, y1, wy) = position(y, src.height(), h);
                for x in 0..w {
                    let (x0, x1, wx) = position(x, src.width(), w);
                    let top = u32::from(src.get(x0, y0)) * (256 - wx) + u32::from(src.get(x1, y0)) * wx;
                    let bottom = u32::from(src.get(x0, y1)) * (256 - wx) + u32::from(src.get(x1, y1)) * wx;
                    out.push(((top * (256 - wy) + bottom * wy + (1 << 15)) >> 16) as u8);
                }
            }
            out
        }
        let mut s = 12345u32;
        for (sw, sh, w, h) in [
            (640, 480, 533, 400),
            (641, 37, 534, 30),
            (7, 5, 3, 2),
            (1, 1, 1, 1),
            (100, 3, 99, 3),
            (96, 160, 80, 133),
            (3, 2, 7, 5),
            (320, 240, 640, 480),
        ] {
            let px: Vec<u8> = (0..sw * sh)
                .map(|_| {
                    s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    (s >> 24) as u8
                })
                .collect();
            let src = GrayImage::from_vec(sw, sh, px).unwrap();
            let mut dst = GrayImage::new(w, h).unwrap();
            dst.resample_from(&src);
            assert_eq!(dst.data(), reference(&src, w, h), "{sw}x{sh} -> {w}x{h}");
        }
    }

    #[test]
    fn resize_reuses_and_validates() {
        let mut g = GrayImage::new(4, 4).unwrap();
        assert!(g.resize(0, 4).is_err());
        assert_eq!((g.width(), g.height()), (4, 4));
        g.resize(2, 3).unwrap();
        assert_eq!(g.data().len(), 6);
    }
}
