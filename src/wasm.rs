//! The JavaScript surface: the only file with `#[wasm_bindgen]`. Thin wrappers that convert JS values,
//! call the core and turn its errors into JS exceptions with the core's message.
//!
//! Frames enter through a buffer that wasm owns: JS writes the RGBA bytes of a frame straight into
//! `new Uint8Array(memory.buffer, p.inputPtr(), p.inputLen())` (one copy, no intermediate) and calls
//! `p.process()`. Views into wasm memory are detached when the memory grows, so JS rebuilds them
//! every frame; they are cheap.

use crate::detect::{DetectOptions, Detection, Detector};
use crate::gradient::BinningOptions;
use crate::image::{GrayImage, RgbaView};
use crate::pipeline::{FrameOptions, FrameProcessor as CoreProcessor};
use crate::skeleton::JOINT_NAMES;
use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;

fn js_error(e: crate::Error) -> JsError {
    JsError::new(&e.to_string())
}

/// `performance.now()` of whichever global this runs in (window, worker or Node), looked up once so
/// that timing a frame creates no JS values; `Date.now()` where there is no `performance`.
struct Clock(Option<(JsValue, js_sys::Function)>);

impl Clock {
    fn new() -> Self {
        let performance = js_sys::Reflect::get(&js_sys::global(), &JsValue::from_str("performance")).ok();
        Clock(performance.and_then(|p| {
            let now = js_sys::Reflect::get(&p, &JsValue::from_str("now")).ok()?.dyn_into::<js_sys::Function>().ok()?;
            Some((p, now))
        }))
    }

    fn now_ms(&self) -> f64 {
        self.0.as_ref().and_then(|(p, now)| now.call0(p).ok()?.as_f64()).unwrap_or_else(js_sys::Date::now)
    }
}

/// The library version.
#[wasm_bindgen]
pub fn version() -> String {
    crate::VERSION.to_string()
}

/// Options accepted by `new FrameProcessor(options)`; every field optional.
#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
struct JsFrameOptions {
    cell_size_px: Option<f64>,
    bins: Option<f64>,
    signed: Option<bool>,
}

impl JsFrameOptions {
    const KEYS: &'static [&'static str] = &["cellSizePx", "bins", "signed"];
}

/// serde-wasm-bindgen reads only the fields a struct declares, so a misspelt option would be silently
/// ignored; this names it instead.
/// Options of `what` from a JS object (all optional; `undefined` or `null` for the defaults), with
/// every key checked against `known` first.
fn js_options<T: Default + serde::de::DeserializeOwned>(
    options: JsValue,
    known: &[&str],
    what: &str,
) -> Result<T, JsError> {
    if options.is_undefined() || options.is_null() {
        return Ok(T::default());
    }
    reject_unknown_keys(&options, known)?;
    serde_wasm_bindgen::from_value(options).map_err(|e| JsError::new(&format!("invalid {what} options: {e}")))
}

fn reject_unknown_keys(options: &JsValue, known: &[&str]) -> Result<(), JsError> {
    let object = options.dyn_ref::<js_sys::Object>().ok_or_else(|| JsError::new("options must be an object"))?;
    for key in js_sys::Object::keys(object).iter() {
        let key = key.as_string().unwrap_or_default();
        if !known.contains(&key.as_str()) {
            return Err(JsError::new(&format!("unknown option `{key}`; the options are {}", known.join(", "))));
        }
    }
    Ok(())
}

/// A JS number that must be a non-negative integer (sizes, counts).
fn to_index(name: &'static str, v: f64) -> Result<usize, JsError> {
    if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64 {
        Ok(v as usize)
    } else {
        Err(js_error(crate::Error::InvalidOption { name, value: v.to_string(), expected: "a non-negative integer" }))
    }
}

/// Copies the RGBA bytes of a JS frame (an `ImageData` or `{data, width, height}`) into `rgba`, the
/// one copy into wasm memory, and returns its size; `what` names the call in errors.
fn copy_rgba(frame: &JsValue, rgba: &mut Vec<u8>, what: &str) -> Result<(usize, usize), JsError> {
    const SHAPE: &str =
        "an ImageData or {data, width, height} with data a Uint8Array or Uint8ClampedArray of RGBA bytes";
    if !frame.is_object() {
        return Err(JsError::new(&format!("{what}: frame must be {SHAPE}")));
    }
    let number = |key: &'static str| {
        property(frame, key)
            .as_f64()
            .ok_or_else(|| JsError::new(&format!("{what}: frame.{key} must be a number; frame must be {SHAPE}")))
            .and_then(|v| to_index(key, v))
    };
    let (w, h) = (number("width")?, number("height")?);
    crate::image::check_frame_size(w, h).map_err(js_error)?;
    let data = property(frame, "data");
    let bytes = if let Some(a) = data.dyn_ref::<js_sys::Uint8ClampedArray>() {
        js_sys::Uint8Array::new_with_byte_offset_and_length(&a.buffer(), a.byte_offset(), a.length())
    } else if let Some(a) = data.dyn_ref::<js_sys::Uint8Array>() {
        a.clone()
    } else {
        return Err(JsError::new(&format!(
            "{what}: frame.data must be a Uint8Array or Uint8ClampedArray; frame must be {SHAPE}"
        )));
    };
    let expected = w * h * 4;
    if bytes.length() as usize != expected {
        let e = crate::Error::BufferLength { width: w, height: h, expected, actual: bytes.length() as usize };
        return Err(js_error(e));
    }
    rgba.resize(expected, 0);
    bytes.copy_to(rgba);
    Ok((w, h))
}

/// Milliseconds spent in each stage of the last `process()`.
#[derive(Debug, Default, Clone, Copy, Serialize)]
struct StageMs {
    gray: f64,
    /// Gradients, votes and integral histograms.
    integral: f64,
    cells: f64,
    total: f64,
}

/// Computes HOG features of frames in wasm: gray conversion, gradients, integral orientation
/// histograms and per-cell orientation glyphs.
#[wasm_bindgen]
pub struct FrameProcessor {
    core: CoreProcessor,
    stage_ms: StageMs,
    clock: Clock,
}

#[wasm_bindgen]
impl FrameProcessor {
    /// `new FrameProcessor({cellSizePx = 8, bins = 9, signed = false})`. Throws on an invalid or
    /// unknown option.
    #[wasm_bindgen(constructor)]
    pub fn new(options: JsValue) -> Result<FrameProcessor, JsError> {
        let opts: JsFrameOptions = js_options(options, JsFrameOptions::KEYS, "FrameProcessor")?;
        let defaults = FrameOptions::default();
        let options = FrameOptions {
            cell_px: match opts.cell_size_px {
                Some(v) => to_index("cellSizePx", v)?,
                None => defaults.cell_px,
            },
            binning: BinningOptions {
                bins: match opts.bins {
                    Some(v) => to_index("bins", v)?,
                    None => defaults.binning.bins,
                },
                signed: opts.signed.unwrap_or(defaults.binning.signed),
            },
        };
        Ok(Self {
            core: CoreProcessor::new(&options).map_err(js_error)?,
            stage_ms: StageMs::default(),
            clock: Clock::new(),
        })
    }

    /// Sizes the input buffer for `width` x `height` RGBA frames. Throws for a zero or too large side.
    #[wasm_bindgen(js_name = setFrameSize)]
    pub fn set_frame_size(&mut self, width: f64, height: f64) -> Result<(), JsError> {
        let (w, h) = (to_index("width", width)?, to_index("height", height)?);
        self.core.set_frame_size(w, h).map_err(js_error)
    }

    /// Byte offset of the RGBA input buffer in `memory.buffer`.
    #[wasm_bindgen(js_name = inputPtr)]
    pub fn input_ptr(&mut self) -> usize {
        self.core.input_mut().as_ptr() as usize
    }

    /// Length of the RGBA input buffer in bytes (`width * height * 4`).
    #[wasm_bindgen(js_name = inputLen)]
    pub fn input_len(&mut self) -> usize {
        self.core.input_mut().len()
    }

    /// Runs every stage on the frame in the input buffer. Throws if no frame size was set.
    pub fn process(&mut self) -> Result<(), JsError> {
        let t0 = self.clock.now_ms();
        self.core.stage_gray().map_err(js_error)?;
        let t1 = self.clock.now_ms();
        self.core.stage_integral();
        let t2 = self.clock.now_ms();
        self.core.stage_cells().map_err(js_error)?;
        let t3 = self.clock.now_ms();
        self.stage_ms = StageMs { gray: t1 - t0, integral: t2 - t1, cells: t3 - t2, total: t3 - t0 };
        Ok(())
    }

    /// Sets the frame size, copies `data` (a `Uint8Array` or `Uint8ClampedArray` of
    /// `width * height * 4` RGBA bytes) into the input buffer and processes it. Throws on a size or
    /// length mismatch, leaving the processor as it was.
    #[wasm_bindgen(js_name = processRgba)]
    pub fn process_rgba(&mut self, data: &[u8], width: f64, height: f64) -> Result<(), JsError> {
        let (w, h) = (to_index("width", width)?, to_index("height", height)?);
        crate::image::RgbaView::new(data, w, h).map_err(js_error)?;
        self.core.set_frame_size(w, h).map_err(js_error)?;
        self.core.input_mut().copy_from_slice(data);
        self.process()
    }

    /// Frame width in pixels (0 before a size is set).
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> usize {
        self.core.width()
    }

    /// Frame height in pixels.
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> usize {
        self.core.height()
    }

    /// Glyph grid columns.
    #[wasm_bindgen(getter, js_name = gridWidth)]
    pub fn grid_width(&self) -> usize {
        self.core.grid().0
    }

    /// Glyph grid rows.
    #[wasm_bindgen(getter, js_name = gridHeight)]
    pub fn grid_height(&self) -> usize {
        self.core.grid().1
    }

    /// Orientation bins.
    #[wasm_bindgen(getter)]
    pub fn bins(&self) -> usize {
        self.core.binning().bins()
    }

    /// Whether orientations span 360° rather than 180°.
    #[wasm_bindgen(getter)]
    pub fn signed(&self) -> bool {
        self.core.binning().signed()
    }

    /// Glyph cell side in pixels.
    #[wasm_bindgen(getter, js_name = cellSizePx)]
    pub fn cell_size_px(&self) -> usize {
        self.core.cell_px()
    }

    /// Byte offset of the glyph values (`Float32Array`, `gridHeight * gridWidth * bins`, cells row-major,
    /// bins innermost, each in [0, 1]) in `memory.buffer`.
    #[wasm_bindgen(js_name = glyphsPtr)]
    pub fn glyphs_ptr(&self) -> usize {
        self.core.cells().as_ptr() as usize
    }

    /// Number of glyph values (f32).
    #[wasm_bindgen(js_name = glyphsLen)]
    pub fn glyphs_len(&self) -> usize {
        self.core.cells().len()
    }

    /// The gradient orientation at the centre of bin `i`, radians, image coordinates (x right, y down).
    #[wasm_bindgen(js_name = binAngleRad)]
    pub fn bin_angle_rad(&self, i: usize) -> f32 {
        self.core.binning().center_rad(i)
    }

    /// `{gray, integral, cells, total}`: milliseconds per stage of the last `process()`.
    #[wasm_bindgen(js_name = stageMs, unchecked_return_type = "FrameStageMs")]
    pub fn stage_ms(&self) -> Result<JsValue, JsError> {
        serde_wasm_bindgen::to_value(&self.stage_ms).map_err(|e| JsError::new(&e.to_string()))
    }
}

/// TypeScript types of what the JS surface takes and returns, added to the generated `.d.ts`; the
/// methods below name them with `unchecked_return_type` and `unchecked_param_type`.
#[wasm_bindgen(typescript_custom_section)]
const TS_TYPES: &'static str = r#"
/** The 13 joints, in keypoint order. Left and right are the person's own. */
export type JointName =
  | "head" | "left_shoulder" | "right_shoulder" | "left_elbow" | "right_elbow" | "left_wrist" | "right_wrist"
  | "left_hip" | "right_hip" | "left_knee" | "right_knee" | "left_ankle" | "right_ankle";

/** A frame for `PoseDetector.detect`: an `ImageData`, or its three fields (RGBA bytes, rows top to bottom). */
export interface RgbaFrame {
  data: Uint8Array | Uint8ClampedArray;
  width: number;
  height: number;
}

/** Options of `PoseDetector.fromBytes` / `new PoseDetector`; every one optional. */
export interface PoseDetectorOptions {
  /** Window stride, px of each pyramid level (8); a multiple of the model's 4 px grid, at most 96. */
  stridePx?: number;
  /** Ratio between pyramid levels, in (1, 2] (1.2). */
  scaleStep?: number;
  /** Cascades a window gets, `nc` (100; at most the stored 100 unless `seed` is set). */
  cascades?: number;
  /** Cascades tried first, `nf`: a window none of them votes for is dropped (10; 0 = none). */
  filterCascades?: number;
  /** The least score (peak votes / cascades) of a person, in (0, 1] (0.2). */
  minScore?: number;
  /** People overlapping a stronger one by more than this IoU are dropped, in [0, 1] (0.3). */
  maxOverlap?: number;
  /** The most people reported (16). */
  maxPeople?: number;
  /** Draw each window's cascades on line from this seed (a non-negative integer); unset: the stored ensemble. */
  seed?: number;
  /** Replicated border around the frame, px, so that people filling it are found (0). */
  borderPx?: number;
  /** The height of the smallest person sought, px, in [32, 192] (96). */
  minHeightPx?: number;
}

/** A 2D keypoint in frame pixels (x right, y down); `score` in [0, 1]. */
export interface Keypoint {
  name: JointName;
  x: number;
  y: number;
  score: number;
}

/** A 3D keypoint, metres, body-centred: Z up, the person facing +Y at viewpoint 0. */
export interface Keypoint3D {
  name: JointName;
  x: number;
  y: number;
  z: number;
}

/** One person found by `PoseDetector.detect`. */
export interface Pose {
  /** Body box `[x1, y1, x2, y2]`, frame pixels: head top to ground, half as wide as tall. */
  box: [number, number, number, number];
  /** Saliency: the winning class's votes over the cascades, in (0, 1]. */
  score: number;
  keypoints: Keypoint[];
  keypoints3D: Keypoint3D[];
  /** Viewpoint θ of the winning class, radians: 0 = seen from the front, counter-clockwise seen from above. */
  viewpoint: number;
  /** Gait phase µ of the winning class, in [0, 1); 0 = right heel strike. */
  phase: number;
  /** The winning class, an index into `classes().classes`. */
  class: number;
  /** The votes over every class (`classes().classes.length` of them), normalised to sum 1. */
  classScores: Float32Array;
}

/** One person tracked by `PoseTracker.update`: the filtered box, the smoothed joints (each scored
 * with the last detection's score) and an `id` kept while the track lasts. */
export interface Track {
  id: number;
  box: [number, number, number, number];
  score: number;
  keypoints: Keypoint[];
  /** The smoothed 3D pose, as `Pose.keypoints3D`. */
  keypoints3D: Keypoint3D[];
  /** Smoothed viewpoint θ, radians. */
  viewpoint: number;
  /** The last detection's gait phase µ. */
  phase: number;
  /** Box centre velocity, px per second. */
  velocity: [number, number];
  /** Frames since the track started. */
  age: number;
}

/** One person of `CalibratedTracker.update`: the estimate of the particle filter. */
export interface CalibratedPerson {
  id: number;
  /** Ground position (X, Y), metres in the calibration's frame (`ImagePlaneTracker`: the feet pixel). */
  ground: [number, number];
  /** `ImagePlaneTracker`: the person's scale, pixels per metre (0 for `CalibratedTracker`). */
  pxPerMetre: number;
  /** Viewpoint θ, radians: the camera's azimuth around the person (0: in front). */
  viewpoint: number;
  /** Gait phase µ in [0, 1). */
  phase: number;
  /** Bounds of the projected silhouette, px. */
  box: [number, number, number, number];
  keypoints: Keypoint[];
  /** World joints, metres (Z up). */
  keypoints3D: Keypoint3D[];
  /** Standing still: matched with the upper body only. */
  still: boolean;
}

/** Options of `CalibratedTracker.fromBytes`; every one optional. */
export interface CalibratedTrackerOptions {
  /** Particles per person (500), 1 to 20,000. */
  particles?: number;
  /** Seed of the filter's draws (1). */
  seed?: number;
  /** "homography" (the vertical-plane homography, default) or "similarity". */
  alignment?: "homography" | "similarity";
  /** The estimate reported: "mc" (Monte Carlo mean, default) or "map". */
  estimator?: "mc" | "map";
}

/** Milliseconds of each stage of the last `PoseDetector.detect()`. */
export interface StageMs {
  gray: number;
  pyramid: number;
  histograms: number;
  /** The scan: every window classified. */
  cascades: number;
  /** Refinement, suppression and the poses. */
  peaks: number;
}

/** Milliseconds of each stage of the last `FrameProcessor.process()`. */
export interface FrameStageMs {
  gray: number;
  integral: number;
  cells: number;
  total: number;
}

/** One pose class of the model: a place on the pose-viewpoint torus. */
export interface PoseClass {
  /** θ of the class centre, radians. */
  viewpoint: number;
  /** µ of the class centre, in [0, 1). */
  phase: number;
  /** Its row in a views x phases layout. */
  viewIndex: number;
  /** Its column in a views x phases layout. */
  phaseIndex: number;
}

/**
 * The model's classes. With `grid` true, class `k` is view `floor(k / phases)`, phase `k % phases`
 * of a `views` x `phases` torus grid; otherwise `views` is the number of classes and `phases` 1.
 */
export interface PoseClasses {
  grid: boolean;
  views: number;
  phases: number;
  classes: PoseClass[];
}

/**
 * The last frame's saliency map: `width` x `height` cells, row-major; cell (cx, cy) covers frame
 * pixels [cx * cellPx, (cx + 1) * cellPx) x [cy * cellPx, (cy + 1) * cellPx) and holds the highest
 * saliency, in [0, 1], of the windows whose body centre lies in it (any pyramid level), as the scan
 * saw it (before refinement and any verifier). 0 x 0 before the first frame and after `reset()`.
 */
export interface SaliencyMap {
  width: number;
  height: number;
  cellPx: number;
  values: Float32Array;
}
"#;

#[wasm_bindgen]
extern "C" {
    /// What `PoseDetector.detect` takes: any JS value, typed for TypeScript (checked by `copy_frame`).
    #[wasm_bindgen(typescript_type = "ImageData | RgbaFrame")]
    pub type JsFrame;
    /// What `PoseDetector.fromBytes` takes as options: any JS value, typed for TypeScript (checked by
    /// `js_options`).
    #[wasm_bindgen(typescript_type = "PoseDetectorOptions")]
    pub type JsDetectorOptions;
}

/// Options accepted by `PoseDetector.fromBytes(modelBytes, options)`; every field optional.
#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
struct JsDetectOptions {
    stride_px: Option<f64>,
    scale_step: Option<f32>,
    cascades: Option<f64>,
    filter_cascades: Option<f64>,
    min_score: Option<f32>,
    max_overlap: Option<f32>,
    max_people: Option<f64>,
    seed: Option<f64>,
    border_px: Option<f64>,
    min_height_px: Option<f32>,
}

impl JsDetectOptions {
    const KEYS: &'static [&'static str] = &[
        "stridePx",
        "scaleStep",
        "cascades",
        "filterCascades",
        "minScore",
        "maxOverlap",
        "maxPeople",
        "seed",
        "borderPx",
        "minHeightPx",
    ];

    /// The core's options: the JS numbers checked to be integers where the core wants counts.
    fn to_core(&self) -> Result<DetectOptions, JsError> {
        let d = DetectOptions::default();
        let index =
            |name, v: Option<f64>, default| v.map(|v| to_index(name, v)).transpose().map(|v| v.unwrap_or(default));
        Ok(DetectOptions {
            stride_px: index("stridePx", self.stride_px, d.stride_px)?,
            scale_step: self.scale_step.unwrap_or(d.scale_step),
            cascades: index("cascades", self.cascades, d.cascades)?,
            filter_cascades: index("filterCascades", self.filter_cascades, d.filter_cascades)?,
            min_score: self.min_score.unwrap_or(d.min_score),
            max_overlap: self.max_overlap.unwrap_or(d.max_overlap),
            max_people: index("maxPeople", self.max_people, d.max_people)?,
            online_seed: self.seed.map(|v| to_index("seed", v)).transpose()?.map(|v| v as u64),
            border_px: index("borderPx", self.border_px, d.border_px)?,
            min_height_px: self.min_height_px.unwrap_or(d.min_height_px),
        })
    }
}

/// Milliseconds of each stage of the last `PoseDetector.detect()`.
#[derive(Debug, Default, Clone, Copy, Serialize)]
struct JsStageMs {
    gray: f64,
    pyramid: f64,
    histograms: f64,
    cascades: f64,
    peaks: f64,
}

/// One keypoint of a pose, named as in the library's skeleton.
#[derive(Debug, Serialize)]
struct JsKeypoint {
    name: &'static str,
    x: f32,
    y: f32,
    score: f32,
}

/// One 3D keypoint, metres.
#[derive(Debug, Serialize)]
struct JsKeypoint3d {
    name: &'static str,
    x: f32,
    y: f32,
    z: f32,
}

/// One person, shaped like the pose APIs of TF.js pose-detection (`classScores` is added as a
/// `Float32Array` after serialisation).
#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct JsPose {
    /// `[x1, y1, x2, y2]` in frame pixels.
    #[serde(rename = "box")]
    bbox: [f32; 4],
    score: f32,
    keypoints: Vec<JsKeypoint>,
    keypoints3_d: Vec<JsKeypoint3d>,
    /// θ, radians.
    viewpoint: f32,
    /// µ in [0, 1).
    phase: f32,
    class: usize,
}

impl From<&Detection> for JsPose {
    fn from(d: &Detection) -> Self {
        JsPose {
            bbox: d.bbox,
            score: d.score,
            keypoints: (0..JOINT_NAMES.len())
                .map(|j| JsKeypoint {
                    name: JOINT_NAMES[j],
                    x: d.joints[j][0],
                    y: d.joints[j][1],
                    score: d.joint_confidence[j],
                })
                .collect(),
            keypoints3_d: (0..JOINT_NAMES.len())
                .map(|j| JsKeypoint3d {
                    name: JOINT_NAMES[j],
                    x: d.joints_3d[j][0],
                    y: d.joints_3d[j][1],
                    z: d.joints_3d[j][2],
                })
                .collect(),
            viewpoint: d.theta_rad,
            phase: d.mu,
            class: d.class,
        }
    }
}

/// One class of `classes()`.
#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct JsPoseClass {
    viewpoint: f32,
    phase: f32,
    view_index: usize,
    phase_index: usize,
}

/// What `classes()` returns.
#[derive(Debug, Serialize)]
struct JsPoseClasses {
    grid: bool,
    views: usize,
    phases: usize,
    classes: Vec<JsPoseClass>,
}

fn serde_error(e: serde_wasm_bindgen::Error) -> JsError {
    JsError::new(&e.to_string())
}

/// A property of a JS object, `undefined` if it has none (or is not an object).
fn property(object: &JsValue, key: &str) -> JsValue {
    js_sys::Reflect::get(object, &JsValue::from_str(key)).unwrap_or(JsValue::UNDEFINED)
}

/// Finds people and their pose in frames with a cascades model (`models/cascades-vN.bin`).
///
/// ```text
/// const d = PoseDetector.fromBytes(new Uint8Array(await (await fetch(url)).arrayBuffer()), {minHeightPx: 64});
/// const poses = d.detect(imageData);  // [{box, score, keypoints: [{name, x, y, score}], keypoints3D, viewpoint, phase, class, classScores}]
/// d.saliency();                       // {width, height, cellPx, values: Float32Array}
/// // Or zero-copy: d.setFrameSize(w, h); new Uint8Array(memory.buffer, d.inputPtr(), d.inputLen()).set(rgba); d.detect();
/// ```
#[wasm_bindgen]
pub struct PoseDetector {
    detector: Detector,
    rgba: Vec<u8>,
    size: (usize, usize),
    gray: GrayImage,
    found: Vec<Detection>,
    stages: JsStageMs,
    clock: Clock,
    /// Whether a frame was detected since construction or `reset()` (the saliency map is its).
    has_frame: bool,
}

#[wasm_bindgen]
impl PoseDetector {
    /// `new PoseDetector(modelBytes, options)`: the same as `PoseDetector.fromBytes`.
    #[wasm_bindgen(constructor)]
    pub fn new(model: &[u8], options: Option<JsDetectorOptions>) -> Result<PoseDetector, JsError> {
        let opts: JsDetectOptions =
            js_options(options.map_or(JsValue::UNDEFINED, JsValue::from), JsDetectOptions::KEYS, "PoseDetector")?;
        let options = opts.to_core()?;
        let model = crate::model::cascades::from_bytes(model).map_err(js_error)?;
        let found = Vec::with_capacity(options.max_people);
        Ok(Self {
            detector: Detector::new(model, &options).map_err(js_error)?,
            rgba: Vec::new(),
            size: (0, 0),
            gray: GrayImage::default(),
            found,
            stages: JsStageMs::default(),
            clock: Clock::new(),
            has_frame: false,
        })
    }

    /// `PoseDetector.fromBytes(modelBytes, {stridePx = 8, scaleStep = 1.2, cascades = 100,
    /// filterCascades = 10, minScore = 0.2, maxOverlap = 0.3, maxPeople = 16, seed, borderPx = 0,
    /// minHeightPx = 96})`, with `modelBytes` a model file's bytes (`Uint8Array`, fetched by the
    /// caller). `seed`: cascades drawn on line; `borderPx`: a replicated border so that people
    /// filling the frame are found; `minHeightPx`: the smallest person sought, 32-192 px. Throws on
    /// a bad model (naming what is wrong with it) or an invalid or unknown option.
    #[wasm_bindgen(js_name = fromBytes)]
    pub fn from_bytes(model: &[u8], options: Option<JsDetectorOptions>) -> Result<PoseDetector, JsError> {
        Self::new(model, options)
    }

    /// Sizes the input buffer for `width` x `height` RGBA frames. Throws for a zero or too large side.
    #[wasm_bindgen(js_name = setFrameSize)]
    pub fn set_frame_size(&mut self, width: f64, height: f64) -> Result<(), JsError> {
        let (w, h) = (to_index("width", width)?, to_index("height", height)?);
        crate::image::check_frame_size(w, h).map_err(js_error)?;
        self.rgba.resize(w * h * 4, 0);
        self.size = (w, h);
        Ok(())
    }

    /// Byte offset of the RGBA input buffer in `memory.buffer`.
    #[wasm_bindgen(js_name = inputPtr)]
    pub fn input_ptr(&mut self) -> usize {
        self.rgba.as_ptr() as usize
    }

    /// Length of the RGBA input buffer in bytes.
    #[wasm_bindgen(js_name = inputLen)]
    pub fn input_len(&self) -> usize {
        self.rgba.len()
    }

    /// The people in `frame` (an `ImageData` or `{data, width, height}` with `data` a `Uint8Array`
    /// or `Uint8ClampedArray` of `width * height * 4` RGBA bytes, copied once into the input
    /// buffer), or without one in the frame already in the input buffer; strongest first. Throws for
    /// a frame of the wrong shape or length (before anything changes), a frame shorter than
    /// `minHeightPx` (the last results are kept), or, without a frame, if no frame size was set.
    #[wasm_bindgen(unchecked_return_type = "Pose[]")]
    pub fn detect(&mut self, frame: Option<JsFrame>) -> Result<JsValue, JsError> {
        if let Some(frame) = frame {
            self.copy_frame(frame.as_ref())?;
        }
        self.detect_input()
    }

    /// Copies `data` (`width * height * 4` RGBA bytes) into the input buffer and detects. Throws on
    /// a size or length mismatch.
    #[wasm_bindgen(js_name = detectRgba, unchecked_return_type = "Pose[]")]
    pub fn detect_rgba(&mut self, data: &[u8], width: f64, height: f64) -> Result<JsValue, JsError> {
        let (w, h) = (to_index("width", width)?, to_index("height", height)?);
        RgbaView::new(data, w, h).map_err(js_error)?;
        self.set_frame_size(width, height)?;
        self.rgba.copy_from_slice(data);
        self.detect_input()
    }

    /// Milliseconds the last `detect()` took (gray conversion, pyramid, histograms, scan, peaks):
    /// the sum of `stageMs()`.
    #[wasm_bindgen(getter, js_name = lastMs)]
    pub fn last_ms(&self) -> f64 {
        let s = &self.stages;
        s.gray + s.pyramid + s.histograms + s.cascades + s.peaks
    }

    /// Windows classified in the last frame.
    #[wasm_bindgen(getter)]
    pub fn windows(&self) -> usize {
        self.detector.windows.0
    }

    /// Milliseconds of each stage of the last `detect()`: `{gray, pyramid, histograms, cascades,
    /// peaks}` (the cascades stage is the scan; peaks is refinement, suppression and poses).
    #[wasm_bindgen(js_name = stageMs, unchecked_return_type = "StageMs")]
    pub fn stage_ms(&self) -> Result<JsValue, JsError> {
        serde_wasm_bindgen::to_value(&self.stages).map_err(serde_error)
    }

    /// Forgets everything about past frames: the last poses, stage times and saliency map. Frames
    /// are detected independently today (nothing carries over from one to the next but reused
    /// buffers, which are kept), so this only clears what `saliency()` and `stageMs()` report; call
    /// it on a change of source, as a tracker's state will be forgotten here too.
    pub fn reset(&mut self) {
        self.found.clear();
        self.stages = JsStageMs::default();
        self.has_frame = false;
    }

    /// The model's pose classes, `{grid, views, phases, classes: [{viewpoint, phase, viewIndex,
    /// phaseIndex}]}`, in class order (the order of a pose's `classScores`).
    #[wasm_bindgen(unchecked_return_type = "PoseClasses")]
    pub fn classes(&self) -> Result<JsValue, JsError> {
        let model = self.detector.model();
        let n = model.classes().len();
        let (views, phases) = match model.grid() {
            (v, p) if v * p == n && n > 0 => (v, p),
            _ => (n, 1),
        };
        let grid = model.grid() == (views, phases);
        let classes = model
            .classes()
            .iter()
            .enumerate()
            .map(|(k, c)| JsPoseClass {
                viewpoint: c.theta_rad,
                phase: c.mu,
                view_index: k / phases,
                phase_index: k % phases,
            })
            .collect();
        serde_wasm_bindgen::to_value(&JsPoseClasses { grid, views, phases, classes }).map_err(serde_error)
    }

    /// The last frame's saliency map, `{width, height, cellPx, values: Float32Array}` (a copy):
    /// each cell the highest saliency of the windows whose body centre lies in it; 0 x 0 before the
    /// first frame and after `reset()`.
    #[wasm_bindgen(unchecked_return_type = "SaliencyMap")]
    pub fn saliency(&self) -> Result<JsValue, JsError> {
        let map = self.detector.saliency_map();
        let (values, width, height) =
            if self.has_frame { (map.values, map.width, map.height) } else { (&[][..], 0, 0) };
        let out = js_sys::Object::new();
        let set = |key: &str, value: &JsValue| {
            js_sys::Reflect::set(&out, &JsValue::from_str(key), value)
                .map(|_| ())
                .map_err(|_| JsError::new("saliency: could not build the result"))
        };
        set("width", &JsValue::from(width as u32))?;
        set("height", &JsValue::from(height as u32))?;
        set("cellPx", &JsValue::from(map.cell_px as u32))?;
        set("values", &js_sys::Float32Array::from(values).into())?;
        Ok(out.into())
    }

    /// The skeleton's bones as pairs of keypoint indices, flattened: `[a0, b0, a1, b1, ...]`.
    #[wasm_bindgen(js_name = skeletonEdges)]
    pub fn skeleton_edges() -> Vec<u32> {
        crate::skeleton::BONES.iter().flat_map(|(a, b)| [a.index() as u32, b.index() as u32]).collect()
    }

    /// The skeleton's joint names, in keypoint order.
    #[wasm_bindgen(js_name = jointNames, unchecked_return_type = "JointName[]")]
    pub fn joint_names() -> Vec<JsValue> {
        JOINT_NAMES.iter().map(|n| JsValue::from_str(n)).collect()
    }
}

impl PoseDetector {
    /// Checks `frame` (`{data, width, height}`) and copies its bytes into the input buffer; on an
    /// error the detector is unchanged.
    fn copy_frame(&mut self, frame: &JsValue) -> Result<(), JsError> {
        self.size = copy_rgba(frame, &mut self.rgba, "detect(frame)")?;
        Ok(())
    }

    /// Detects in the frame in the input buffer, into `self.found`.
    fn run_detector(&mut self) -> Result<(), JsError> {
        let t0 = self.clock.now_ms();
        let view = RgbaView::new(&self.rgba, self.size.0, self.size.1).map_err(js_error)?;
        self.gray.set_from_rgba(&view);
        let gray = self.clock.now_ms() - t0;
        let clock = &self.clock;
        let s = self.detector.detect_timed(&self.gray, &mut self.found, &mut || clock.now_ms()).map_err(js_error)?;
        self.has_frame = true;
        self.stages =
            JsStageMs { gray, pyramid: s.pyramid, histograms: s.histograms, cascades: s.cascades, peaks: s.peaks };
        Ok(())
    }

    /// Detects in the frame in the input buffer and converts the people for JS.
    fn detect_input(&mut self) -> Result<JsValue, JsError> {
        self.run_detector()?;
        let poses: Vec<JsPose> = self.found.iter().map(JsPose::from).collect();
        let array = serde_wasm_bindgen::to_value(&poses).map_err(serde_error)?;
        let key = JsValue::from_str("classScores");
        let mut scores = Vec::new();
        for (i, pose) in js_sys::Array::from(&array).iter().enumerate() {
            let votes = self.detector.detection_votes(i).unwrap_or(&[]);
            let total: u32 = votes.iter().sum();
            scores.clear();
            scores.extend(votes.iter().map(|&v| if total > 0 { v as f32 / total as f32 } else { 0.0 }));
            js_sys::Reflect::set(&pose, &key, &js_sys::Float32Array::from(&scores[..]).into())
                .map_err(|_| JsError::new("detect: could not attach classScores"))?;
        }
        Ok(array)
    }
}

/// The 13 joints as named keypoints, each with `score`.
fn named_keypoints(joints: &[[f32; 2]; crate::skeleton::JOINT_COUNT], score: f32) -> Vec<JsKeypoint> {
    joints.iter().zip(JOINT_NAMES).map(|(j, name)| JsKeypoint { name, x: j[0], y: j[1], score }).collect()
}

/// The 13 3D joints as named keypoints.
fn named_keypoints_3d(joints: &[[f32; 3]; crate::skeleton::JOINT_COUNT]) -> Vec<JsKeypoint3d> {
    joints.iter().zip(JOINT_NAMES).map(|(&[x, y, z], name)| JsKeypoint3d { name, x, y, z }).collect()
}

/// One tracked person, as `PoseTracker.update` returns them.
#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct JsTrack {
    id: u64,
    #[serde(rename = "box")]
    bbox: [f32; 4],
    score: f32,
    keypoints: Vec<JsKeypoint>,
    keypoints3_d: Vec<JsKeypoint3d>,
    viewpoint: f32,
    phase: f32,
    velocity: [f32; 2],
    age: usize,
}

/// Tracks people over video frames: a `PoseDetector` on each frame and tracking by detection (a
/// Kalman filter per person on the boxes, `src/track/by_detection.rs`), so that every person keeps
/// an `id` and their box and skeleton jitter less.
///
/// ```text
/// const t = PoseTracker.fromBytes(modelBytes, {seed: 1, filterCascades: 3});
/// const tracks = t.update(imageData, performance.now());  // [{id, box, score, keypoints, viewpoint, phase, velocity, age}]
/// ```
#[wasm_bindgen]
pub struct PoseTracker {
    detector: PoseDetector,
    tracker: crate::track::by_detection::Tracker,
    tracks: Vec<crate::track::by_detection::Track>,
}

#[wasm_bindgen]
impl PoseTracker {
    /// `PoseTracker.fromBytes(modelBytes, detectorOptions)`: the options of
    /// `PoseDetector.fromBytes`, the tracker's own at their defaults (IoU 0.3 to match, 5 missed
    /// frames before a track ends). Throws as `PoseDetector.fromBytes` does.
    #[wasm_bindgen(js_name = fromBytes)]
    pub fn from_bytes(model: &[u8], options: Option<JsDetectorOptions>) -> Result<PoseTracker, JsError> {
        let detector = PoseDetector::new(model, options)?;
        let options = crate::track::by_detection::TrackerOptions::default();
        let tracker = crate::track::by_detection::Tracker::new(&options).map_err(js_error)?;
        Ok(Self { detector, tracker, tracks: Vec::with_capacity(options.max_tracks) })
    }

    /// Detects in `frame` (as `PoseDetector.detect`), advances the tracks to `timestampMs` (any
    /// monotonic clock in ms, e.g. `performance.now()` or a video's `currentTime * 1000`) and
    /// returns the people matched in this frame, oldest track first. Throws for a bad frame, a
    /// timestamp that is not finite or earlier than the last one (checked before detecting); the
    /// tracks are then unchanged.
    #[wasm_bindgen(unchecked_return_type = "Track[]")]
    pub fn update(&mut self, frame: JsFrame, timestamp_ms: f64) -> Result<JsValue, JsError> {
        self.tracker.check_timestamp(timestamp_ms).map_err(js_error)?;
        self.detector.copy_frame(frame.as_ref())?;
        self.detector.run_detector()?;
        self.tracker.update(&self.detector.found, timestamp_ms, &mut self.tracks).map_err(js_error)?;
        let tracks: Vec<JsTrack> = self
            .tracks
            .iter()
            .map(|t| JsTrack {
                id: t.id,
                bbox: t.bbox,
                score: t.score,
                keypoints: named_keypoints(&t.joints, t.score),
                keypoints3_d: named_keypoints_3d(&t.joints_3d),
                viewpoint: t.theta_rad,
                phase: t.mu,
                velocity: t.velocity_px_s,
                age: t.age,
            })
            .collect();
        serde_wasm_bindgen::to_value(&tracks).map_err(serde_error)
    }

    /// Forgets every track (and the detector's last frame); ids keep counting up. Call it on a
    /// change of source.
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.tracks.clear();
        self.detector.reset();
    }

    /// Milliseconds the last `update()` spent detecting (as `PoseDetector.lastMs`).
    #[wasm_bindgen(getter, js_name = lastMs)]
    pub fn last_ms(&self) -> f64 {
        self.detector.last_ms()
    }

    /// Tracks alive, matched or coasting through missed frames.
    #[wasm_bindgen(getter, js_name = trackCount)]
    pub fn track_count(&self) -> usize {
        self.tracker.len()
    }
}

#[wasm_bindgen]
impl PoseTracker {
    /// Milliseconds of each stage of the last `update()`'s detection, as `PoseDetector.stageMs()`.
    #[wasm_bindgen(js_name = stageMs, unchecked_return_type = "StageMs")]
    pub fn stage_ms(&self) -> Result<JsValue, JsError> {
        self.detector.stage_ms()
    }

    /// The last `update()`'s saliency map, as `PoseDetector.saliency()`.
    #[wasm_bindgen(unchecked_return_type = "SaliencyMap")]
    pub fn saliency(&self) -> Result<JsValue, JsError> {
        self.detector.saliency()
    }

    /// The model's pose classes, as `PoseDetector.classes()`.
    #[wasm_bindgen(unchecked_return_type = "PoseClasses")]
    pub fn classes(&self) -> Result<JsValue, JsError> {
        self.detector.classes()
    }
}

/// A scene's calibration (`src/geometry/calibration.rs`): the JSON document of ground pairs,
/// optional head pairs and vertical segments, validated by the core into the ground homography
/// H_g, v_Z and the horizon.
///
/// ```text
/// const c = Calibration.fromJson(text);  // throws the core's message for an invalid document
/// c.horizon;                             // Float64Array [a, b, c]: a x + b y + c = 0 in pixels
/// c.groundToImage(2, 3.5);               // Float64Array [x, y] (undefined on the horizon)
/// ```
#[wasm_bindgen]
pub struct Calibration {
    core: crate::geometry::calibration::Calibration,
}

#[wasm_bindgen]
impl Calibration {
    /// Reads and validates a calibration document (version 1). Throws the core's message naming
    /// what is wrong: not the document's JSON, unknown fields, another version, fewer than 4 ground
    /// pairs or pairs that fix no homography, head pairs without a positive `head_height_m`,
    /// verticals that do not meet.
    #[wasm_bindgen(js_name = fromJson)]
    pub fn from_json(text: &str) -> Result<Calibration, JsError> {
        Ok(Self { core: crate::geometry::calibration::Calibration::from_json(text).map_err(js_error)? })
    }

    /// The image size the calibration was made for, px.
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> u32 {
        self.core.doc().image.width
    }

    /// The image height, px.
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> u32 {
        self.core.doc().image.height
    }

    /// The horizon `[a, b, c]`, `a x + b y + c = 0` for its pixels, `(a, b)` of unit length.
    #[wasm_bindgen(getter)]
    pub fn horizon(&self) -> Vec<f64> {
        self.core.horizon().to_array().to_vec()
    }

    /// The vertical vanishing point v_Z, homogeneous `[x, y, w]` (`w` near 0 for verticals that
    /// stay parallel in the image), or `undefined` when neither verticals nor head pairs fix it.
    #[wasm_bindgen(getter, js_name = verticalVanishingPoint)]
    pub fn vertical_vanishing_point(&self) -> Option<Vec<f64>> {
        self.core.vertical_vanishing_point().map(|v| v.to_array().to_vec())
    }

    /// Whether the document has a head plane (head pairs and `head_height_m`).
    #[wasm_bindgen(getter, js_name = hasHeadPlane)]
    pub fn has_head_plane(&self) -> bool {
        self.core.head().is_some()
    }

    /// The image pixel `[x, y]` of ground point (X, Y) metres through H_g, or `undefined` for a
    /// point that maps to infinity (on the horizon). A point behind the camera maps to the far
    /// side of the horizon from the ground pairs' pixels.
    #[wasm_bindgen(js_name = groundToImage)]
    pub fn ground_to_image(&self, x_m: f64, y_m: f64) -> Option<Vec<f64>> {
        self.core.ground().apply([x_m, y_m]).map(|p| p.to_vec())
    }

    /// The image pixel `[x, y]` of the head of a person standing at ground point (X, Y) metres,
    /// through H_h; `undefined` without a head plane or for a point that maps to infinity.
    #[wasm_bindgen(js_name = headToImage)]
    pub fn head_to_image(&self, x_m: f64, y_m: f64) -> Option<Vec<f64>> {
        self.core.feet_and_head([x_m, y_m]).and_then(|(_, head)| head).map(|p| p.to_vec())
    }

    /// The document as pretty-printed JSON (what `fromJson` reads back to the same calibration).
    #[wasm_bindgen(js_name = toJson)]
    pub fn to_json(&self) -> String {
        self.core.to_json()
    }
}

/// Options of `CalibratedTracker.fromBytes`; every field optional.
#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
struct JsParticleOptions {
    particles: Option<f64>,
    seed: Option<f64>,
    alignment: Option<String>,
    estimator: Option<String>,
}

impl JsParticleOptions {
    const KEYS: &'static [&'static str] = &["particles", "seed", "alignment", "estimator"];
}

/// One person of `CalibratedTracker.update`.
#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct JsCalibratedPerson {
    id: u32,
    /// Ground position, metres (`ImagePlaneTracker`: the feet pixel).
    ground: [f32; 2],
    /// `ImagePlaneTracker`: the scale in pixels per metre (0 in a calibrated scene).
    px_per_metre: f32,
    viewpoint: f32,
    phase: f32,
    #[serde(rename = "box")]
    bbox: [f32; 4],
    keypoints: Vec<JsKeypoint>,
    keypoints3_d: Vec<JsKeypoint3d>,
    still: bool,
}

/// The calibrated particle filter of thesis ch. 5 (`src/track/particle.rs`): each person's ground
/// position, viewpoint and gait phase tracked by particles that project the torus model's
/// silhouettes into the frame through the scene's calibration and match them with its edges and
/// foreground.
///
/// ```text
/// const t = CalibratedTracker.fromBytes(torusBytes, calibrationJson, {particles: 500, seed: 1});
/// const id = t.addPerson(x, y, thetaRad, 0.2);     // start a person at ground point (x, y) metres
/// const people = t.update(imageData, performance.now());  // [{id, ground, viewpoint, phase, box, keypoints, keypoints3D, still}]
/// ```
#[wasm_bindgen]
pub struct CalibratedTracker {
    session: ParticleSession,
}

/// What `CalibratedTracker` and `ImagePlaneTracker` share: the core filter, the reported
/// estimator and the frame buffers.
struct ParticleSession {
    core: crate::track::particle::ParticleTracker,
    estimator: crate::track::particle::Estimator,
    rgba: Vec<u8>,
    gray: GrayImage,
    clock: Clock,
    last_ms: f64,
}

impl ParticleSession {
    /// The options of `fromBytes` / `imagePlane` and the estimator reported.
    fn options(
        options: Option<js_sys::Object>,
        what: &str,
    ) -> Result<(crate::track::particle::ParticleOptions, crate::track::particle::Estimator), JsError> {
        use crate::track::particle::{Alignment, Estimator, ParticleOptions};
        let o: JsParticleOptions =
            js_options(options.map_or(JsValue::UNDEFINED, JsValue::from), JsParticleOptions::KEYS, what)?;
        let mut options = ParticleOptions::default();
        if let Some(n) = o.particles {
            options.particles = to_index("particles", n)?;
        }
        if let Some(seed) = o.seed {
            options.seed = to_index("seed", seed)? as u64;
        }
        options.alignment = match o.alignment.as_deref() {
            None | Some("homography") => Alignment::Homography,
            Some("similarity") => Alignment::Similarity,
            Some(other) => return Err(JsError::new(&format!("alignment `{other}`: homography or similarity"))),
        };
        let estimator = match o.estimator.as_deref() {
            None | Some("mc") => Estimator::MonteCarlo,
            Some("map") => Estimator::Map,
            Some(other) => return Err(JsError::new(&format!("estimator `{other}`: mc or map"))),
        };
        Ok((options, estimator))
    }

    fn new(core: crate::track::particle::ParticleTracker, estimator: crate::track::particle::Estimator) -> Self {
        Self { core, estimator, rgba: Vec::new(), gray: GrayImage::default(), clock: Clock::new(), last_ms: 0.0 }
    }

    fn update(&mut self, frame: JsFrame, timestamp_ms: f64) -> Result<JsValue, JsError> {
        let t0 = self.clock.now_ms();
        let (w, h) = copy_rgba(frame.as_ref(), &mut self.rgba, "update(frame)")?;
        let view = RgbaView::new(&self.rgba, w, h).map_err(js_error)?;
        self.gray.resize(w, h).map_err(js_error)?;
        self.gray.set_from_rgba(&view);
        self.core.update(&self.gray, timestamp_ms / 1000.0).map_err(js_error)?;
        self.last_ms = self.clock.now_ms() - t0;
        let people: Vec<JsCalibratedPerson> = self
            .core
            .people()
            .iter()
            .filter_map(|p| {
                let e = p.estimate(self.estimator)?;
                Some(JsCalibratedPerson {
                    id: p.id(),
                    ground: [e.state.x, e.state.y],
                    px_per_metre: e.state.ppm,
                    viewpoint: e.state.theta,
                    phase: e.state.mu,
                    bbox: e.bbox,
                    keypoints: named_keypoints(&e.joints_2d, 1.0),
                    keypoints3_d: named_keypoints_3d(&e.joints_3d),
                    still: p.is_still(),
                })
            })
            .collect();
        serde_wasm_bindgen::to_value(&people).map_err(serde_error)
    }
}

#[wasm_bindgen]
impl CalibratedTracker {
    /// `CalibratedTracker.fromBytes(torusModelBytes, calibrationJson, options)`: options
    /// `particles` (per person, default 500), `seed` (1), `alignment` ("homography" or
    /// "similarity") and `estimator` ("mc", "map"; the reported pose). Throws for a bad torus blob,
    /// a calibration the core rejects or one without head points (heights need them), or bad options.
    #[wasm_bindgen(js_name = fromBytes)]
    pub fn from_bytes(
        model: &[u8],
        calibration: &str,
        #[wasm_bindgen(unchecked_param_type = "CalibratedTrackerOptions")] options: Option<js_sys::Object>,
    ) -> Result<CalibratedTracker, JsError> {
        let (options, estimator) = ParticleSession::options(options, "CalibratedTracker")?;
        let model = crate::model::torus::from_bytes(model).map_err(js_error)?;
        let cal = crate::geometry::calibration::Calibration::from_json(calibration).map_err(js_error)?;
        let camera = crate::geometry::calibration::SceneCamera::from_calibration(&cal).map_err(js_error)?;
        let core = crate::track::particle::ParticleTracker::new(model, camera, options).map_err(js_error)?;
        Ok(Self { session: ParticleSession::new(core, estimator) })
    }

    /// Starts a person at ground point (x, y) metres, viewpoint within ± `thetaSpreadRad` of
    /// `thetaRad` (π: anywhere), position within `spreadM`. Returns the id. Throws for non-finite
    /// values or past 32 people.
    #[wasm_bindgen(js_name = addPerson)]
    pub fn add_person(
        &mut self,
        x_m: f32,
        y_m: f32,
        theta_rad: f32,
        theta_spread_rad: f32,
        spread_m: f32,
    ) -> Result<u32, JsError> {
        self.session.core.add_person([x_m, y_m], theta_rad, theta_spread_rad, spread_m).map_err(js_error)
    }

    /// Stops tracking person `id`.
    pub fn remove(&mut self, id: u32) {
        self.session.core.remove(id);
    }

    /// Reads `frame` at `timestampMs` (a monotonic clock) and returns every person's estimate.
    /// Throws for a bad frame or a timestamp that is not after the last one; nothing changes then.
    #[wasm_bindgen(unchecked_return_type = "CalibratedPerson[]")]
    pub fn update(&mut self, frame: JsFrame, timestamp_ms: f64) -> Result<JsValue, JsError> {
        self.session.update(frame, timestamp_ms)
    }

    /// Forgets every person and the background model; ids keep counting up.
    pub fn reset(&mut self) {
        self.session.core.reset();
    }

    /// Milliseconds the last `update()` took (frame copy, evidence and every person's filter).
    #[wasm_bindgen(getter, js_name = lastMs)]
    pub fn last_ms(&self) -> f64 {
        self.session.last_ms
    }

    /// People tracked.
    #[wasm_bindgen(getter, js_name = personCount)]
    pub fn person_count(&self) -> usize {
        self.session.core.people().len()
    }
}

/// The particle filter without a calibration, for webcams (`ParticleTracker::image_plane` in
/// `src/track/particle.rs`): each person's feet pixel, scale, viewpoint and gait phase, the torus
/// model's silhouettes placed upright at that scale.
///
/// ```text
/// const t = ImagePlaneTracker.fromBytes(torusBytes, {particles: 500, seed: 1});
/// const id = t.addPerson(feetX, feetY, heightPx / 1.7, thetaRad, Math.PI / 4, 5);  // e.g. from a detection's box
/// const people = t.update(imageData, performance.now());  // [{id, ground: feet px, pxPerMetre, viewpoint, phase, box, keypoints, keypoints3D, still}]
/// ```
#[wasm_bindgen]
pub struct ImagePlaneTracker {
    session: ParticleSession,
}

#[wasm_bindgen]
impl ImagePlaneTracker {
    /// `ImagePlaneTracker.fromBytes(torusModelBytes, options)`: the options of
    /// `CalibratedTracker.fromBytes` (`alignment` has no effect: placement is the similarity).
    /// Throws for a bad blob or bad options.
    #[wasm_bindgen(js_name = fromBytes)]
    pub fn from_bytes(
        model: &[u8],
        #[wasm_bindgen(unchecked_param_type = "CalibratedTrackerOptions")] options: Option<js_sys::Object>,
    ) -> Result<ImagePlaneTracker, JsError> {
        let (options, estimator) = ParticleSession::options(options, "ImagePlaneTracker")?;
        let model = crate::model::torus::from_bytes(model).map_err(js_error)?;
        let core = crate::track::particle::ParticleTracker::image_plane(model, options).map_err(js_error)?;
        Ok(Self { session: ParticleSession::new(core, estimator) })
    }

    /// Starts a person with feet at pixel (x, y) and `pxPerMetre` pixels per metre (a box's height
    /// over 1.7), viewpoint within ± `thetaSpreadRad` of `thetaRad`, position within `spreadPx`.
    /// Returns the id. Throws for non-finite values, a scale that is not positive, or past 32 people.
    #[wasm_bindgen(js_name = addPerson)]
    pub fn add_person(
        &mut self,
        x_px: f32,
        y_px: f32,
        px_per_metre: f32,
        theta_rad: f32,
        theta_spread_rad: f32,
        spread_px: f32,
    ) -> Result<u32, JsError> {
        self.session
            .core
            .add_person_in_image([x_px, y_px], px_per_metre, theta_rad, theta_spread_rad, spread_px)
            .map_err(js_error)
    }

    /// Stops tracking person `id`.
    pub fn remove(&mut self, id: u32) {
        self.session.core.remove(id);
    }

    /// As `CalibratedTracker.update`; `ground` is the feet pixel here and `pxPerMetre` the scale.
    #[wasm_bindgen(unchecked_return_type = "CalibratedPerson[]")]
    pub fn update(&mut self, frame: JsFrame, timestamp_ms: f64) -> Result<JsValue, JsError> {
        self.session.update(frame, timestamp_ms)
    }

    /// Forgets every person and the background model; ids keep counting up.
    pub fn reset(&mut self) {
        self.session.core.reset();
    }

    /// Milliseconds the last `update()` took.
    #[wasm_bindgen(getter, js_name = lastMs)]
    pub fn last_ms(&self) -> f64 {
        self.session.last_ms
    }

    /// People tracked.
    #[wasm_bindgen(getter, js_name = personCount)]
    pub fn person_count(&self) -> usize {
        self.session.core.people().len()
    }
}
