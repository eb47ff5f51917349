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
    #[wasm_bindgen(js_name = stageMs)]
    pub fn stage_ms(&self) -> Result<JsValue, JsError> {
        serde_wasm_bindgen::to_value(&self.stage_ms).map_err(|e| JsError::new(&e.to_string()))
    }
}

/// Options accepted by `new PoseDetector(modelBytes, options)`; every field optional.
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

/// One person, shaped like the pose APIs of TF.js pose-detection.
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

/// Finds people and their pose in frames with a cascades model (`models/cascades-vN.bin`).
///
/// ```text
/// const d = new PoseDetector(new Uint8Array(await (await fetch(url)).arrayBuffer()), {cascades: 100});
/// d.setFrameSize(w, h);
/// new Uint8Array(memory.buffer, d.inputPtr(), d.inputLen()).set(rgba);
/// const poses = d.detect();   // [{box, score, keypoints: [{name, x, y, score}], keypoints3D, viewpoint, phase}]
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
}

#[wasm_bindgen]
impl PoseDetector {
    /// `new PoseDetector(modelBytes, {stridePx = 8, scaleStep = 1.2, cascades = 100,
    /// filterCascades = 10, minScore = 0.2, maxOverlap = 0.3, maxPeople = 16, seed, borderPx = 0,
    /// minHeightPx = 96})` (`seed`: cascades drawn on line; `borderPx`: a replicated border so that
    /// people filling the frame are found; `minHeightPx`: the smallest person sought, 32-192 px).
    /// Throws on a
    /// bad model (naming what is wrong with it) or an invalid or unknown option.
    #[wasm_bindgen(constructor)]
    pub fn new(model: &[u8], options: JsValue) -> Result<PoseDetector, JsError> {
        let opts: JsDetectOptions = js_options(options, JsDetectOptions::KEYS, "PoseDetector")?;
        let d = DetectOptions::default();
        let options = DetectOptions {
            stride_px: opts.stride_px.map(|v| to_index("stridePx", v)).transpose()?.unwrap_or(d.stride_px),
            scale_step: opts.scale_step.unwrap_or(d.scale_step),
            cascades: opts.cascades.map(|v| to_index("cascades", v)).transpose()?.unwrap_or(d.cascades),
            filter_cascades: opts
                .filter_cascades
                .map(|v| to_index("filterCascades", v))
                .transpose()?
                .unwrap_or(d.filter_cascades),
            min_score: opts.min_score.unwrap_or(d.min_score),
            max_overlap: opts.max_overlap.unwrap_or(d.max_overlap),
            max_people: opts.max_people.map(|v| to_index("maxPeople", v)).transpose()?.unwrap_or(d.max_people),
            online_seed: opts.seed.map(|v| to_index("seed", v)).transpose()?.map(|v| v as u64),
            border_px: opts.border_px.map(|v| to_index("borderPx", v)).transpose()?.unwrap_or(d.border_px),
            min_height_px: opts.min_height_px.unwrap_or(d.min_height_px),
        };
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
        })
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

    /// The people in the frame in the input buffer, strongest first. Throws if no frame size was
    /// set.
    pub fn detect(&mut self) -> Result<JsValue, JsError> {
        let t0 = self.clock.now_ms();
        let view = RgbaView::new(&self.rgba, self.size.0, self.size.1).map_err(js_error)?;
        self.gray.set_from_rgba(&view);
        let gray = self.clock.now_ms() - t0;
        let clock = &self.clock;
        let s = self.detector.detect_timed(&self.gray, &mut self.found, &mut || clock.now_ms()).map_err(js_error)?;
        self.stages =
            JsStageMs { gray, pyramid: s.pyramid, histograms: s.histograms, cascades: s.cascades, peaks: s.peaks };
        let poses: Vec<JsPose> = self.found.iter().map(JsPose::from).collect();
        serde_wasm_bindgen::to_value(&poses).map_err(|e| JsError::new(&e.to_string()))
    }

    /// Copies `data` (`width * height * 4` RGBA bytes) into the input buffer and detects. Throws on
    /// a size or length mismatch.
    #[wasm_bindgen(js_name = detectRgba)]
    pub fn detect_rgba(&mut self, data: &[u8], width: f64, height: f64) -> Result<JsValue, JsError> {
        let (w, h) = (to_index("width", width)?, to_index("height", height)?);
        RgbaView::new(data, w, h).map_err(js_error)?;
        self.set_frame_size(width, height)?;
        self.rgba.copy_from_slice(data);
        self.detect()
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
    #[wasm_bindgen(js_name = stageMs)]
    pub fn stage_ms(&self) -> Result<JsValue, JsError> {
        serde_wasm_bindgen::to_value(&self.stages).map_err(|e| JsError::new(&e.to_string()))
    }

    /// The skeleton's bones as pairs of keypoint indices, flattened: `[a0, b0, a1, b1, ...]`.
    #[wasm_bindgen(js_name = skeletonEdges)]
    pub fn skeleton_edges() -> Vec<u32> {
        crate::skeleton::BONES.iter().flat_map(|(a, b)| [a.index() as u32, b.index() as u32]).collect()
    }

    /// The skeleton's joint names, in keypoint order.
    #[wasm_bindgen(js_name = jointNames)]
    pub fn joint_names() -> Vec<JsValue> {
        JOINT_NAMES.iter().map(|n| JsValue::from_str(n)).collect()
    }
}
