#!/usr/bin/env node
// bench-browser.mjs: runs www/bench.html in headless Chromium and prints ms/frame of the wasm
// FrameProcessor for the scalar and simd128 builds, per frame size, with the simd/scalar ratio; with
// --detector, also races our PoseDetector (both builds) against OpenCV.js's HOG people detector.
//
//   node scripts/bench-browser.mjs [--frames N]      (after bash scripts/build-wasm.sh)
//   node scripts/bench-browser.mjs --detector MODEL.bin [--images DIR] [--frames N]
//        [--options '{"stridePx": 8}'] [--opencv-input gray|rgb]
//
// --detector MODEL.bin  a cascades model (e.g. models/cascades-v3.bin); a file outside the repository
//                       is copied to target/bench/model.bin so the page can fetch it.
// --images DIR          every .png/.jpg/.jpeg in DIR (sorted by name, all of one size) is a frame, decoded
//                       in the page; files outside the repository are copied to target/bench/frames/.
//                       Without it: deterministic synthetic 640x480 frames (no people in them).
// --frames N            timed frames per row (FrameProcessor) and per detector (frames are cycled).
// --options JSON        new PoseDetector(model, options) (default {}: the library's defaults).
// --opencv-input        what OpenCV.js's HOG gets, converted from the same RGBA: gray (default) or rgb.
//
// OpenCV.js is @techstark/opencv-js from node_modules (npm ci). If it cannot load, the run says so and
// still reports our detector. Results of a --detector run also go to target/bench/browser-detector.json.
//
// Serves the repository itself on 127.0.0.1 (scripts/lib/harness.mjs), so nothing else needs to run.
// Exits non-zero if the page reports an error or produces no results in time.

import { copyFileSync, existsSync, mkdirSync, readdirSync, rmSync, statSync, writeFileSync } from 'node:fs';
import path from 'node:path';
import { launchChromium, REPO_ROOT, serveRepo } from './lib/harness.mjs';

const DEFAULT_FRAMES = 50;
/** Generous: 2 builds x 2 sizes x N frames; a scalar 640x480 frame is tens of ms on these machines. */
const TIMEOUT_MS = 10 * 60 * 1000;
/** Added per detector frame: OpenCV.js's HOG at scale 1.05 takes about a second on a busy 2-core machine. */
const DETECTOR_TIMEOUT_MS_PER_FRAME = 10 * 1000;
const BENCH_DIR = path.join(REPO_ROOT, 'target', 'bench');
const RESULTS_JSON = path.join(BENCH_DIR, 'browser-detector.json');
const IMAGE_EXTENSIONS = new Set(['.png', '.jpg', '.jpeg']);
const USAGE =
  'usage: node scripts/bench-browser.mjs [--frames N] [--detector MODEL.bin [--images DIR] [--options JSON] [--opencv-input gray|rgb]]';

function parseArgs(argv) {
  const args = { frames: DEFAULT_FRAMES, detector: null, images: null, options: null, opencvInput: 'gray' };
  const valued = { '--frames': 'frames', '--detector': 'detector', '--images': 'images', '--options': 'options', '--opencv-input': 'opencvInput' };
  for (let i = 0; i < argv.length; i++) {
    const arg = argv[i];
    if (arg === '-h' || arg === '--help') {
      console.log(USAGE);
      process.exit(0);
    }
    const [flag, inline] = arg.includes('=') ? [arg.slice(0, arg.indexOf('=')), arg.slice(arg.indexOf('=') + 1)] : [arg, undefined];
    if (!(flag in valued)) throw new Error(`unknown argument ${arg} (${USAGE})`);
    const value = inline ?? argv[++i];
    if (value === undefined) throw new Error(`${flag} needs a value (${USAGE})`);
    args[valued[flag]] = value;
  }
  args.frames = Number(args.frames);
  if (!Number.isInteger(args.frames) || args.frames < 1) throw new Error(`--frames must be a whole number >= 1, got ${args.frames}`);
  if (args.detector === null && (args.images !== null || args.options !== null)) throw new Error('--images and --options need --detector');
  if (args.options !== null) {
    let parsed;
    try {
      parsed = JSON.parse(args.options);
    } catch (error) {
      throw new Error(`--options must be JSON: ${error.message}`);
    }
    if (parsed === null || typeof parsed !== 'object' || Array.isArray(parsed)) throw new Error('--options must be a JSON object');
  }
  if (!['gray', 'rgb'].includes(args.opencvInput)) throw new Error(`--opencv-input must be gray or rgb, got ${args.opencvInput}`);
  return args;
}

const insideRepo = (file) => file.startsWith(REPO_ROOT + path.sep);
/** The server's URL path of a file inside the repository. */
const urlPath = (file) => '/' + path.relative(REPO_ROOT, file).split(path.sep).map(encodeURIComponent).join('/');

/** The model as a URL path the page can fetch: in place inside the repo, else copied into target/bench/. */
function stageModel(model) {
  const file = path.resolve(model);
  if (!existsSync(file) || !statSync(file).isFile()) throw new Error(`--detector ${model}: no such file`);
  if (insideRepo(file)) return urlPath(file);
  mkdirSync(BENCH_DIR, { recursive: true });
  const copy = path.join(BENCH_DIR, 'model.bin');
  copyFileSync(file, copy);
  return urlPath(copy);
}

/** Writes target/bench/frames.json, the page's list of frames (copied into target/bench/frames/ if outside the repo). */
function stageImages(dir) {
  const folder = path.resolve(dir);
  if (!existsSync(folder) || !statSync(folder).isDirectory()) throw new Error(`--images ${dir}: no such folder`);
  const names = readdirSync(folder)
    .filter((name) => IMAGE_EXTENSIONS.has(path.extname(name).toLowerCase()))
    .sort();
  if (names.length === 0) throw new Error(`--images ${dir}: no .png or .jpg files in it`);
  let files = names.map((name) => path.join(folder, name));
  mkdirSync(BENCH_DIR, { recursive: true });
  if (!insideRepo(folder)) {
    const copies = path.join(BENCH_DIR, 'frames');
    rmSync(copies, { recursive: true, force: true });
    mkdirSync(copies);
    files = files.map((file) => {
      const copy = path.join(copies, path.basename(file));
      copyFileSync(file, copy);
      return copy;
    });
  }
  const manifest = path.join(BENCH_DIR, 'frames.json');
  writeFileSync(manifest, JSON.stringify({ source: folder, files: files.map(urlPath) }, null, 1) + '\n');
  return urlPath(manifest);
}

function printTable(results) {
  const fmt = (ms) => ms.toFixed(3).padStart(10);
  const sizeOf = (r) => `${r.width}x${r.height}`;
  const sizes = [...new Set(results.map(sizeOf))];
  const stageKeys = Object.keys(results[0].stages);
  console.log(['frame'.padEnd(9), 'build'.padEnd(8), 'ms/frame'.padStart(10), ...stageKeys.map((k) => k.padStart(10))].join(' '));
  for (const size of sizes) {
    for (const r of results.filter((r) => sizeOf(r) === size)) {
      console.log([size.padEnd(9), r.build.padEnd(8), fmt(r.msPerFrame), ...stageKeys.map((k) => fmt(r.stages[k] ?? NaN))].join(' '));
    }
  }
  console.log('');
  console.log(['frame'.padEnd(9), 'scalar'.padStart(10), 'simd128'.padStart(10), 'simd/scalar'.padStart(12)].join(' '));
  for (const size of sizes) {
    const scalar = results.find((r) => r.build === 'scalar' && sizeOf(r) === size);
    const simd = results.find((r) => r.build === 'simd128' && sizeOf(r) === size);
    const ratio = scalar && simd ? (simd.msPerFrame / scalar.msPerFrame).toFixed(2) : 'n/a';
    console.log([size.padEnd(9), scalar ? fmt(scalar.msPerFrame) : 'n/a'.padStart(10), simd ? fmt(simd.msPerFrame) : 'n/a'.padStart(10), ratio.padStart(12)].join(' '));
  }
}

/** Rows of strings as aligned columns: the first column left-aligned, the others right-aligned. */
function printColumns(rows) {
  const widths = rows[0].map((_, c) => Math.max(...rows.map((row) => row[c].length)));
  for (const row of rows) console.log(row.map((cell, c) => (c === 0 ? cell.padEnd(widths[c]) : cell.padStart(widths[c]))).join('  '));
}

function printDetector(d, modelArg) {
  const ms = (v) => (Number.isFinite(v) ? v.toFixed(2) : 'n/a');
  const count = (v) => (v === null ? '-' : v.toFixed(2));
  console.log('');
  console.log(`People detectors on ${d.frames.description}${d.frames.source === 'images' ? ` (${d.frames.files.length} files)` : ''};`);
  console.log(`  ${d.timedFrames} timed frames per detector (frames cycled) after ${d.warmupFrames} warm-up, the detectors taking turns frame by frame;`);
  console.log(`  model ${modelArg} (${d.model.bytes} bytes), PoseDetector options ${JSON.stringify(d.options)}; times are performance.now() in ms.`);
  console.log('');
  const stageKeys = [...new Set(d.ours.flatMap((r) => Object.keys(r.stagesP50 ?? {})))];
  printColumns([
    ['ours: PoseDetector', 'input', 'ms p50', 'ms p90', ...stageKeys.map((k) => `${k} p50`), 'windows', 'people/frame'],
    ...d.ours.map((r) => [
      `${r.build} ${r.version}`,
      r.input,
      ms(r.msPerFrame.p50),
      ms(r.msPerFrame.p90),
      ...stageKeys.map((k) => ms(r.stagesP50?.[k])),
      String(r.windowsPerFrame),
      r.detectionsPerFrame.toFixed(2),
    ]),
  ]);
  console.log('');
  const o = d.opencv;
  const p = o.params;
  if (o.available) {
    const call = `detectMultiScale(img, rects, weights, hitThreshold ${p.hitThreshold}, winStride (${p.winStride}), padding (${p.padding}), scale ${p.scale}, finalThreshold ${p.finalThreshold}, useMeanshiftGrouping ${p.useMeanshiftGrouping})`;
    console.log(`OpenCV.js ${o.version} HOGDescriptor + getDefaultPeopleDetector(), single-threaded (parallel framework: ${o.parallel ?? 'none listed'}), runtime ready in ${ms(o.initMs)} ms;`);
    console.log(`  ${call};`);
    console.log(`  timed: cv.cvtColor(RGBA -> ${p.input}) + detectMultiScale (the RGBA copy into the Mat is outside the clock).`);
    console.log('');
    printColumns([
      ['OpenCV.js HOG', 'input', 'ms p50', 'ms p90', 'cvtColor p50', 'detectMultiScale p50', 'detections/frame'],
      [`opencv.js ${o.version}`, o.input, ms(o.msPerFrame.p50), ms(o.msPerFrame.p90), ms(o.stagesP50.cvtColor), ms(o.stagesP50.detectMultiScale), o.detectionsPerFrame.toFixed(2)],
    ]);
  } else {
    console.log(`OpenCV.js: NOT AVAILABLE in the page, so there is no OpenCV.js row and no ratio: ${o.error}`);
  }
  if (d.frames.files.length <= 12) {
    console.log('');
    printColumns([
      ['detections per image', ...d.ours.map((r) => `ours ${r.build}`), ...(o.available ? ['opencv.js'] : [])],
      ...d.frames.files.map((file) => [
        file,
        ...d.ours.map((r) => count(r.detectionsByImage[file])),
        ...(o.available ? [count(o.detectionsByImage[file])] : []),
      ]),
    ]);
    if (d.timedFrames < d.frames.files.length) console.log(`  (-: not among the ${d.timedFrames} timed frames)`);
  }
  console.log('');
  const ratio = (v) => (v === null ? 'n/a (OpenCV.js not available)' : `${v.toFixed(2)}x`);
  console.log(`OpenCV.js ms / ours simd128 ms (medians): ${ratio(d.ratios.opencvOverSimd128)}`);
  console.log(`OpenCV.js ms / ours scalar ms (medians):  ${ratio(d.ratios.opencvOverScalar)}`);
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  for (const pkg of ['pkg', 'target/wasm-scalar/pkg']) {
    if (!existsSync(path.join(REPO_ROOT, pkg, 'cascade_pose.js'))) {
      throw new Error(`${pkg}/cascade_pose.js is missing: run bash scripts/build-wasm.sh first`);
    }
  }
  const query = new URLSearchParams({ frames: String(args.frames) });
  let timeoutMs = TIMEOUT_MS;
  if (args.detector !== null) {
    query.set('detector', stageModel(args.detector));
    if (args.images !== null) query.set('images', stageImages(args.images));
    if (args.options !== null) query.set('options', args.options);
    query.set('opencvInput', args.opencvInput);
    timeoutMs += args.frames * DETECTOR_TIMEOUT_MS_PER_FRAME;
  }
  const server = await serveRepo();
  const browser = await launchChromium();
  try {
    const page = await browser.newPage();
    page.on('pageerror', (error) => console.error(`page error: ${error.message}`));
    page.on('console', (message) => message.type() === 'warning' && message.text().startsWith('bench:') && console.error(message.text()));
    await page.goto(`${server.origin}/www/bench.html?${query}`);
    await page.waitForFunction(() => window.__benchDone || window.__benchError, null, { timeout: timeoutMs, polling: 250 });
    const { results, detector, error, userAgent } = await page.evaluate(() => ({
      results: window.__benchResults,
      detector: window.__benchDetector,
      error: window.__benchError,
      userAgent: navigator.userAgent,
    }));
    if (error) throw new Error(`the benchmark page failed: ${error}`);
    const browserName = userAgent.match(/(Headless)?Chrome\/[\d.]+/)?.[0] ?? userAgent;
    console.log(`cascade-pose ${results[0].version}, ${args.frames} timed frames per row (means in ms; stages as the wasm measures them), ${browserName}`);
    printTable(results);
    if (detector) {
      printDetector(detector, args.detector);
      mkdirSync(BENCH_DIR, { recursive: true });
      const json = { date: new Date().toISOString(), browser: browserName, model: path.resolve(args.detector), images: args.images && path.resolve(args.images), frameProcessor: results, detector };
      writeFileSync(RESULTS_JSON, JSON.stringify(json, null, 1) + '\n');
      console.log(`\nwrote ${path.relative(process.cwd(), RESULTS_JSON) || RESULTS_JSON}`);
    }
  } finally {
    await browser.close();
    await server.close();
  }
}

main().catch((error) => {
  console.error(`bench-browser: ${error.message}`);
  process.exit(1);
});
