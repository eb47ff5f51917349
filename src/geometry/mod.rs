//! Scene geometry: cameras that look at a person from a viewpoint (θ, φ) and project 3D poses to the
//! image ([`camera`]); homographies from point pairs, vanishing points, the horizon and the
//! projection through a vertical plane between two views (thesis ch. 4, appendix A,
//! [`homography`]); and a scene's calibration read from JSON, H_g, H_h, v_Z and the horizon
//! ([`calibration`]). The demo's click-points calibration tool (`www/calibrate.js`) writes its
//! documents and validates them through `wasm::Calibration`.

pub mod calibration;
pub mod camera;
pub mod homography;
