// bench.test.mjs: the browser benchmark page (www/bench.html) runs both builds and reports results.
// A few frames only: this checks that the page works and its results have the documented shape; the
// numbers themselves come from scripts/bench-browser.mjs.

import assert from 'node:assert/strict';
import { existsSync } from 'node:fs';
import path from 'node:path';
import { after, before, test } from 'node:test';
import { launchChromium, REPO_ROOT, serveRepo } from '../../scripts/lib/harness.mjs';

const FRAMES = 3;
const WAIT_MS = 120_000;

let server;
let browser;

before(async () => {
  for (const pkg of ['pkg', 'target/wasm-scalar/pkg']) {
    if (!existsSync(path.join(REPO_ROOT, pkg, 'cascade_pose.js'))) {
      throw new Error(`${pkg}/cascade_pose.js is missing: run bash scripts/build-wasm.sh first`);
    }
  }
  server = await serveRepo();
  browser = await launchChromium();
});

after(async () => {
  await browser?.close();
  await server?.close();
});

test('bench.html runs the scalar and simd128 builds at both sizes and publishes the results', { timeout: WAIT_MS + 30_000 }, async () => {
  const page = await browser.newPage();
  const errors = [];
  page.on('console', (message) => message.type() === 'error' && errors.push(message.text()));
  page.on('pageerror', (error) => errors.push(error.message));
  await page.goto(`${server.origin}/www/bench.html?frames=${FRAMES}`);
  await page.waitForFunction(() => window.__benchResults || window.__benchError, null, { timeout: WAIT_MS });
  const { results, error } = await page.evaluate(() => ({ results: window.__benchResults, error: window.__benchError }));
  assert.equal(error, undefined);
  assert.deepEqual(errors, []);
  assert.deepEqual(
    results.map(({ build, width, height }) => `${build} ${width}x${height}`).sort(),
    ['scalar 320x240', 'scalar 640x480', 'simd128 320x240', 'simd128 640x480'],
  );
  for (const result of results) {
    assert.equal(result.frames, FRAMES);
    assert.ok(result.msPerFrame > 0, `${result.build} ${result.width}x${result.height}: ${result.msPerFrame} ms/frame`);
    assert.ok('total' in result.stages, `${result.build}: stages ${Object.keys(result.stages)} have no total`);
    for (const [stage, ms] of Object.entries(result.stages)) {
      assert.ok(Number.isFinite(ms) && ms >= 0, `${result.build} stages.${stage} = ${ms}`);
    }
  }
  assert.equal(await page.locator('#results tbody tr').count(), 4);
  await page.close();
});

test('bench.html rejects a bad ?frames= with a readable error', { timeout: 60_000 }, async () => {
  const page = await browser.newPage();
  await page.goto(`${server.origin}/www/bench.html?frames=zero`);
  await page.waitForFunction(() => window.__benchError, null, { timeout: 30_000 });
  assert.match(await page.textContent('#error'), /\?frames=zero must be a whole number >= 1/);
  await page.close();
});

test('bench.html?detector= races our PoseDetector (both builds) against OpenCV.js on the same frames', { timeout: WAIT_MS + 60_000 }, async () => {
  const page = await browser.newPage();
  const errors = [];
  page.on('console', (message) => message.type() === 'error' && errors.push(message.text()));
  page.on('pageerror', (error) => errors.push(error.message));
  await page.goto(`${server.origin}/www/bench.html?frames=2&detector=../models/cascades-v3.bin`);
  await page.waitForFunction(() => window.__benchDetector || window.__benchError, null, { timeout: WAIT_MS });
  const { result, error } = await page.evaluate(() => ({ result: window.__benchDetector, error: window.__benchError }));
  assert.equal(error, undefined);
  assert.deepEqual(errors, []);
  assert.deepEqual(result.ours.map((r) => r.build).sort(), ['scalar', 'simd128']);
  for (const r of result.ours) {
    assert.equal(r.frames, 2);
    assert.ok(r.msPerFrame.p50 > 0, `${r.build}: ${r.msPerFrame.p50} ms`);
    for (const stage of ['gray', 'pyramid', 'histograms', 'cascades', 'peaks']) {
      assert.ok(Number.isFinite(r.stagesP50[stage]) && r.stagesP50[stage] >= 0, `${r.build} ${stage}: ${r.stagesP50[stage]}`);
    }
  }
  // OpenCV.js comes from the pinned npm package; the page must have loaded and timed it.
  assert.equal(result.opencv.available, true, `OpenCV.js: ${result.opencv.error}`);
  assert.ok(result.opencv.msPerFrame.p50 > 0);
  assert.ok(result.ratios.opencvOverSimd128 > 0 && result.ratios.opencvOverScalar > 0);
  assert.ok((await page.locator('#detector-results tr').count()) >= 3);
  await page.close();
});
