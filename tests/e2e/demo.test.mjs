// demo.test.mjs: end-to-end tests of the demo page (www/index.html) in headless Chromium.
//
//   node --test tests/e2e/          (or bash scripts/e2e.sh; needs pkg/ from bash scripts/build-wasm.sh)
//
// The page is served from the repo root by an in-process server and driven with playwright-core;
// Chromium's fake camera plays target/e2e/webcam.mjpeg (made by scripts/make-clip.sh when missing).
// Test images are generated here (png.mjs); no data files are committed. The page's test hook is
// window.__cascadePose (see www/main.js).

import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { existsSync, readFileSync } from 'node:fs';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';
import { launchChromium, REPO_ROOT, serveRepo } from '../../scripts/lib/harness.mjs';
import { encodePng, grayImage } from './png.mjs';

const CLIP = path.join(REPO_ROOT, 'target', 'e2e', 'webcam.mjpeg');
/** The size scripts/make-clip.sh scales the clip to. */
const CLIP_SIZE = { width: 640, height: 480 };
/** How long to wait for the page to get somewhere (first frames, an error); generous for 2-core CI. */
const WAIT_MS = 30_000;
const TEST_TIMEOUT_MS = 90_000;

let server;
let browser;

before(async () => {
  if (!existsSync(path.join(REPO_ROOT, 'pkg', 'cascade_pose.js'))) {
    throw new Error('pkg/cascade_pose.js is missing: run bash scripts/build-wasm.sh first');
  }
  if (!existsSync(CLIP)) execFileSync('bash', [path.join(REPO_ROOT, 'scripts', 'make-clip.sh'), CLIP], { stdio: ['ignore', 'ignore', 'inherit'] });
  server = await serveRepo();
  browser = await launchChromium({ fakeVideo: CLIP });
});

after(async () => {
  await browser?.close();
  await server?.close();
});

/** Opens the demo in a fresh browser context, recording console errors and uncaught page errors. */
async function openDemo(query = '') {
  const context = await browser.newContext();
  const page = await context.newPage();
  const consoleErrors = [];
  const pageErrors = [];
  page.on('console', (message) => {
    if (message.type() === 'error') consoleErrors.push(message.text());
  });
  page.on('pageerror', (error) => pageErrors.push(error.message));
  await page.goto(`${server.origin}/www/${query}`);
  return { page, consoleErrors, pageErrors, close: () => context.close() };
}

/** The `version` of Cargo.toml's [package] (what version() returns). */
function crateVersion() {
  const manifest = readFileSync(path.join(REPO_ROOT, 'Cargo.toml'), 'utf8');
  const pkg = manifest.slice(manifest.indexOf('[package]'));
  return pkg.match(/^version\s*=\s*"([^"]+)"/m)[1];
}

const hook = (page) => page.evaluate(() => window.__cascadePose);

async function waitForFrames(page, count) {
  await page.waitForFunction((n) => window.__cascadePose?.framesProcessed >= n, count, { timeout: WAIT_MS });
}

async function waitForError(page) {
  await page.waitForFunction(() => !document.querySelector('#error').hidden, null, { timeout: WAIT_MS });
  return page.textContent('#error');
}

/** The overlay canvas's alpha channel: {width, height, alpha: number[]} (row-major). */
function overlayAlpha(page) {
  return page.evaluate(() => {
    const canvas = document.querySelector('#overlay');
    const rgba = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
    const alpha = new Array(canvas.width * canvas.height);
    for (let i = 0; i < alpha.length; i++) alpha[i] = rgba[4 * i + 3];
    return { width: canvas.width, height: canvas.height, alpha };
  });
}

/**
 * The next `count` processed frames' {framesProcessed, lastDigest}. Sampled inside the page each time
 * a frame lands, so no frame is missed between polls.
 */
function sampleDigests(page, count) {
  return page.evaluate(async (n) => {
    const seen = [];
    let last = window.__cascadePose.framesProcessed;
    while (seen.length < n) {
      await new Promise((resolve) => setTimeout(resolve, 2));
      const { framesProcessed, lastDigest } = window.__cascadePose;
      if (framesProcessed !== last) {
        last = framesProcessed;
        seen.push({ framesProcessed, lastDigest });
      }
    }
    return seen;
  }, count);
}

function assertSuccessiveDigestsDiffer(samples) {
  for (const { lastDigest } of samples) {
    assert.ok(Number.isInteger(lastDigest) && lastDigest >= 0 && lastDigest < 2 ** 32, `digest ${lastDigest} is not a u32`);
  }
  // The page may grab the same camera frame twice when it processes a frame faster than the
  // camera delivers the next (seen once in a loaded CI-like run); the clip moving means most
  // successive frames differ, and never two repeats in a row.
  let repeats = 0;
  for (let i = 1; i < samples.length; i++) {
    const [a, b] = [samples[i - 1], samples[i]];
    if (b.lastDigest === a.lastDigest) {
      repeats++;
      const c = samples[i + 1];
      assert.ok(!c || c.lastDigest !== b.lastDigest, `frames ${a.framesProcessed} to ${c && c.framesProcessed} have the same digest`);
    }
  }
  assert.ok(2 * repeats < samples.length - 1, `${repeats} of ${samples.length - 1} successive frames repeat the previous digest`);
}

/** Sets a generated file on one of the page's file inputs. */
async function chooseFile(page, selector, name, mimeType, buffer) {
  await page.setInputFiles(selector, { name, mimeType, buffer });
}

/**
 * Types `value` into a params field and commits it as a user would, by leaving the field: the browser
 * then fires 'change' once, which is when the page applies parameters.
 */
async function setParam(page, selector, value) {
  const field = page.locator(selector);
  await field.fill(String(value));
  await field.blur();
}

describe('the demo with the fake webcam (?source=webcam)', () => {
  let demo;

  before(async () => {
    demo = await openDemo('?source=webcam');
    await waitForFrames(demo.page, 3);
  });

  after(async () => demo?.close());

  test('loads with no console errors and no page errors, and keeps processing frames', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page } = demo;
    const first = (await hook(page)).framesProcessed;
    await waitForFrames(page, first + 5);
    const state = await hook(page);
    assert.deepEqual(demo.consoleErrors, []);
    assert.deepEqual(demo.pageErrors, []);
    assert.deepEqual(state.errors, []);
    assert.equal(await page.isHidden('#error'), true);
    assert.equal(state.version, crateVersion(), 'version() is the crate version');
    assert.equal(await page.textContent('#version'), `v${state.version}`);
    assert.equal(state.lastGrid.width, CLIP_SIZE.width);
    assert.equal(state.lastGrid.height, CLIP_SIZE.height);
    assert.equal(state.lastGrid.cellSizePx, 8);
    assert.equal(state.lastGrid.bins, 9);
  });

  test('successive frames give different glyph digests (the clip moves)', { timeout: TEST_TIMEOUT_MS }, async () => {
    assertSuccessiveDigestsDiffer(await sampleDigests(demo.page, 8));
  });

  test('stats show numbers for every stage and the frame rate', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page } = demo;
    const { lastStageMs } = await hook(page);
    // The demo's own stages, and the wasm's total (its other stage names are the library's business).
    for (const stage of ['capture', 'upload', 'total', 'process', 'readback', 'render', 'frame']) {
      assert.ok(stage in lastStageMs, `lastStageMs has no ${stage}: ${JSON.stringify(lastStageMs)}`);
    }
    for (const [stage, ms] of Object.entries(lastStageMs)) assert.ok(Number.isFinite(ms) && ms >= 0, `lastStageMs.${stage} = ${ms}`);
    assert.ok(lastStageMs.frame >= lastStageMs.process, 'a whole frame takes at least its process() call');
    const total = await page.textContent('#stats tr[data-stage="total"] .mean');
    assert.match(total, /^\d+\.\d\d$/);
    const fps = Number(await page.textContent('#fps'));
    assert.ok(fps > 0, `fps = ${fps}`);
  });

  test('the overlay canvas has glyph pixels', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { width, height, alpha } = await overlayAlpha(demo.page);
    assert.equal(width, CLIP_SIZE.width);
    assert.equal(height, CLIP_SIZE.height);
    const drawn = alpha.filter((a) => a > 0).length;
    // A real scene has edges in many cells, but glyphs are thin lines: well above zero, well below all.
    assert.ok(drawn > 0.002 * width * height, `only ${drawn} glyph pixels`);
    assert.ok(drawn < 0.9 * width * height, `${drawn} glyph pixels: the overlay is flooded`);
  });
});

describe('the video file source', () => {
  test('a chosen video file plays and each of its frames is processed', { timeout: TEST_TIMEOUT_MS }, async () => {
    // A small WebM made from the webcam clip (ffmpeg reads raw MJPEG at 25 fps).
    const video = path.join(REPO_ROOT, 'target', 'e2e', 'clip-320x240.webm');
    if (!existsSync(video)) {
      execFileSync('ffmpeg', ['-hide_banner', '-loglevel', 'error', '-y', '-i', CLIP, '-t', '2', '-vf', 'scale=320:240',
        '-c:v', 'libvpx', '-deadline', 'realtime', '-b:v', '500k', '-an', video]);
    }
    const { page, consoleErrors, pageErrors, close } = await openDemo();
    try {
      await chooseFile(page, '#source-video', 'clip.webm', 'video/webm', readFileSync(video));
      await waitForFrames(page, 2);
      assertSuccessiveDigestsDiffer(await sampleDigests(page, 5));
      const state = await hook(page);
      assert.equal(state.lastGrid.width, 320);
      assert.equal(state.lastGrid.height, 240);
      assert.equal(await page.textContent('#source-label'), 'clip.webm');
      assert.deepEqual(state.errors, []);
      assert.deepEqual(consoleErrors, []);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });
});

describe('the image file source', () => {
  // 160x120: dark left half, light right half. One vertical edge at x = 80, so the only gradients are
  // horizontal and the glyphs (drawn along the EDGE direction) must be vertical segments near x = 80.
  const WIDTH = 160;
  const HEIGHT = 120;
  const EDGE_X = 80;
  const edgePng = encodePng(WIDTH, HEIGHT, grayImage(WIDTH, HEIGHT, (x) => (x < EDGE_X ? 30 : 220)));

  test('a vertical edge is drawn as vertical glyphs along the edge and nothing elsewhere', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo();
    try {
      await chooseFile(page, '#source-image', 'edge.png', 'image/png', edgePng);
      await waitForFrames(page, 1);
      const state = await hook(page);
      assert.deepEqual(state.errors, []);
      assert.equal(state.lastGrid.width, WIDTH);
      assert.equal(state.lastGrid.height, HEIGHT);
      const cell = state.lastGrid.cellSizePx;

      const { width, height, alpha } = await overlayAlpha(page);
      assert.equal(width, WIDTH);
      assert.equal(height, HEIGHT);
      const rowsWithGlyphs = new Set();
      const columnsWithGlyphs = new Set();
      for (let y = 0; y < height; y++) {
        for (let x = 0; x < width; x++) {
          if (alpha[y * width + x] === 0) continue;
          // The cells either side of the edge, and their neighbours (for soft spatial binning).
          assert.ok(Math.abs(x + 0.5 - EDGE_X) <= 2 * cell, `glyph pixel at (${x}, ${y}), far from the edge at x = ${EDGE_X}`);
          rowsWithGlyphs.add(y);
          columnsWithGlyphs.add(x);
        }
      }
      // Vertical segments of full cell length stack into lines covering every row; horizontal ones
      // (the gradient direction, the classic mistake) would cover only a row or two per cell.
      assert.ok(rowsWithGlyphs.size >= 0.9 * height, `glyphs cover ${rowsWithGlyphs.size} of ${height} rows`);
      assert.ok(columnsWithGlyphs.size <= 2 * cell, `glyphs spread over ${columnsWithGlyphs.size} columns`);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('the same image gives the same digest every time', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, close } = await openDemo();
    try {
      await chooseFile(page, '#source-image', 'edge.png', 'image/png', edgePng);
      await waitForFrames(page, 1);
      const first = (await hook(page)).lastDigest;
      await chooseFile(page, '#source-image', 'edge-again.png', 'image/png', edgePng);
      await waitForFrames(page, 2);
      assert.equal((await hook(page)).lastDigest, first);
    } finally {
      await close();
    }
  });

  test('changing the parameters re-creates the processor and processes the image again', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, close } = await openDemo();
    try {
      await chooseFile(page, '#source-image', 'edge.png', 'image/png', edgePng);
      await waitForFrames(page, 1);
      const before = await hook(page);
      assert.equal(before.lastGrid.bins, 9);
      await setParam(page, '#bins', 6);
      await page.waitForFunction(() => window.__cascadePose.lastGrid.bins === 6, null, { timeout: WAIT_MS });
      await setParam(page, '#cell-size', 16);
      await page.waitForFunction(() => window.__cascadePose.lastGrid.cellSizePx === 16, null, { timeout: WAIT_MS });
      await page.check('#signed');
      await page.waitForFunction(() => window.__cascadePose.lastGrid.signed === true, null, { timeout: WAIT_MS });
      const after = await hook(page);
      assert.equal(after.framesProcessed, before.framesProcessed + 3, 'one new frame per change');
      assert.equal(after.lastGrid.gridWidth, Math.floor(WIDTH / 16));
      assert.deepEqual(after.errors, []);
      assert.match(await page.textContent('#running'), /16 px cells, 6 bins, signed/);
    } finally {
      await close();
    }
  });
});

describe('bad input surfaces as a readable error, not a crash', () => {
  test('an invalid cell size typed into the params form shows the wasm message; fixing it recovers', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo('?source=webcam');
    try {
      await waitForFrames(page, 2);
      await setParam(page, '#cell-size', 3);
      const message = await waitForError(page);
      assert.match(message, /option `cellSizePx` = 3 is invalid/);
      assert.match(message, /still running the previous parameters/);
      // Not a crash: the previous processor keeps going.
      const { framesProcessed } = await hook(page);
      await waitForFrames(page, framesProcessed + 3);
      assert.equal((await hook(page)).lastGrid.cellSizePx, 8);
      // A valid value clears the error and takes effect.
      await setParam(page, '#cell-size', 16);
      await page.waitForFunction(() => window.__cascadePose.lastGrid.cellSizePx === 16, null, { timeout: WAIT_MS });
      assert.equal(await page.isHidden('#error'), true);
      assert.deepEqual((await hook(page)).errors.length, 1);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('an invalid cell size in the URL shows the wasm message at start-up', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo('?source=webcam&cellSize=3');
    try {
      const message = await waitForError(page);
      assert.match(message, /option `cellSizePx` = 3 is invalid/);
      const state = await hook(page);
      assert.equal(state.framesProcessed, 0);
      assert.equal(state.errors.length, 1);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('an image wider than the wasm accepts shows its frame size message; a good image recovers', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo();
    try {
      // 8193 px: one more than MAX_FRAME_SIDE_PX (src/image.rs). The browser decodes it; the wasm refuses it.
      const wide = encodePng(8193, 1, grayImage(8193, 1, (x) => x % 256));
      await chooseFile(page, '#source-image', 'wide.png', 'image/png', wide);
      const message = await waitForError(page);
      assert.match(message, /frame size 8193x1 px is not usable/);
      assert.equal((await hook(page)).framesProcessed, 0);
      const small = encodePng(64, 48, grayImage(64, 48, (x, y) => ((x >> 3) + (y >> 3)) % 2 ? 200 : 40));
      await chooseFile(page, '#source-image', 'checkers.png', 'image/png', small);
      await waitForFrames(page, 1);
      assert.equal(await page.isHidden('#error'), true);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('a file that is not an image shows a decode error', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo();
    try {
      await chooseFile(page, '#source-image', 'not-an-image.png', 'image/png', Buffer.from('this is not a PNG'));
      const message = await waitForError(page);
      assert.match(message, /could not decode the image file not-an-image\.png/);
      assert.equal((await hook(page)).framesProcessed, 0);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });
});
