#![doc = include_str!("../README.md")]
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod cascade;
pub mod detect;
pub mod error;
pub mod geometry;
pub mod gradient;
pub mod hog;
pub mod image;
pub mod model;
pub mod pipeline;
pub mod poseset;
pub mod pyramid;
pub mod regress;
pub mod rng;
pub mod skeleton;
pub mod torus;
pub mod track;
#[cfg(feature = "train")]
pub mod train;
pub mod verify;
pub mod window;

#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use error::{Error, Result};

/// The library version, from Cargo.toml.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
