// demo.test.mjs: end-to-end tests of the demo page (www/index.html) in headless Chromium.
//
//   node --test tests/e2e/          (or bash scripts/e2e.sh; needs pkg/ from bash scripts/build-wasm.sh)
//
// The page is served from the repo root by an in-process server and driven with playwright-core;
// Chromium's fake camera plays target/e2e/webcam.mjpeg (made by scripts/make-clip.sh when missing:
// the vtest clip of people walking when ../shared is present). The people the detector must find
// come from the committed golden frame, tests/golden/people.pgm (two rendered walkers, their boxes
// in people.truth.json), turned into a PNG here; other test images are generated (png.mjs). The
// page's test hook is window.__cascadePose (see www/main.js).

import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';
import { launchChromium, REPO_ROOT, serveRepo } from '../../scripts/lib/harness.mjs';
import { cropRgba, encodePng, grayImage, pgmToRgba } from './png.mjs';

const CLIP = path.join(REPO_ROOT, 'target', 'e2e', 'webcam.mjpeg');
/** The size scripts/make-clip.sh scales the clip to. */
const CLIP_SIZE = { width: 640, height: 480 };
/**
 * Whether the fake webcam clip has people in it: make-clip.sh records what it made the clip from
 * (vtest, our rendered walkers, or as a last resort ffmpeg's testsrc2, which has nobody).
 */
function clipHasPeople() {
  const source = `${CLIP}.source`;
  if (existsSync(source)) return readFileSync(source, 'utf8').trim() !== 'testsrc2';
  return existsSync(path.join(path.dirname(REPO_ROOT), 'shared', 'data', 'video', 'vtest.webm'));
}
const MODEL = path.join(REPO_ROOT, 'models', 'cascades-v3.bin');
/** How long to wait for the page to get somewhere (first frames, an error); generous for 2-core CI. */
const WAIT_MS = 30_000;
const TEST_TIMEOUT_MS = 90_000;

const golden = pgmToRgba(readFileSync(path.join(REPO_ROOT, 'tests', 'golden', 'people.pgm')));
const GOLDEN_PNG = encodePng(golden.width, golden.height, golden.rgba);
const TRUTH = JSON.parse(readFileSync(path.join(REPO_ROOT, 'tests', 'golden', 'people.truth.json'), 'utf8')).images[0].people;

let server;
let browser;

before(async () => {
  if (!existsSync(path.join(REPO_ROOT, 'pkg', 'cascade_pose.js'))) {
    throw new Error('pkg/cascade_pose.js is missing: run bash scripts/build-wasm.sh first');
  }
  if (!existsSync(path.join(REPO_ROOT, 'pkg', 'models', 'cascades-v3.bin'))) {
    throw new Error('pkg/models/cascades-v3.bin is missing: run bash scripts/build-wasm.sh first');
  }
  if (!existsSync(CLIP)) execFileSync('bash', [path.join(REPO_ROOT, 'scripts', 'make-clip.sh'), CLIP], { stdio: ['ignore', 'ignore', 'inherit'] });
  execFileSync('bash', [path.join(REPO_ROOT, 'scripts', 'make-sample.sh')], { stdio: ['ignore', 'ignore', 'inherit'] });
  server = await serveRepo();
  // --expose-gc and precise memory figures for the memory test only; they change nothing else.
  browser = await launchChromium({ fakeVideo: CLIP, args: ['--js-flags=--expose-gc', '--enable-precise-memory-info'] });
});

after(async () => {
  await browser?.close();
  await server?.close();
});

/** Opens the demo in a fresh browser context (or `context`), recording console and page errors. */
async function openDemo(query = '', context = null) {
  const ownContext = context === null;
  const ctx = context ?? (await browser.newContext({ viewport: { width: 1200, height: 900 } }));
  const page = await ctx.newPage();
  const consoleErrors = [];
  const pageErrors = [];
  page.on('console', (message) => {
    if (message.type() === 'error') consoleErrors.push(message.text());
  });
  page.on('pageerror', (error) => pageErrors.push(error.message));
  await page.goto(`${server.origin}/www/${query}`);
  return { page, consoleErrors, pageErrors, close: () => (ownContext ? ctx.close() : page.close()) };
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

/**
 * The last poses and the overlay canvas's alpha channel, read in one task of the page so that both
 * belong to the same frame: {poses, width, height, alpha: number[]} (row-major).
 */
function overlayWithPoses(page) {
  return page.evaluate(() => {
    const canvas = document.querySelector('#overlay');
    const rgba = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
    const alpha = new Array(canvas.width * canvas.height);
    for (let i = 0; i < alpha.length; i++) alpha[i] = rgba[4 * i + 3];
    return { poses: window.__cascadePose.lastPoses, width: canvas.width, height: canvas.height, alpha };
  });
}

/** Drawn (non-transparent) overlay pixels in the rectangle [x1, x2) x [y1, y2), clamped to the canvas. */
function drawnIn({ width, height, alpha }, x1, y1, x2, y2) {
  let n = 0;
  for (let y = Math.max(0, Math.floor(y1)); y < Math.min(height, Math.ceil(y2)); y++) {
    for (let x = Math.max(0, Math.floor(x1)); x < Math.min(width, Math.ceil(x2)); x++) if (alpha[y * width + x] > 0) n++;
  }
  return n;
}

/** The drawing of every pose: pixels on each box's top edge, and none far from all boxes. */
function assertPosesDrawn(overlay) {
  assert.ok(overlay.poses.length > 0, 'no poses');
  for (const { box } of overlay.poses) {
    const [x1, y1, x2] = box;
    const edge = drawnIn(overlay, x1 + 2, y1 - 1, x2 - 2, y1 + 2);
    assert.ok(edge >= 0.5 * (x2 - x1), `the box ${box.map(Math.round)} has ${edge} drawn pixels on its top edge`);
  }
  // Outside every box grown by a margin (the viewpoint ellipse below, the score label above and to
  // the right, LABEL_PX wide at most), nothing is drawn.
  const [margin, LABEL_PX] = [40, 180];
  const far = overlay.alpha.filter((a, i) => {
    const [x, y] = [i % overlay.width, Math.floor(i / overlay.width)];
    return a > 0 && overlay.poses.every(({ box: [x1, y1, x2, y2] }) => x < x1 - margin || x > Math.max(x2, x1 + LABEL_PX) + margin || y < y1 - margin || y > y2 + margin);
  }).length;
  assert.equal(far, 0, `${far} overlay pixels drawn far from every person`);
}

function iou(a, b) {
  const w = Math.max(0, Math.min(a[2], b[2]) - Math.max(a[0], b[0]));
  const h = Math.max(0, Math.min(a[3], b[3]) - Math.max(a[1], b[1]));
  const inter = w * h;
  return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter);
}

/** Sets a generated file on one of the page's file inputs. */
async function chooseFile(page, selector, name, mimeType, buffer) {
  await page.setInputFiles(selector, { name, mimeType, buffer });
}

/** Opens the demo on the golden frame (through the image file input) and waits for its first result. */
async function openGolden(query = '') {
  const demo = await openDemo(query);
  await chooseFile(demo.page, '#source-image', 'people.png', 'image/png', GOLDEN_PNG);
  await waitForFrames(demo.page, 1);
  return demo;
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

/** Clicks frame pixel (x, y) of the overlay (the canvas is scaled by CSS). */
async function clickFrame(page, x, y, action = 'click') {
  const box = await page.locator('#overlay').boundingBox();
  const { width, height } = await page.evaluate(() => window.__cascadePose.lastFrameSize);
  const [px, py] = [box.x + (x * box.width) / width, box.y + (y * box.height) / height];
  if (action === 'click') await page.mouse.click(px, py);
  else await page.mouse.move(px, py);
}

/** Distinct colours and non-background pixels of a canvas. */
function canvasColours(page, selector) {
  return page.evaluate((sel) => {
    const c = document.querySelector(sel);
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const colours = new Set();
    let painted = 0;
    for (let i = 0; i < d.length; i += 4) {
      colours.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
      if (d[i] !== 0x22 || d[i + 1] !== 0x22 || d[i + 2] !== 0x22) painted++;
    }
    return { colours: colours.size, painted };
  }, selector);
}

describe('the demo with the fake webcam (?source=webcam)', () => {
  let demo;

  before(async () => {
    demo = await openDemo('?source=webcam');
    await waitForFrames(demo.page, 3);
  });

  after(async () => demo?.close());

  test('loads with no console or page errors, loads the model and keeps processing frames', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page } = demo;
    const first = (await hook(page)).framesProcessed;
    await waitForFrames(page, first + 3);
    const state = await hook(page);
    assert.deepEqual(demo.consoleErrors, []);
    assert.deepEqual(demo.pageErrors, []);
    assert.deepEqual(state.errors, []);
    assert.equal(await page.isHidden('#error'), true);
    assert.equal(state.version, crateVersion(), 'version() is the crate version');
    assert.equal(await page.textContent('#version'), `v${state.version}`);
    assert.match(state.model.url, /\/pkg\/models\/cascades-v3\.bin$/);
    assert.equal(state.model.bytes, readFileSync(MODEL).length);
    assert.equal(state.classes, 64);
    assert.match(await page.textContent('#model-status'), /cascades-v3\.bin/);
    assert.deepEqual(state.lastFrameSize, CLIP_SIZE);
    assert.ok(state.wasmMemoryBytes > 0);
  });

  test('people in the clip are found and drawn on the overlay', { timeout: TEST_TIMEOUT_MS }, async (t) => {
    if (!clipHasPeople()) {
      t.skip(`the fake webcam clip has nobody in it (see ${CLIP}.source)`);
      return;
    }
    const { page } = demo;
    await page.waitForFunction(() => window.__cascadePose.lastPoses.length > 0, null, { timeout: WAIT_MS });
    const overlay = await overlayWithPoses(page);
    assert.equal(overlay.width, CLIP_SIZE.width);
    assertPosesDrawn(overlay);
  });

  test('stats show numbers for every stage and the frame rate, and they update', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page } = demo;
    const before = await hook(page);
    for (const stage of ['capture', 'upload', 'gray', 'pyramid', 'histograms', 'cascades', 'peaks', 'detect', 'render', 'frame']) {
      assert.ok(stage in before.lastStageMs, `lastStageMs has no ${stage}: ${JSON.stringify(before.lastStageMs)}`);
      assert.match(await page.textContent(`#stats tr[data-stage="${stage}"] .mean`), /^\d+\.\d\d$/);
    }
    for (const [stage, ms] of Object.entries(before.lastStageMs)) assert.ok(Number.isFinite(ms) && ms >= 0, `lastStageMs.${stage} = ${ms}`);
    assert.ok(before.lastStageMs.frame >= before.lastStageMs.detect, 'a whole frame takes at least its detect() call');
    assert.ok(Number(await page.textContent('#fps')) > 0);
    await waitForFrames(page, before.framesProcessed + 2);
    const later = await hook(page);
    assert.notDeepEqual(later.lastStageMs, before.lastStageMs, 'the stage times did not change');
  });
});

describe('the golden frame through the image file input (two rendered walkers)', () => {
  test('both walkers are found where they are and drawn, and nothing is drawn elsewhere', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, consoleErrors, close } = await openGolden();
    try {
      const overlay = await overlayWithPoses(page);
      assert.deepEqual([overlay.width, overlay.height], [golden.width, golden.height]);
      assert.equal(overlay.poses.length, 2, JSON.stringify(overlay.poses));
      for (const person of TRUTH) {
        const best = Math.max(...overlay.poses.map((p) => iou(p.box, person.box)));
        assert.ok(best >= 0.5, `the walker at ${person.box} is not found: ${JSON.stringify(overlay.poses)}`);
      }
      assertPosesDrawn(overlay);
      assert.equal(await page.textContent('#people'), '2');
      assert.equal(await page.textContent('#source-label'), 'people.png');
      assert.deepEqual((await hook(page)).errors, []);
      assert.deepEqual(pageErrors, []);
      assert.deepEqual(consoleErrors, []);
    } finally {
      await close();
    }
  });

  test('clicking a person fills the class heat map and the 3D view; hovering a joint names it', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, close } = await openGolden();
    try {
      const empty = await canvasColours(page, '#classes');
      assert.equal(empty.painted, 0, 'the heat map is empty before a selection');
      const [pose] = (await hook(page)).lastPoses;
      const [x1, y1, x2, y2] = pose.box;
      await clickFrame(page, (x1 + x2) / 2, (y1 + y2) / 2);
      await page.waitForFunction(() => window.__cascadePose.selected !== null, null, { timeout: WAIT_MS });
      const { selected } = await hook(page);
      assert.equal(selected.index, 0);
      assert.equal(selected.class, pose.class);
      assert.ok(Math.abs(selected.scoresSum - 1) < 1e-4, `class scores sum to ${selected.scoresSum}`);
      const map = await canvasColours(page, '#classes');
      assert.ok(map.painted > 0.5 * 330 * 200, `only ${map.painted} heat map pixels painted`);
      assert.ok(map.colours >= 8, `the heat map has ${map.colours} colours`);
      assert.match(await page.textContent('#classes-caption'), /8 views .* 8 phases .* class \d+ has \d+ % of the votes/);
      const view = await canvasColours(page, '#pose3d');
      assert.ok(view.painted > 200, `the 3D view has ${view.painted} painted pixels`);
      // Dragging turns the 3D view.
      const before = await page.evaluate(() => document.querySelector('#pose3d').toDataURL());
      const c = await page.locator('#pose3d').boundingBox();
      await page.mouse.move(c.x + c.width / 2, c.y + c.height / 2);
      await page.mouse.down();
      await page.mouse.move(c.x + c.width / 2 + 80, c.y + c.height / 2, { steps: 4 });
      await page.mouse.up();
      assert.notEqual(await page.evaluate(() => document.querySelector('#pose3d').toDataURL()), before);
      // Hovering a joint names it.
      const [headX, headY] = [pose.keypoints[0].x, pose.keypoints[0].y];
      await clickFrame(page, headX, headY, 'move');
      await page.waitForFunction(() => window.__cascadePose.hovered !== null, null, { timeout: WAIT_MS });
      assert.equal((await hook(page)).hovered, 'head');
      // Clicking where nobody is clears the selection.
      await clickFrame(page, 5, 5);
      await page.waitForFunction(() => window.__cascadePose.selected === null, null, { timeout: WAIT_MS });
      assert.equal((await canvasColours(page, '#classes')).painted, 0);
    } finally {
      await close();
    }
  });

  test('the saliency overlay is off by default and shows when toggled', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, close } = await openGolden();
    try {
      const count = async () => (await overlayWithPoses(page)).alpha.filter((a) => a > 0).length;
      const plain = await count();
      await page.check('#show-saliency');
      const withMap = await count();
      // At least two 8x8 cells: the walkers' windows.
      assert.ok(withMap >= plain + 2 * 64, `the saliency map added ${withMap - plain} pixels`);
      const { lastSaliency } = await hook(page);
      assert.deepEqual([lastSaliency.width, lastSaliency.height, lastSaliency.cellPx], [40, 30, 8]);
      assert.ok(lastSaliency.max >= 0.2 && lastSaliency.max <= 1);
      await page.uncheck('#show-saliency');
      assert.equal(await count(), plain);
    } finally {
      await close();
    }
  });

  test('changing the parameters re-creates the detector and detects the image again', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, close } = await openGolden();
    try {
      const before = await hook(page);
      assert.equal(before.lastPoses.length, 2);
      // The weaker walker scores below 0.6 (tests/golden): a higher threshold drops them.
      const weaker = Math.min(...before.lastPoses.map((p) => p.score));
      assert.ok(weaker < 0.6, `the weaker walker scores ${weaker}`);
      await setParam(page, '#min-score', 0.6);
      await page.waitForFunction(() => window.__cascadePose.running?.minScore === 0.6 && window.__cascadePose.lastPoses.length < 2, null, { timeout: WAIT_MS });
      assert.ok((await hook(page)).lastPoses.every((p) => p.score >= 0.6));
      // The stride is the saliency map's cell.
      await setParam(page, '#stride', 16);
      await page.waitForFunction(() => window.__cascadePose.lastSaliency?.cellPx === 16, null, { timeout: WAIT_MS });
      await setParam(page, '#min-score', 0.2);
      await setParam(page, '#stride', 8);
      await setParam(page, '#cascades', 50);
      await setParam(page, '#filter-cascades', 5);
      await setParam(page, '#min-height', 100);
      await page.waitForFunction(() => window.__cascadePose.running?.minHeightPx === 100, null, { timeout: WAIT_MS });
      const after = await hook(page);
      assert.deepEqual(after.running, { minHeightPx: 100, stridePx: 8, cascades: 50, filterCascades: 5, minScore: 0.2, seed: 1 });
      // A new frame per change, unless changes come faster than frames (the last one wins).
      assert.ok(after.framesProcessed >= before.framesProcessed + 3, `${after.framesProcessed - before.framesProcessed} new frames`);
      assert.match(await page.textContent('#running'), /minHeightPx 100, stridePx 8, cascades 50, filterCascades 5/);
      assert.deepEqual(after.errors, []);
    } finally {
      await close();
    }
  });

  test('memory stays flat over 2,000 frames', { timeout: 240_000 }, async () => {
    // A 184x176 crop around the right walker: one pyramid level, 36 windows, a few ms a frame.
    const crop = cropRgba(golden, 136, 64, 184, 176);
    const { page, close } = await openDemo('?repeat=1');
    try {
      await chooseFile(page, '#source-image', 'walker.png', 'image/png', encodePng(crop.width, crop.height, crop.rgba));
      const measure = async (frames) => {
        await page.waitForFunction((n) => window.__cascadePose.framesProcessed >= n, frames, { timeout: 200_000, polling: 250 });
        return page.evaluate(() => {
          window.gc?.();
          return { frames: window.__cascadePose.framesProcessed, wasm: window.__cascadePose.wasmMemoryBytes, heap: performance.memory?.usedJSHeapSize, people: window.__cascadePose.lastPoses.length };
        });
      };
      const warm = await measure(100);
      const end = await measure(warm.frames + 2000);
      assert.equal(end.wasm, warm.wasm, `wasm memory grew from ${warm.wasm} to ${end.wasm} bytes`);
      if (warm.heap !== undefined) {
        assert.ok(end.heap - warm.heap < 4 * 2 ** 20, `the page's JS heap grew by ${((end.heap - warm.heap) / 2 ** 20).toFixed(1)} MB`);
      }
      assert.equal(end.people, warm.people, 'the same image gives the same people');
      assert.deepEqual((await hook(page)).errors, []);
    } finally {
      await close();
    }
  });
});

describe('the other sources', () => {
  test('a chosen video file plays and its frames are processed', { timeout: TEST_TIMEOUT_MS }, async () => {
    // A small WebM made from the webcam clip (ffmpeg reads raw MJPEG at 25 fps).
    const video = path.join(REPO_ROOT, 'target', 'e2e', 'clip-320x240.webm');
    if (!existsSync(video)) {
      execFileSync('ffmpeg', ['-hide_banner', '-loglevel', 'error', '-y', '-i', CLIP, '-t', '2', '-vf', 'scale=320:240',
        '-c:v', 'libvpx', '-deadline', 'realtime', '-b:v', '500k', '-an', video]);
    }
    const { page, consoleErrors, pageErrors, close } = await openDemo();
    try {
      await chooseFile(page, '#source-video', 'clip.webm', 'video/webm', readFileSync(video));
      await waitForFrames(page, 3);
      const digests = new Set();
      for (let i = 0; i < 3; i++) {
        const { framesProcessed } = await hook(page);
        await waitForFrames(page, framesProcessed + 1);
        digests.add((await hook(page)).lastDigest);
      }
      const state = await hook(page);
      assert.deepEqual(state.lastFrameSize, { width: 320, height: 240 });
      assert.ok(digests.size >= 2, 'the saliency maps of successive frames are all the same: is the video playing?');
      assert.equal(await page.textContent('#source-label'), 'clip.webm');
      assert.deepEqual(state.errors, []);
      assert.deepEqual(consoleErrors, []);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('the sample clip button plays the bundled clip', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo();
    try {
      await page.click('#source-sample');
      await waitForFrames(page, 2);
      assert.equal(await page.textContent('#source-label'), 'sample clip');
      const { lastFrameSize, errors } = await hook(page);
      // vtest.webm is 768x576; the rendered walkers and testsrc2 (without ../shared) are 640x480.
      assert.ok([768, 640].includes(lastFrameSize.width), `the sample clip is ${lastFrameSize.width}x${lastFrameSize.height}`);
      assert.deepEqual(errors, []);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('the model is cached: a second visit loads it from the Cache API', { timeout: TEST_TIMEOUT_MS }, async () => {
    const context = await browser.newContext();
    try {
      const first = await openDemo('', context);
      await first.page.waitForFunction(() => window.__cascadePose.classes > 0, null, { timeout: WAIT_MS });
      assert.equal((await hook(first.page)).model.fromCache, false);
      await first.close();
      const second = await openDemo('', context);
      await second.page.waitForFunction(() => window.__cascadePose.classes > 0, null, { timeout: WAIT_MS });
      assert.equal((await hook(second.page)).model.fromCache, true);
      assert.match(await second.page.textContent('#model-status'), /cached/);
    } finally {
      await context.close();
    }
  });
});

describe('offline use', () => {
  test('once loaded, the page works with the server gone (service worker and model cache)', { timeout: TEST_TIMEOUT_MS }, async () => {
    // Its own server, so that stopping it leaves the other tests' alone.
    const own = await serveRepo();
    const context = await browser.newContext();
    try {
      const page = await context.newPage();
      const pageErrors = [];
      page.on('pageerror', (error) => pageErrors.push(error.message));
      await page.goto(`${own.origin}/www/`);
      await page.waitForFunction(() => window.__cascadePose.classes > 0, null, { timeout: WAIT_MS });
      await page.evaluate(() => navigator.serviceWorker.ready.then(() => undefined));
      await own.close();
      await page.reload();
      await page.waitForFunction(() => window.__cascadePose?.classes > 0 || window.__cascadePose?.errors.length > 0, null, { timeout: WAIT_MS });
      const state = await hook(page);
      assert.deepEqual(state.errors, []);
      assert.equal(state.model.fromCache, true);
      await chooseFile(page, '#source-image', 'people.png', 'image/png', GOLDEN_PNG);
      await waitForFrames(page, 1);
      assert.equal((await hook(page)).lastPoses.length, 2);
      assert.deepEqual(pageErrors, []);
    } finally {
      await context.close();
      await own.close().catch(() => {});
    }
  });
});

describe('bad input surfaces as a readable error, not a crash', () => {
  test('a corrupt model file shows what is wrong with it', { timeout: TEST_TIMEOUT_MS }, async () => {
    const dir = path.join(REPO_ROOT, 'target', 'e2e');
    mkdirSync(dir, { recursive: true });
    const bytes = readFileSync(MODEL);
    bytes[1000] ^= 0xff;
    writeFileSync(path.join(dir, 'corrupt-cascades.bin'), bytes);
    const { page, pageErrors, close } = await openDemo('?model=../target/e2e/corrupt-cascades.bin&source=webcam');
    try {
      const message = await waitForError(page);
      assert.match(message, /the model .*corrupt-cascades\.bin could not be loaded: model checksum mismatch: .*\(the file is corrupt\)/);
      assert.match(await page.textContent('#model-status'), /could not be loaded/);
      const state = await hook(page);
      assert.equal(state.framesProcessed, 0);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('a missing model file says so', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo('?model=../models/no-such-model.bin');
    try {
      assert.match(await waitForError(page), /could not fetch the model .*no-such-model\.bin: HTTP 404/);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('an invalid parameter shows the wasm message and keeps the previous detector; fixing it recovers', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openGolden();
    try {
      await setParam(page, '#filter-cascades', 200);
      const message = await waitForError(page);
      assert.match(message, /option `filter_cascades` = 200 is invalid: at most `cascades`/);
      assert.match(message, /still running the previous parameters/);
      assert.equal((await hook(page)).running.filterCascades, 3);
      await setParam(page, '#filter-cascades', 10);
      await page.waitForFunction(() => window.__cascadePose.running.filterCascades === 10, null, { timeout: WAIT_MS });
      assert.equal(await page.isHidden('#error'), true);
      assert.equal((await hook(page)).errors.length, 1);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('an invalid parameter in the URL shows the wasm message at start-up', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openDemo('?source=webcam&minHeightPx=500');
    try {
      assert.match(await waitForError(page), /option `min_height_px` = 500 is invalid: 32 to 192 px/);
      const state = await hook(page);
      assert.equal(state.framesProcessed, 0);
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
      await page.waitForFunction(() => window.__cascadePose.classes > 0, null, { timeout: WAIT_MS });
      await chooseFile(page, '#source-image', 'wide.png', 'image/png', wide);
      assert.match(await waitForError(page), /frame size 8193x1 px is not usable/);
      assert.equal((await hook(page)).framesProcessed, 0);
      await chooseFile(page, '#source-image', 'people.png', 'image/png', GOLDEN_PNG);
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
      assert.match(await waitForError(page), /could not decode the image file not-an-image\.png/);
      assert.equal((await hook(page)).framesProcessed, 0);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });
});

/** Waits until the page runs `mode` and has tracked at least `frames` frames since its last reset. */
async function waitForTrackedFrames(page, frames, mode = 'track') {
  await page.waitForFunction(([m, n]) => window.__cascadePose?.mode === m && window.__cascadePose.trackLog.length >= n, [mode, frames], { timeout: 120_000 });
}

/** Per id, the frames of `trackLog` it is reported in: {id: count}. */
function framesPerId(trackLog) {
  const counts = {};
  for (const ids of trackLog) for (const id of ids) counts[id] = (counts[id] ?? 0) + 1;
  return counts;
}

/** Pixels of a canvas in saturated colours (the tracks' hues; the panels' greys and the heat map's blue do not count). */
function saturatedPixels(page, selector) {
  return page.evaluate((sel) => {
    const c = document.querySelector(sel);
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (Math.max(d[i], d[i + 1], d[i + 2]) - Math.min(d[i], d[i + 1], d[i + 2]) > 60) n++;
    return n;
  }, selector);
}

describe('track mode (PoseTracker)', () => {
  /** Tracked frames each test looks at; about 2-6 s of processing on this machine. */
  const FRAMES = 30;
  /**
   * Detector options for the clips: the clip's people at 640x480 are 80-110 px tall, and a single
   * filter cascade of 30 (README: the fast setting) processes more frames a second, so people move
   * less between them and tracks match more often.
   */
  const FAST = 'minHeightPx=80&cascades=30&filterCascades=1';

  test('the golden frame, processed over and over, keeps both walkers as tracks 1 and 2 in every frame', { timeout: 180_000 }, async () => {
    const { page, pageErrors, close } = await openDemo('?mode=track&repeat=1');
    try {
      await page.waitForFunction(() => window.__cascadePose.mode === 'track', null, { timeout: WAIT_MS });
      await chooseFile(page, '#source-image', 'people.png', 'image/png', GOLDEN_PNG);
      await waitForTrackedFrames(page, FRAMES);
      const state = await hook(page);
      for (const [k, ids] of state.trackLog.entries()) assert.deepEqual([...ids].sort(), [1, 2], `frame ${k}: ${JSON.stringify(state.trackLog)}`);
      for (const person of TRUTH) {
        const best = Math.max(...state.lastPoses.map((p) => iou(p.box, person.box)));
        assert.ok(best >= 0.5, `the walker at ${person.box} is not tracked: ${JSON.stringify(state.lastPoses.map((p) => p.box))}`);
      }
      assert.ok(state.lastPoses.every((p) => p.age >= FRAMES), JSON.stringify(state.lastPoses.map((p) => p.age)));
      assert.match(await page.textContent('#torus-caption'), /^2 tracks; click a person to follow one$/);
      assert.deepEqual(state.errors, []);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('the fake webcam: ids last over frames, trajectories and torus paths are drawn, a click follows a track', { timeout: 180_000 }, async (t) => {
    if (!clipHasPeople()) {
      t.skip(`the fake webcam clip has nobody in it (see ${CLIP}.source)`);
      return;
    }
    const { page, pageErrors, consoleErrors, close } = await openDemo(`?source=webcam&mode=track&${FAST}`);
    try {
      await waitForTrackedFrames(page, FRAMES);
      assert.equal(await page.isChecked('input[name="mode"][value="track"]'), true);
      assert.equal(await page.isHidden('#classes-section'), true);
      assert.equal(await page.isVisible('#torus-section'), true);
      const { trackLog } = await hook(page);
      // Ids last: some person keeps one id over a fifth of the frames, and there are far fewer ids
      // than sightings. (Detections on this clip come and go, so tracks are born and end often: in
      // five runs here, 30 frames had 12-17 ids for 62-65 sightings, the longest lasting 10-16 frames.)
      const counts = framesPerId(trackLog);
      const sightings = Object.values(counts).reduce((a, b) => a + b, 0);
      const longest = Math.max(...Object.values(counts));
      assert.ok(longest >= FRAMES / 5, `no id lasts a fifth of ${trackLog.length} frames: ${JSON.stringify(trackLog)}`);
      // At least 2 sightings per id on average (an id per sighting would be 1). On vtest five runs
      // gave 3.6-5.4; on the rendered walkers clip (CI without ../shared) one gave 2.4: which frames
      // the page grabs depends on the machine's load, and with them the detections.
      assert.ok(Object.keys(counts).length <= sightings / 2, `${Object.keys(counts).length} ids for ${sightings} sightings: ${JSON.stringify(trackLog)}`);
      // Trajectories: the older segments of every remembered track (away from the people drawn now) are on the overlay.
      const drawn = await page.evaluate(() => {
        const canvas = document.querySelector('#overlay');
        const rgba = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
        const { trajectories, lastPoses } = window.__cascadePose;
        const near = (x, y) => {
          for (let dy = -2; dy <= 2; dy++) for (let dx = -2; dx <= 2; dx++) if (rgba[4 * (Math.round(y + dy) * canvas.width + Math.round(x + dx)) + 3] > 0) return true;
          return false;
        };
        const midpoints = Object.values(trajectories).flatMap((points) => points.slice(1).map((p, i) => [(p[0] + points[i][0]) / 2, (p[1] + points[i][1]) / 2]));
        const inside = (x, y) => x >= 0 && y >= 0 && x < canvas.width && y < canvas.height;
        const checked = midpoints.filter(([x, y]) => inside(x, y));
        return { checked: checked.length, drawn: checked.filter(([x, y]) => near(x, y)).length, tracks: lastPoses.length };
      });
      assert.ok(drawn.checked >= 5, `only ${drawn.checked} trajectory segments remembered`);
      assert.ok(drawn.drawn >= 0.9 * drawn.checked, `${drawn.drawn} of ${drawn.checked} trajectory segments drawn`);
      // The torus panel has a path per remembered track, in the tracks' colours.
      const state = await hook(page);
      assert.equal(state.torus.tracks, Object.keys(state.trajectories).length);
      assert.ok(state.torus.samples >= 5, JSON.stringify(state.torus));
      assert.ok((await saturatedPixels(page, '#torus')) > 100, 'the torus panel shows no paths');
      // A click on a person selects their track: the 3D view shows its pose, the torus panel names it.
      // The people move between reading a box and the click landing, so try a few times.
      for (let attempt = 0; attempt < 10 && (await hook(page)).selected === null; attempt++) {
        await page.waitForFunction(() => window.__cascadePose.lastPoses.length > 0, null, { timeout: WAIT_MS });
        const [x1, y1, x2, y2] = (await hook(page)).lastPoses[0].box;
        await clickFrame(page, (x1 + x2) / 2, (y1 + y2) / 2);
      }
      await page.waitForFunction(() => window.__cascadePose.selected?.id > 0, null, { timeout: WAIT_MS });
      const { selected, framesProcessed } = await hook(page);
      assert.ok((await canvasColours(page, '#pose3d')).painted > 200, 'the 3D view is empty');
      assert.match(await page.textContent('#torus-caption'), new RegExp(`^track ${selected.id}: θ \\d+°, µ 0\\.\\d\\d`));
      // The selection is the track, not a place: it stays on the id over the next frames.
      await waitForFrames(page, framesProcessed + 3);
      assert.equal((await hook(page)).selected?.id, selected.id);
      assert.deepEqual(state.errors, []);
      assert.deepEqual(pageErrors, []);
      assert.deepEqual(consoleErrors, []);
    } finally {
      await close();
    }
  });

  test('a new source, a new mode and new parameters each start tracking over', { timeout: 240_000 }, async (t) => {
    if (!clipHasPeople()) {
      t.skip(`the fake webcam clip has nobody in it (see ${CLIP}.source)`);
      return;
    }
    const { page, pageErrors, close } = await openDemo(`?source=webcam&mode=track&${FAST}`);
    try {
      const firstNonEmpty = (log) => log.find((ids) => ids.length > 0);
      const maxId = (log) => Math.max(0, ...log.flat());
      await page.waitForFunction(() => window.__cascadePose?.trackLog.flat().length >= 3, null, { timeout: 120_000 });
      const webcamMax = maxId((await hook(page)).trackLog);
      // A new source: the same tracker, reset; its ids count on.
      await page.click('#source-sample');
      await page.waitForFunction(() => document.querySelector('#source-label').textContent === 'sample clip', null, { timeout: WAIT_MS });
      await page.waitForFunction(() => window.__cascadePose.trackLog.flat().length >= 3, null, { timeout: 120_000 });
      let state = await hook(page);
      assert.ok(state.trackLog.flat().every((id) => id > webcamMax), `ids of the webcam after the reset (the last was ${webcamMax}): ${JSON.stringify(state.trackLog)}`);
      assert.ok(Object.keys(state.trajectories).every((id) => Number(id) > webcamMax), `webcam trajectories kept: ${Object.keys(state.trajectories)}`);
      // Detect mode: no tracks, no trajectories, the class panel back.
      await page.check('input[name="mode"][value="detect"]');
      await page.waitForFunction(() => window.__cascadePose.mode === 'detect', null, { timeout: WAIT_MS });
      const frames = (await hook(page)).framesProcessed;
      await waitForFrames(page, frames + 2);
      state = await hook(page);
      assert.deepEqual([state.trackLog, state.trajectories], [[], {}]);
      assert.ok(state.lastPoses.every((p) => p.id === undefined && p.class !== undefined), JSON.stringify(state.lastPoses));
      assert.equal(await page.isVisible('#classes-section'), true);
      assert.equal(await page.isHidden('#torus-section'), true);
      // Track mode again: a new tracker, ids from 1.
      await page.check('input[name="mode"][value="track"]');
      await page.waitForFunction(() => window.__cascadePose.mode === 'track' && window.__cascadePose.trackLog.some((ids) => ids.length > 0), null, { timeout: 120_000 });
      assert.ok(firstNonEmpty((await hook(page)).trackLog).includes(1), JSON.stringify((await hook(page)).trackLog));
      // New parameters, live: a new tracker again, still tracking.
      await setParam(page, '#min-score', 0.25);
      await page.waitForFunction(() => window.__cascadePose.running?.minScore === 0.25 && window.__cascadePose.trackLog.some((ids) => ids.length > 0), null, { timeout: 120_000 });
      state = await hook(page);
      assert.equal(state.mode, 'track');
      assert.ok(firstNonEmpty(state.trackLog).includes(1), JSON.stringify(state.trackLog));
      assert.ok(state.lastPoses.every((p) => p.score >= 0.25));
      assert.deepEqual(state.errors, []);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });
});

describe('the calibration tool', () => {
  /**
   * A 4 x 10 m rectangle on the ground seen as a trapezoid: its long sides meet at (320, 140) and its
   * short ones are level, so the horizon is the line y = 140.
   */
  const GROUND = [
    { image: [80, 460], world: [0, 0] },
    { image: [560, 460], world: [4, 0] },
    { image: [440, 300], world: [4, 10] },
    { image: [200, 300], world: [0, 10] },
  ];
  const FRAME = { width: 640, height: 480 };

  /**
   * Opens the demo on a plain 640x480 frame with the tool on, in a window tall enough that nothing
   * scrolls: scrolled to the panel, a click on Download right after typing in a field landed beside
   * the button in headless Chromium (the page moved between mouse down and up).
   */
  async function openCalibration() {
    const ctx = await browser.newContext({ viewport: { width: 1200, height: 1400 }, acceptDownloads: true });
    const page = await ctx.newPage();
    const pageErrors = [];
    page.on('pageerror', (error) => pageErrors.push(error.message));
    await page.goto(`${server.origin}/www/`);
    const checks = encodePng(FRAME.width, FRAME.height, grayImage(FRAME.width, FRAME.height, (x, y) => 70 + 40 * (((x >> 5) + (y >> 5)) % 2)));
    await chooseFile(page, '#source-image', 'ground.png', 'image/png', checks);
    await waitForFrames(page, 1);
    await page.check('#calibrate');
    return { page, pageErrors, close: () => ctx.close() };
  }

  /** Clicks each point's pixel and types its world X, Y in its row of the table. */
  async function addPoints(page, points, firstRow = 1) {
    for (const p of points) await clickFrame(page, ...p.image);
    for (const [k, p] of points.entries()) {
      const row = `#calib-points tbody tr:nth-child(${firstRow + k})`;
      await setParam(page, `${row} .world-x`, p.world[0]);
      await setParam(page, `${row} .world-y`, p.world[1]);
    }
  }

  test('clicked ground points make a document the core accepts: the horizon and a grid are drawn, and it downloads', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openCalibration();
    try {
      await addPoints(page, GROUND);
      await page.waitForFunction(() => window.__cascadePose.calibration.valid, null, { timeout: WAIT_MS });
      let state = (await hook(page)).calibration;
      assert.equal(state.points, 4);
      assert.equal(state.error, null);
      assert.equal((await hook(page)).selected, null, 'a click of the tool selected a person');
      assert.match(await page.textContent('#calib-status'), /^valid: the horizon crosses the frame; no v_Z/);
      // The horizon y = 140, up to where the clicks land (CSS pixels are coarser than frame pixels).
      const [a, b, c] = state.horizon;
      assert.ok(Math.abs(a) < 0.01 && Math.abs(-c / b - 140) < 2, `horizon ${state.horizon}`);
      assert.ok(Math.abs(state.horizonSegment[0][0] - state.horizonSegment[1][0]) >= FRAME.width - 1, JSON.stringify(state.horizonSegment));
      const overlay = await overlayWithPoses(page);
      const y = Math.round(-c / b);
      assert.ok(drawnIn(overlay, 0, y - 2, FRAME.width, y + 3) >= 0.5 * FRAME.width, 'the horizon is not drawn');
      assert.equal(drawnIn(overlay, 0, 20, FRAME.width, y - 20), 0, 'something is drawn above the horizon');
      // The grid: lines every metre over the rectangle and a metre around it, below the horizon only.
      assert.ok(state.gridLines >= 10, `${state.gridLines} grid lines`);
      assert.ok(drawnIn(overlay, 0, y + 20, FRAME.width, FRAME.height) > 3000, 'no grid drawn');
      // The download is the document, with the clicked pixels and the typed metres.
      const [download] = await Promise.all([page.waitForEvent('download'), page.click('#calib-download')]);
      assert.equal(download.suggestedFilename(), 'calibration.json');
      const doc = JSON.parse(readFileSync(await download.path(), 'utf8'));
      assert.deepEqual(Object.keys(doc), ['version', 'image', 'ground']);
      assert.deepEqual([doc.version, doc.image], [1, FRAME]);
      assert.equal(doc.ground.length, GROUND.length);
      for (const [k, p] of GROUND.entries()) {
        assert.deepEqual(doc.ground[k].world, p.world);
        const [dx, dy] = [doc.ground[k].image[0] - p.image[0], doc.ground[k].image[1] - p.image[1]];
        assert.ok(Math.hypot(dx, dy) < 1, `point ${k + 1} clicked at ${p.image}, written as ${doc.ground[k].image}`);
      }
      assert.deepEqual(doc, state.document);
      // Two verticals that meet far above the frame: v_Z where they meet.
      await page.check('input[name="calib-kind"][value="vertical"]');
      for (const p of [[100, 400], [120, 200], [500, 400], [480, 200]]) await clickFrame(page, ...p);
      await page.waitForFunction(() => window.__cascadePose.calibration.verticalVanishingPoint !== null, null, { timeout: WAIT_MS });
      state = (await hook(page)).calibration;
      const [vx, vy, vw] = state.verticalVanishingPoint;
      assert.ok(Math.hypot(vx / vw - 300, vy / vw + 1600) < 60, `v_Z ${vx / vw}, ${vy / vw} (the verticals meet at 300, -1600)`);
      assert.equal(state.document.verticals.length, 2);
      assert.match(await page.textContent('#calib-status'), /v_Z at \(\d+, -\d+\)/);
      assert.deepEqual((await hook(page)).errors, []);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });

  test('three ground points show the core\'s error and no horizon; a fourth makes the document valid', { timeout: TEST_TIMEOUT_MS }, async () => {
    const { page, pageErrors, close } = await openCalibration();
    try {
      await addPoints(page, GROUND.slice(0, 3));
      await page.waitForFunction(() => window.__cascadePose.calibration.error !== null, null, { timeout: WAIT_MS });
      const state = (await hook(page)).calibration;
      assert.equal(state.valid, false);
      assert.match(state.error, /option `calibration` = ground: .*at least 4 pairs of points/);
      assert.equal(await page.textContent('#calib-status'), state.error);
      assert.equal(await page.getAttribute('#calib-status', 'class'), 'caption invalid');
      assert.equal(await page.isDisabled('#calib-download'), true);
      assert.equal(state.horizonSegment, null);
      assert.equal(state.document.ground.length, 3);
      assert.equal(await page.isHidden('#error'), true, 'an invalid calibration is no page error');
      await addPoints(page, GROUND.slice(3), 4);
      await page.waitForFunction(() => window.__cascadePose.calibration.valid, null, { timeout: WAIT_MS });
      assert.equal(await page.isDisabled('#calib-download'), false);
      assert.deepEqual(pageErrors, []);
    } finally {
      await close();
    }
  });
});
