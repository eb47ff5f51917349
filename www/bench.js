// bench.js: the browser benchmark behind bench.html.
//
// Part 1, always: the wasm FrameProcessor (the HOG stages). Each build is loaded as its own module
// instance (a dynamic import of its URL, so each has its own wasm memory): scalar from
// target/wasm-scalar/pkg/, simd128 from pkg/. For every frame size, each build gets WARMUP_FRAMES
// untimed frames, then N timed ones (?frames=N). The timed region is only p.process(): the synthetic
// RGBA frame is copied into wasm memory before the clock starts. Builds alternate per frame size so
// that neither one always runs on a colder or hotter machine.
//
// Results go to the table and to window.__benchResults, an array of
//   {build, version, width, height, frames, msPerFrame, stages: {gray, ..., total}}
// with msPerFrame the mean of performance.now() around process() and stages the mean of each stage
// p.stageMs() reports (whatever stages the library measures; the table follows them).
//
// Part 2, with ?detector=URL (a cascades model blob): our PoseDetector, both builds, raced against
// OpenCV.js's HOG people detector (see detectorBench() for what is timed). It needs
// node_modules/@techstark/opencv-js (npm ci); if OpenCV.js cannot load, part 2 still reports ours and
// says why OpenCV.js is missing. More parameters:
//   ?images=URL     a JSON manifest {"files": [URL, ...]} (relative to the manifest) of PNG/JPEG frames,
//                   all of one size; without it, DISTINCT_FRAMES synthetic 640x480 frames;
//   ?options=JSON   options for new PoseDetector(model, options) (default {}: the library's defaults);
//   ?opencvInput=gray|rgb  what OpenCV.js gets, converted from the same RGBA with cv.cvtColor (gray,
//                   the default, is what our detector works on; rgb makes OpenCV take the strongest
//                   channel's gradient, as scripts/opencv-hog.py does with BGR).
// Its result is window.__benchDetector (shape in detectorBench()).
//
// window.__benchDone is set when everything asked for has finished. A failure sets
// window.__benchError (and shows #error) instead.

const BUILDS = [
  { build: 'scalar', url: new URL('../target/wasm-scalar/pkg/cascade_pose.js', import.meta.url) },
  { build: 'simd128', url: new URL('../pkg/cascade_pose.js', import.meta.url) },
];
const SIZES = [
  [320, 240],
  [640, 480],
];
const DEFAULT_FRAMES = 50;
const WARMUP_FRAMES = 5;
/** Distinct synthetic frames cycled through, so caches and branch predictors don't see one frame only. */
const DISTINCT_FRAMES = 4;

/**
 * A deterministic test frame: a gradient background, a moving bright disc and seeded noise, so every
 * orientation bin gets some energy and the frames differ.
 */
function syntheticFrame(width, height, index) {
  const rgba = new Uint8ClampedArray(width * height * 4);
  let seed = 0x9e3779b9 ^ index;
  const cx = width * (0.3 + 0.1 * index);
  const cy = height * 0.5;
  const r2 = (Math.min(width, height) * 0.2) ** 2;
  for (let y = 0, i = 0; y < height; y++) {
    for (let x = 0; x < width; x++, i += 4) {
      seed = (Math.imul(seed, 1664525) + 1013904223) >>> 0; // LCG (Numerical Recipes)
      const noise = (seed >>> 24) / 16;
      const inside = (x - cx) ** 2 + (y - cy) ** 2 < r2;
      const base = inside ? 220 : (x * 255) / width * 0.5 + (y * 255) / height * 0.3;
      rgba[i] = base + noise;
      rgba[i + 1] = base * 0.9 + noise;
      rgba[i + 2] = base * 0.7 + noise;
      rgba[i + 3] = 255;
    }
  }
  return rgba;
}

async function loadBuild({ build, url }) {
  let module;
  try {
    module = await import(url.href);
  } catch (error) {
    throw new Error(`could not load the ${build} build from ${url.pathname} (run bash scripts/build-wasm.sh): ${error.message}`);
  }
  const wasm = await module.default();
  return { build, module, wasm, version: module.version() };
}

function runCase({ build, module, wasm, version }, width, height, frames, images) {
  const p = new module.FrameProcessor({});
  try {
    p.setFrameSize(width, height);
    const sums = {};
    let wallMs = 0;
    for (let f = 0; f < WARMUP_FRAMES + frames; f++) {
      // A fresh view every frame: memory growth detaches old ones.
      new Uint8Array(wasm.memory.buffer, p.inputPtr(), p.inputLen()).set(images[f % images.length]);
      const t0 = performance.now();
      p.process();
      const t1 = performance.now();
      if (f < WARMUP_FRAMES) continue;
      wallMs += t1 - t0;
      for (const [key, ms] of Object.entries(p.stageMs())) sums[key] = (sums[key] ?? 0) + ms;
    }
    const stages = Object.fromEntries(Object.entries(sums).map(([key, sum]) => [key, sum / frames]));
    return { build, version, width, height, frames, msPerFrame: wallMs / frames, stages };
  } finally {
    p.free();
  }
}

/** Adds a result row; the header is written from the first result's stage names. */
function addRow(table, result, ratio) {
  const stageKeys = Object.keys(result.stages);
  if (table.tHead.rows.length === 0) {
    const header = table.tHead.insertRow();
    for (const text of ['build', 'version', 'frame', 'ms/frame', ...stageKeys.map((key) => `${key} (wasm)`), 'simd/scalar']) {
      header.appendChild(document.createElement('th')).textContent = text;
    }
  }
  const row = table.tBodies[0].insertRow();
  const cells = [
    result.build,
    result.version,
    `${result.width}x${result.height}`,
    result.msPerFrame.toFixed(3),
    ...stageKeys.map((key) => result.stages[key].toFixed(3)),
    ratio === undefined ? '' : ratio.toFixed(2),
  ];
  for (const text of cells) row.insertCell().textContent = text;
}

/** Yields to the event loop so the status text gets painted between cases. */
const nextTask = () => new Promise((resolve) => setTimeout(resolve, 0));

// ---- Part 2: PoseDetector vs OpenCV.js HOG --------------------------------------------------------

const OPENCV_URL = new URL('../node_modules/@techstark/opencv-js/dist/opencv.js', import.meta.url);
/** Compiling OpenCV.js's ~8 MB of embedded wasm takes seconds on a busy 2-core machine. */
const OPENCV_INIT_TIMEOUT_MS = 120_000;
/**
 * OpenCV's own defaults for detectMultiScale (objdetect.hpp, 4.x), spelled out: hitThreshold 0,
 * winStride = the block stride (8, 8), no padding, scale 1.05, finalThreshold (group threshold) 2,
 * no mean-shift grouping. The same as scripts/opencv-hog.py's defaults.
 */
const OPENCV_HOG = { hitThreshold: 0, winStride: [8, 8], padding: [0, 0], scale: 1.05, finalThreshold: 2, useMeanshiftGrouping: false };
/** Untimed frames per detector before the timed ones: wasm tier-up, first allocations. */
const DETECTOR_WARMUP_FRAMES = 2;
const SYNTHETIC_SIZE = [640, 480];

/** The detector part's URL parameters, checked before anything runs; null without ?detector=. */
function detectorParams(search) {
  const detector = search.get('detector');
  if (detector === null) return null;
  let options = {};
  if (search.has('options')) {
    try {
      options = JSON.parse(search.get('options'));
    } catch (error) {
      throw new Error(`?options= must be a JSON object: ${error.message}`);
    }
    if (options === null || typeof options !== 'object' || Array.isArray(options)) throw new Error('?options= must be a JSON object');
  }
  const opencvInput = search.get('opencvInput') ?? 'gray';
  if (opencvInput !== 'gray' && opencvInput !== 'rgb') throw new Error(`?opencvInput=${opencvInput} must be gray or rgb`);
  return {
    modelUrl: new URL(detector, location.href),
    imagesUrl: search.has('images') ? new URL(search.get('images'), location.href) : null,
    options,
    opencvInput,
  };
}

async function fetchOk(url, what) {
  let response;
  try {
    response = await fetch(url);
  } catch (error) {
    throw new Error(`could not fetch ${what} from ${url.pathname}: ${error.message}`);
  }
  if (!response.ok) throw new Error(`could not fetch ${what} from ${url.pathname}: HTTP ${response.status}`);
  return response;
}

/**
 * The frames every detector sees, as RGBA: the manifest's images decoded without colour conversion
 * (so the bytes are the file's pixels), or synthetic ones.
 * @returns {Promise<{source, description, width, height, files, rgba: Uint8ClampedArray[]}>}
 */
async function loadFrames(imagesUrl) {
  if (imagesUrl === null) {
    const [width, height] = SYNTHETIC_SIZE;
    return {
      source: 'synthetic',
      description: `${DISTINCT_FRAMES} synthetic ${width}x${height} frames (gradient background, a bright disc, seeded noise; no people)`,
      width,
      height,
      files: Array.from({ length: DISTINCT_FRAMES }, (_, i) => `synthetic-${i}`),
      rgba: Array.from({ length: DISTINCT_FRAMES }, (_, i) => syntheticFrame(width, height, i)),
    };
  }
  const manifest = await (await fetchOk(imagesUrl, 'the image list')).json();
  if (!Array.isArray(manifest.files) || manifest.files.length === 0) throw new Error(`${imagesUrl.pathname}: "files" must be a non-empty array`);
  const frames = { source: 'images', description: '', width: 0, height: 0, files: [], rgba: [] };
  for (const file of manifest.files) {
    const url = new URL(file, imagesUrl);
    const blob = await (await fetchOk(url, 'a frame')).blob();
    let bitmap;
    try {
      bitmap = await createImageBitmap(blob, { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
    } catch (error) {
      throw new Error(`${url.pathname} could not be decoded as an image: ${error.message}`);
    }
    const { width, height } = bitmap;
    if (frames.rgba.length === 0) Object.assign(frames, { width, height });
    else if (width !== frames.width || height !== frames.height) {
      throw new Error(`${url.pathname} is ${width}x${height}, the first frame ${frames.width}x${frames.height}: all frames must have one size`);
    }
    const context = new OffscreenCanvas(width, height).getContext('2d', { willReadFrequently: true });
    context.drawImage(bitmap, 0, 0);
    bitmap.close();
    frames.rgba.push(context.getImageData(0, 0, width, height).data);
    frames.files.push(decodeURIComponent(url.pathname.split('/').pop()));
  }
  frames.description = `${frames.rgba.length} ${frames.width}x${frames.height} images, decoded in the page`;
  return frames;
}

/** Linear interpolation between order statistics (numpy's default); NaN for no values. */
function quantile(values, q) {
  if (values.length === 0) return NaN;
  const sorted = [...values].sort((a, b) => a - b);
  const at = (sorted.length - 1) * q;
  const lo = Math.floor(at);
  const hi = Math.min(lo + 1, sorted.length - 1);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo);
}

const summary = (values) => ({
  p50: quantile(values, 0.5),
  p90: quantile(values, 0.9),
  mean: values.reduce((a, b) => a + b, 0) / values.length,
});

/** One of our builds as a contestant: the frame is copied into wasm memory outside the clock. */
function ourContestant({ build, module, wasm, version }, modelBytes, options, width, height) {
  let d;
  try {
    d = new module.PoseDetector(modelBytes, options);
  } catch (error) {
    throw new Error(`new PoseDetector(model, ${JSON.stringify(options)}) failed in the ${build} build: ${error.message}`);
  }
  d.setFrameSize(width, height);
  const hasStages = typeof d.stageMs === 'function'; // older builds had lastMs only
  return {
    kind: 'ours',
    build,
    version,
    input: 'RGBA',
    run(rgba) {
      // A fresh view every frame: memory growth detaches old ones.
      new Uint8Array(wasm.memory.buffer, d.inputPtr(), d.inputLen()).set(rgba);
      const t0 = performance.now();
      const poses = d.detect();
      const ms = performance.now() - t0;
      return { ms, count: poses.length, lastMs: d.lastMs, windows: d.windows, stages: hasStages ? d.stageMs() : null };
    },
    free: () => d.free(),
  };
}

/** An exception thrown by OpenCV.js's C++ arrives as a pointer; this gets its message. */
function opencvMessage(cv, error) {
  if (typeof error === 'number' && typeof cv?.exceptionFromPtr === 'function') {
    try {
      return cv.exceptionFromPtr(error).msg;
    } catch {
      // fall through: not an exception pointer after all
    }
  }
  return error instanceof Error ? error.message : String(error);
}

/**
 * Loads OpenCV.js with a <script> (it is a UMD bundle that sets window.cv) and waits for its runtime.
 * This build's cv is an Emscripten Module whose `then` calls back with the Module itself, which is
 * again a thenable: awaiting it (or resolving a promise with it) never settles. So the wait is on
 * onRuntimeInitialized (or calledRun, if it already ran), and cv is read from window afterwards.
 */
async function loadOpenCv() {
  const t0 = performance.now();
  await new Promise((resolve, reject) => {
    const script = document.createElement('script');
    script.src = OPENCV_URL.href;
    script.onload = resolve;
    script.onerror = () => reject(new Error(`${OPENCV_URL.pathname} could not be loaded (npm ci installs @techstark/opencv-js)`));
    document.head.appendChild(script);
  });
  const cv = window.cv;
  if (!cv || typeof cv !== 'object') throw new Error(`${OPENCV_URL.pathname} loaded but set no window.cv`);
  await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`OpenCV.js runtime not initialised after ${OPENCV_INIT_TIMEOUT_MS / 1000} s`)), OPENCV_INIT_TIMEOUT_MS);
    const done = () => {
      clearTimeout(timer);
      resolve();
    };
    if (cv.calledRun) return done();
    const previous = cv.onRuntimeInitialized;
    cv.onRuntimeInitialized = () => {
      previous?.();
      done();
    };
    const previousAbort = cv.onAbort;
    cv.onAbort = (what) => {
      previousAbort?.(what);
      clearTimeout(timer);
      reject(new Error(`OpenCV.js aborted while starting: ${what}`));
    };
  });
  if (typeof cv.HOGDescriptor !== 'function') throw new Error('this OpenCV.js build has no HOGDescriptor');
  const buildInfo = typeof cv.getBuildInformation === 'function' ? cv.getBuildInformation() : '';
  const line = (label) => buildInfo.match(new RegExp(`${label}\\s*(.*)`))?.[1]?.trim() ?? null;
  return {
    cv,
    initMs: performance.now() - t0,
    version: buildInfo.match(/General configuration for OpenCV ([^\s=]+)/)?.[1] ?? 'unknown',
    parallel: line('Parallel framework:'),
  };
}

/**
 * OpenCV.js's HOGDescriptor with the default people detector (Dalal & Triggs' INRIA linear SVM) as a
 * contestant. Its HOG takes CV_8UC1 or CV_8UC3 only (hog.cpp asserts it), not RGBA: the RGBA frame
 * is copied into a CV_8UC4 Mat outside the clock; the timed region is cvtColor to gray (or RGB) plus
 * detectMultiScale, the same work our detect() does from RGBA. Both parts are also kept apart.
 */
function opencvContestant({ cv, version }, input, width, height) {
  const hog = new cv.HOGDescriptor();
  const people = cv.HOGDescriptor.getDefaultPeopleDetector();
  // setSVMDetector takes a Mat here (not the FloatVector getDefaultPeopleDetector returns).
  const coefficients = Array.from({ length: people.size() }, (_, i) => people.get(i));
  people.delete();
  const svm = cv.matFromArray(coefficients.length, 1, cv.CV_32F, coefficients);
  hog.setSVMDetector(svm);
  const src = new cv.Mat(height, width, cv.CV_8UC4);
  const converted = new cv.Mat();
  const rects = new cv.RectVector();
  const weights = new cv.DoubleVector();
  const code = input === 'gray' ? cv.COLOR_RGBA2GRAY : cv.COLOR_RGBA2RGB;
  const p = OPENCV_HOG;
  const winStride = new cv.Size(...p.winStride);
  const padding = new cv.Size(...p.padding);
  return {
    kind: 'opencv',
    build: 'opencv.js',
    version,
    input: input === 'gray' ? 'gray (CV_8UC1)' : 'RGB (CV_8UC3)',
    run(rgba) {
      src.data.set(rgba);
      try {
        const t0 = performance.now();
        cv.cvtColor(src, converted, code);
        const t1 = performance.now();
        hog.detectMultiScale(converted, rects, weights, p.hitThreshold, winStride, padding, p.scale, p.finalThreshold, p.useMeanshiftGrouping);
        const t2 = performance.now();
        return { ms: t2 - t0, count: rects.size(), stages: { cvtColor: t1 - t0, detectMultiScale: t2 - t1 } };
      } catch (error) {
        throw new Error(`OpenCV.js detectMultiScale failed: ${opencvMessage(cv, error)}`);
      }
    },
    free() {
      for (const object of [hog, svm, src, converted, rects, weights]) object.delete();
    },
  };
}

/** Per-contestant results from its per-frame samples. */
function summarise(contestant, samples, frames) {
  const stageKeys = samples[0].stages ? Object.keys(samples[0].stages) : [];
  const byImage = frames.files.map(() => []);
  samples.forEach((s) => byImage[s.image].push(s.count));
  const result = {
    detector: contestant.kind === 'ours' ? 'cascade-pose PoseDetector' : 'OpenCV.js HOGDescriptor, default people detector',
    build: contestant.build,
    version: contestant.version,
    input: contestant.input,
    frames: samples.length,
    msPerFrame: summary(samples.map((s) => s.ms)),
    stagesP50: stageKeys.length ? Object.fromEntries(stageKeys.map((k) => [k, quantile(samples.map((s) => s.stages[k]), 0.5)])) : null,
    detectionsPerFrame: summary(samples.map((s) => s.count)).mean,
    detectionsByImage: Object.fromEntries(frames.files.map((file, i) => [file, byImage[i].length ? summary(byImage[i]).mean : null])),
  };
  if (contestant.kind === 'ours') {
    result.lastMs = summary(samples.map((s) => s.lastMs));
    result.windowsPerFrame = quantile(samples.map((s) => s.windows), 0.5);
  }
  return result;
}

function addDetectorRow(table, r) {
  if (table.tHead.rows.length === 0) {
    const header = table.tHead.insertRow();
    for (const text of ['detector', 'build', 'input', 'ms p50', 'ms p90', 'stages (p50 ms)', 'detections/frame']) {
      header.appendChild(document.createElement('th')).textContent = text;
    }
  }
  const row = table.tBodies[0].insertRow();
  const stages = r.stagesP50 ? Object.entries(r.stagesP50).map(([k, ms]) => `${k} ${ms.toFixed(2)}`).join(', ') : 'n/a';
  for (const text of [r.detector, `${r.build} ${r.version}`, r.input, r.msPerFrame.p50.toFixed(2), r.msPerFrame.p90.toFixed(2), stages, r.detectionsPerFrame.toFixed(2)]) {
    row.insertCell().textContent = text;
  }
}

/**
 * Our PoseDetector (each build) and OpenCV.js's HOG on the same RGBA frames, cycled to N timed frames
 * after DETECTOR_WARMUP_FRAMES untimed ones. The detectors take turns frame by frame (the order
 * rotating every frame), so machine noise and thermal drift spread over all of them alike. Result:
 *   {frames: {source, description, width, height, files}, model: {url, bytes}, options,
 *    warmupFrames, timedFrames, ours: [result], opencv: {available, error?, version, initMs,
 *    parallel, params, ...result}, ratios: {opencvOverSimd128, opencvOverScalar} (medians)}
 * with result = {detector, build, version, input, frames, msPerFrame: {p50, p90, mean},
 *   stagesP50, detectionsPerFrame, detectionsByImage: {file: mean count}} (ours also lastMs, the
 *   library's own clock, and windowsPerFrame). Times are performance.now() around detect(), or
 *   around cvtColor + detectMultiScale.
 */
async function detectorBench(builds, params, frames, status, table) {
  status.textContent = 'detectors: loading the model, the frames and OpenCV.js…';
  await nextTask();
  const modelBytes = new Uint8Array(await (await fetchOk(params.modelUrl, 'the detector model')).arrayBuffer());
  const images = await loadFrames(params.imagesUrl);
  const contestants = builds.map((b) => ourContestant(b, modelBytes, params.options, images.width, images.height));
  // OpenCV.js failing (to load, to set up, or on a frame) leaves it out with the reason; ours goes on.
  let opencv;
  const dropOpenCv = (error) => {
    opencv = { available: false, error: opencvMessage(window.cv, error) };
    console.warn(`bench: OpenCV.js is not available: ${opencv.error}`);
  };
  try {
    const loaded = await loadOpenCv();
    opencv = { available: true, version: loaded.version, initMs: loaded.initMs, parallel: loaded.parallel };
    contestants.push(opencvContestant(loaded, params.opencvInput, images.width, images.height));
  } catch (error) {
    dropOpenCv(error);
  }

  const samples = contestants.map(() => []);
  try {
    const total = DETECTOR_WARMUP_FRAMES + frames;
    for (let f = 0; f < total; f++) {
      status.textContent = `detectors: frame ${f + 1} of ${total} (${DETECTOR_WARMUP_FRAMES} warm-up)…`;
      await nextTask();
      // Timed frame t shows image t mod n, so N >= n timed frames cover every image.
      const n = images.rgba.length;
      const image = (((f - DETECTOR_WARMUP_FRAMES) % n) + n) % n;
      for (let k = 0; k < contestants.length; k++) {
        const c = (f + k) % contestants.length;
        let sample;
        try {
          sample = contestants[c].run(images.rgba[image]);
        } catch (error) {
          if (contestants[c].kind !== 'opencv') throw error;
          dropOpenCv(error);
          contestants.splice(c, 1)[0].free();
          samples.splice(c, 1);
          break; // the turn order changed; the next frame starts afresh
        }
        if (f >= DETECTOR_WARMUP_FRAMES) samples[c].push({ ...sample, image });
      }
    }
  } finally {
    for (const c of contestants) c.free();
  }
  opencv.params = { ...OPENCV_HOG, input: params.opencvInput };

  const results = contestants.map((c, i) => summarise(c, samples[i], images));
  const ours = results.filter((r, i) => contestants[i].kind === 'ours');
  if (opencv.available) Object.assign(opencv, results.find((r, i) => contestants[i].kind === 'opencv'));
  const ratio = (build) => {
    const r = ours.find((o) => o.build === build);
    return opencv.available && r ? opencv.msPerFrame.p50 / r.msPerFrame.p50 : null;
  };
  for (const r of results) addDetectorRow(table, r);
  const { rgba, ...framesInfo } = images;
  return {
    frames: framesInfo,
    model: { url: params.modelUrl.pathname, bytes: modelBytes.length },
    options: params.options,
    warmupFrames: DETECTOR_WARMUP_FRAMES,
    timedFrames: frames,
    ours,
    opencv,
    ratios: { opencvOverSimd128: ratio('simd128'), opencvOverScalar: ratio('scalar') },
  };
}

async function main() {
  const status = document.querySelector('#status');
  const table = document.querySelector('#results');
  const search = new URLSearchParams(location.search);
  const requested = search.get('frames');
  const frames = requested === null ? DEFAULT_FRAMES : Number(requested);
  if (!Number.isInteger(frames) || frames < 1) throw new Error(`?frames=${requested} must be a whole number >= 1`);
  const detector = detectorParams(search);

  const builds = [];
  for (const build of BUILDS) builds.push(await loadBuild(build));
  const results = [];
  for (const [width, height] of SIZES) {
    const images = Array.from({ length: DISTINCT_FRAMES }, (_, i) => syntheticFrame(width, height, i));
    const bySize = {};
    for (const build of builds) {
      status.textContent = `running ${build.build} at ${width}x${height}, ${frames} frames…`;
      await nextTask();
      const result = runCase(build, width, height, frames, images);
      bySize[build.build] = result;
      results.push(result);
      const ratio = build.build === 'simd128' && bySize.scalar ? result.msPerFrame / bySize.scalar.msPerFrame : undefined;
      addRow(table, result, ratio);
    }
  }
  const hogDone = `${frames} timed frames per row after ${WARMUP_FRAMES} warm-up frames; times are means in ms`;
  status.textContent = `done: ${hogDone}.`;
  window.__benchResults = results;

  if (detector !== null) {
    const section = document.querySelector('#detector');
    section.hidden = false;
    const result = await detectorBench(builds, detector, frames, status, document.querySelector('#detector-results'));
    const note = document.querySelector('#detector-note');
    note.textContent =
      `${result.frames.description}; ${frames} timed frames per detector after ${DETECTOR_WARMUP_FRAMES} warm-up, ` +
      `interleaved frame by frame; model ${result.model.url} (${result.model.bytes} bytes), options ${JSON.stringify(result.options)}. ` +
      (result.opencv.available
        ? `OpenCV.js ${result.opencv.version} / ours (median ms): ${result.ratios.opencvOverSimd128?.toFixed(2)}x simd128, ${result.ratios.opencvOverScalar?.toFixed(2)}x scalar.`
        : `OpenCV.js is not available: ${result.opencv.error}`);
    status.textContent = `done: FrameProcessor ${hogDone}; detectors below (medians and p90 in ms).`;
    window.__benchDetector = result;
  }
  window.__benchDone = true;
}

main().catch((error) => {
  const message = error instanceof Error ? error.message : String(error);
  window.__benchError = message;
  const box = document.querySelector('#error');
  box.textContent = message;
  box.hidden = false;
  document.querySelector('#status').textContent = 'failed';
  console.error(`bench: ${message}`);
});
