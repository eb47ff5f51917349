// The built package (pkg/, wasm-pack --target web) used from Node as a JS user would: initSync with the
// wasm bytes, the zero-copy input buffer, glyphs read from wasm memory, and errors as exceptions.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';

const root = new URL('../../', import.meta.url);
const builds = {
  simd128: new URL('pkg/', root),
  scalar: new URL('target/wasm-scalar/pkg/', root),
};

/** A w x h RGBA frame: a bright rectangle at column `shift` on a textured dark background. */
function frame(w, h, shift) {
  const data = new Uint8ClampedArray(w * h * 4);
  for (let y = 0; y < h; y++) {
    for (let x = 0; x < w; x++) {
      const inside = x >= shift && x < shift + w / 4 && y > h / 4 && y < h / 2;
      const v = inside ? 230 : 10 + ((x * 7 + y * 3) % 16);
      data.set([v, v, v, 255], (y * w + x) * 4);
    }
  }
  return data;
}

async function load(dir) {
  const mod = await import(new URL('cascade_pose.js', dir));
  const exports = mod.initSync({ module: readFileSync(fileURLToPath(new URL('cascade_pose_bg.wasm', dir))) });
  return { mod, memory: exports.memory };
}

const results = {};
for (const [name, dir] of Object.entries(builds)) {
  test(`${name}: frames written into wasm memory give glyphs, and moving content changes them`, async () => {
    const { mod, memory } = await load(dir);
    assert.match(mod.version(), /^\d+\.\d+\.\d+$/);
    const p = new mod.FrameProcessor({ cellSizePx: 8, bins: 9 });
    const [w, h] = [160, 120];
    const glyphs = [];
    for (const shift of [20, 60]) {
      p.setFrameSize(w, h);
      // The one copy: straight into the wasm-owned buffer, through a view rebuilt every frame.
      new Uint8ClampedArray(memory.buffer, p.inputPtr(), p.inputLen()).set(frame(w, h, shift));
      p.process();
      glyphs.push(Array.from(new Float32Array(memory.buffer, p.glyphsPtr(), p.glyphsLen())));
    }
    assert.equal(p.gridWidth, 20);
    assert.equal(p.gridHeight, 15);
    assert.equal(glyphs[0].length, 20 * 15 * 9);
    assert.equal(Math.max(...glyphs[0]), 1);
    assert.notDeepEqual(glyphs[0], glyphs[1]);
    const ms = p.stageMs();
    for (const k of ['gray', 'integral', 'cells', 'total']) assert.equal(typeof ms[k], 'number');
    results[name] = glyphs[1];
    p.free();
  });

  test(`${name}: bad input throws readable errors and changes nothing`, async () => {
    const { mod } = await load(dir);
    assert.throws(() => new mod.FrameProcessor({ cellSizePx: 2 }), /cellSizePx.*2/);
    assert.throws(() => new mod.FrameProcessor({ bins: 100 }), /bins/);
    assert.throws(() => new mod.FrameProcessor({ cellSize: 8 }), /unknown option `cellSize`/);
    const p = new mod.FrameProcessor();
    assert.throws(() => p.process(), /frame size 0x0/);
    assert.throws(() => p.setFrameSize(0, 480), /frame size 0x480/);
    assert.throws(() => p.setFrameSize(100000, 100000), /8192/);
    p.setFrameSize(64, 48);
    assert.throws(() => p.processRgba(new Uint8Array(64 * 48 * 4 - 1), 64, 48), /needs 12288/);
    assert.equal(p.width, 64);
    p.processRgba(frame(64, 48, 8), 64, 48);
    p.free();
  });
}

test('the scalar and simd128 builds give identical glyphs', () => {
  assert.ok(results.simd128 && results.scalar, 'both builds ran');
  assert.deepEqual(results.simd128, results.scalar);
});

// The detector from model bytes, fed through its zero-copy buffer, as a page would use it; the same
// poses from the scalar and simd128 builds.
const detected = {};
for (const [name, dir] of Object.entries(builds)) {
  test(`${name}: PoseDetector gives poses with named keypoints from the shipped model`, async () => {
    const { mod, memory } = await load(dir);
    const model = readFileSync(fileURLToPath(new URL('models/cascades-v1.bin', root)));
    const d = new mod.PoseDetector(new Uint8Array(model), { cascades: 20, filterCascades: 5, stridePx: 16 });
    const [w, h] = [200, 240];
    d.setFrameSize(w, h);
    new Uint8Array(memory.buffer, d.inputPtr(), d.inputLen()).set(frame(w, h, 60));
    const poses = d.detect();
    assert.ok(Array.isArray(poses));
    assert.ok(d.windows > 0 && d.lastMs >= 0);
    for (const p of poses) {
      assert.equal(p.keypoints.length, 13);
      assert.equal(p.keypoints[0].name, 'head');
      assert.equal(p.keypoints3D.length, 13);
      assert.equal(p.box.length, 4);
      assert.ok(p.score > 0 && p.score <= 1);
    }
    assert.deepEqual(mod.PoseDetector.jointNames().slice(0, 2), ['head', 'left_shoulder']);
    assert.throws(() => new mod.PoseDetector(new Uint8Array(10), {}), /model/);
    assert.throws(() => new mod.PoseDetector(new Uint8Array(model), { strideSize: 8 }), /unknown option `strideSize`/);
    detected[name] = JSON.stringify(poses);
    d.free();
  });
}

test('the scalar and simd128 builds detect the same poses', () => {
  assert.equal(detected.scalar, detected.simd128);
});
