#!/usr/bin/env node
// bench-tracker.mjs: ms per frame of the calibrated particle filter (CalibratedTracker) in wasm, the
// scalar and simd128 builds, in Node's V8 (the engine of Chromium), on a rendered walk.
//
//   cargo run --release --features train --example walk_scene -- target/walk-scene 100
//   bash scripts/build-wasm.sh
//   node scripts/bench-tracker.mjs [DIR (target/walk-scene)] [--particles 500] [--rounds 3]
//
// One person, started from DIR/start.json; every frame of DIR (frameNNN.pgm) in order, after the
// first 5 untimed; the clock is around update(), which includes the copy of the RGBA frame into
// wasm memory, the gray conversion, the evidence (background, edges, distance transform) and the
// filter. Prints the median, 90th percentile and mean per build, the simd128/scalar ratio, and how
// far the track's ground estimate stays from DIR/truth.json.
import { readFileSync, readdirSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const root = fileURLToPath(new URL('../', import.meta.url));
const args = process.argv.slice(2);
let dir = path.join(root, 'target/walk-scene');
let particles = 500;
let rounds = 3;
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--particles') particles = Number(args[++i]);
  else if (args[i] === '--rounds') rounds = Number(args[++i]);
  else dir = args[i];
}
if (!Number.isInteger(particles) || particles < 1) throw new Error('--particles needs a whole number >= 1');

function pgm(file) {
  const bytes = readFileSync(file);
  const header = bytes.subarray(0, 64).toString('latin1').split(/\s+/);
  const [magic, w, h, max] = header;
  if (magic !== 'P5' || max !== '255') throw new Error(`${file}: not an 8-bit binary PGM`);
  const width = Number(w);
  const height = Number(h);
  const pixels = bytes.subarray(bytes.length - width * height);
  const data = new Uint8ClampedArray(width * height * 4);
  for (let i = 0; i < width * height; i++) data.set([pixels[i], pixels[i], pixels[i], 255], 4 * i);
  return { data, width, height };
}

const names = readdirSync(dir).filter((f) => /^frame\d+\.pgm$/.test(f)).sort();
if (names.length < 6) throw new Error(`${dir}: fewer than 6 frames (run the walk_scene example first)`);
const frames = names.map((f) => pgm(path.join(dir, f)));
const calibration = readFileSync(path.join(dir, 'calibration.json'), 'utf8');
const start = JSON.parse(readFileSync(path.join(dir, 'start.json'), 'utf8'));
const truth = JSON.parse(readFileSync(path.join(dir, 'truth.json'), 'utf8'));
const torus = readFileSync(path.join(root, 'models/torus-v1.bin'));

const quantile = (values, q) => {
  const s = [...values].sort((a, b) => a - b);
  const at = (s.length - 1) * q;
  const lo = Math.floor(at);
  return s[lo] + (s[Math.min(lo + 1, s.length - 1)] - s[lo]) * (at - lo);
};

const results = {};
for (const [build, folder] of [['scalar', 'target/wasm-scalar/pkg/'], ['simd128', 'pkg/']]) {
  const module = await import(path.join(root, folder, 'cascade_pose.js'));
  module.initSync({ module: readFileSync(path.join(root, folder, 'cascade_pose_bg.wasm')) });
  const times = [];
  let worst = 0;
  for (let r = 0; r < rounds; r++) {
    const t = module.CalibratedTracker.fromBytes(torus, calibration, { particles, seed: 1 + r });
    t.addPerson(start.ground[0], start.ground[1], start.theta, Math.PI / 4, 0.2);
    frames.forEach((frame, k) => {
      const t0 = performance.now();
      const people = t.update(frame, 40 * k);
      const ms = performance.now() - t0;
      if (k >= 5) times.push(ms);
      const g = people[0]?.ground;
      if (g) worst = Math.max(worst, Math.hypot(g[0] - truth[k].ground[0], g[1] - truth[k].ground[1]));
    });
    t.free();
  }
  results[build] = { p50: quantile(times, 0.5), p90: quantile(times, 0.9), mean: times.reduce((a, b) => a + b, 0) / times.length, worst };
}
const { width, height } = frames[0];
console.log(`CalibratedTracker, ${particles} particles, one person, ${width}x${height}, ${names.length - 5} timed frames x ${rounds} rounds (Node ${process.version}):`);
for (const [build, r] of Object.entries(results)) {
  console.log(`  ${build.padEnd(8)} p50 ${r.p50.toFixed(2)} ms  p90 ${r.p90.toFixed(2)} ms  mean ${r.mean.toFixed(2)} ms  (ground estimate within ${r.worst.toFixed(2)} m of the truth)`);
}
console.log(`  simd128 / scalar (p50): ${(results.simd128.p50 / results.scalar.p50).toFixed(2)}`);
