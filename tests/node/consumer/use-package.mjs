// use-package.mjs: a JS user's script, run by package.test.mjs from a scratch folder where the packed
// npm package is installed, so that `cascade-pose` resolves through node_modules/ and the package's
// own package.json (exports, files), as in a user's project.
//
//   node use-package.mjs PEOPLE.pgm     prints one JSON object: what the test checks
//
// Node has no fetch() for file: URLs, so the wasm is given to initSync as bytes.

import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';
import { initSync, PoseDetector, version } from 'cascade-pose';

const require = createRequire(import.meta.url);
const manifest = require('cascade-pose/package.json');
const wasmPath = fileURLToPath(import.meta.resolve('cascade-pose/cascade_pose_bg.wasm'));
initSync({ module: readFileSync(wasmPath) });
const modelPath = fileURLToPath(import.meta.resolve(`cascade-pose/${manifest.cascadePose.models.detector}`));
const model = new Uint8Array(readFileSync(modelPath));

/** An 8-bit binary PGM as RGBA {data, width, height}, the shape of an ImageData. */
function pgmFrame(bytes) {
  const header = bytes.subarray(0, 64).toString('latin1').match(/^P5\s+(\d+)\s+(\d+)\s+255\s/);
  if (!header) throw new Error('not an 8-bit binary PGM');
  const [width, height] = [Number(header[1]), Number(header[2])];
  const gray = bytes.subarray(header[0].length, header[0].length + width * height);
  const data = new Uint8ClampedArray(width * height * 4);
  for (let i = 0; i < gray.length; i++) data.set([gray[i], gray[i], gray[i], 255], 4 * i);
  return { data, width, height };
}

const errorOf = (f) => {
  try {
    f();
    return null;
  } catch (error) {
    return error instanceof Error ? error.message : String(error);
  }
};

const frame = pgmFrame(readFileSync(process.argv[2]));
const d = PoseDetector.fromBytes(model, { filterCascades: 3, seed: 1 });
const poses = d.detect(frame);
const classes = d.classes();
const saliency = d.saliency();
const corrupt = model.slice();
corrupt[100] ^= 0xff;
const result = {
  version: version(),
  modelFile: manifest.cascadePose.models.detector,
  modelBytes: model.length,
  poses: poses.map((p) => ({
    box: p.box,
    score: p.score,
    keypoints: p.keypoints.length,
    keypointNames: p.keypoints.map((k) => k.name),
    keypoints3D: p.keypoints3D.length,
    viewpoint: p.viewpoint,
    phase: p.phase,
    class: p.class,
    classScoresType: Object.prototype.toString.call(p.classScores),
    classScoresLength: p.classScores.length,
    classScoresSum: p.classScores.reduce((a, b) => a + b, 0),
  })),
  classes: { grid: classes.grid, views: classes.views, phases: classes.phases, count: classes.classes.length, first: classes.classes[0] },
  saliency: { width: saliency.width, height: saliency.height, cellPx: saliency.cellPx, values: saliency.values.length },
  stageMs: d.stageMs(),
  skeletonEdges: PoseDetector.skeletonEdges().length,
  errors: {
    corruptModel: errorOf(() => PoseDetector.fromBytes(corrupt)),
    emptyModel: errorOf(() => PoseDetector.fromBytes(new Uint8Array(0))),
    unknownOption: errorOf(() => PoseDetector.fromBytes(model, { threshold: 0.3 })),
    badOption: errorOf(() => PoseDetector.fromBytes(model, { minHeightPx: 500 })),
    shortFrame: errorOf(() => d.detect({ data: new Uint8Array(10), width: 320, height: 240 })),
    notAFrame: errorOf(() => d.detect('frame.png')),
  },
  afterErrors: d.detect(frame).length,
};
d.reset();
result.saliencyAfterReset = d.saliency().width;
d.free();
console.log(JSON.stringify(result));
