//! A deterministic synthetic scene shared by the native and the browser tests of the shipped
//! cascades: a 256x224 gray frame with a stick figure (a bright head, torso and legs) on a textured
//! background, and the windows the tests classify. Plain integer arithmetic, so every platform
//! draws the same pixels.

/// Frame size.
pub const SCENE: (usize, usize) = (256, 224);

/// Top-left corners of the 96x160 windows classified: on the figure, beside it, and in the
/// texture.
pub const WINDOWS: [(usize, usize); 4] = [(80, 30), (84, 34), (150, 40), (0, 60)];

/// The scene's gray pixels.
pub fn scene() -> Vec<u8> {
    let (w, h) = SCENE;
    let mut px: Vec<u8> = (0..w * h).map(|i| (40 + (i * 7919 % 61) + (i / w) % 23) as u8).collect();
    let mut fill = |x0: usize, y0: usize, x1: usize, y1: usize, v: u8| {
        for y in y0..y1 {
            for x in x0..x1 {
                px[y * w + x] = v;
            }
        }
    };
    fill(120, 62, 136, 80, 210); // head, top at y = 62 (window y 32)
    fill(114, 80, 142, 120, 190); // torso
    fill(104, 82, 112, 118, 180); // arms
    fill(144, 82, 152, 118, 180);
    fill(116, 120, 126, 158, 170); // legs, feet at y = 158 (window y 128)
    fill(132, 120, 142, 158, 170);
    px
}
