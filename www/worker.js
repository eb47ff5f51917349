// worker.js: the module worker that owns the wasm, the PoseDetector (detect mode) or PoseTracker
// (track mode) and the calibration tool's Calibration. The main thread never touches wasm memory.
//
// Messages in (handled strictly in order, one at a time):
//   {type: 'model', url}            fetches the model (Cache API first, model.js) and keeps its bytes
//   {type: 'configure', options, mode}
//                                   mode 'detect': PoseDetector.fromBytes(model, options); 'track':
//                                   PoseTracker.fromBytes(model, options) (new tracks, ids from 1);
//                                   the previous one is freed; if the options are rejected, it keeps
//                                   running
//   {type: 'frame', id, bitmap, timestampMs}
//                                   detects in one ImageBitmap (transferred; sent back for display), or
//                                   in track mode updates the tracks with it at timestampMs
//   {type: 'reset'}                 d.reset(): a new source, nothing of the last one carries over
//   {type: 'calibrate', id, text}   Calibration.fromJson(text): validated by the core, and the ground
//                                   grid projected through H_g (ground.js)
// Messages out:
//   {type: 'ready', version, skeletonEdges, jointNames}
//   {type: 'model', url, bytes, fromCache}
//   {type: 'configured', options, mode, classes}    classes = d.classes()
//   {type: 'result', id, mode, timestampMs, bitmap, width, height, poses, saliency, stageMs, wasmMemoryBytes}
//                                   poses as detect() returns them (classScores Float32Arrays), or in
//                                   track mode the tracks update() returns; saliency as saliency()
//                                   does; stageMs is {upload, ...d.stageMs(), detect}: upload =
//                                   drawing the bitmap and reading its pixels, detect = the whole
//                                   detect() or update() call
//   {type: 'calibration', id, valid: true, horizon, verticalVanishingPoint, hasHeadPlane, grid}
//   {type: 'calibration', id, valid: false, message}
//                                   grid: polylines, each a flat [x0, y0, x1, y1, ...] in frame pixels
//   {type: 'error', during, message, id?, detectorAlive}
//                                   during: 'init' | 'model' | 'configure' | 'frame'; detectorAlive
//                                   says whether frames can still be processed
//
// Each frame's RGBA bytes are copied once into wasm memory, by detect(imageData).

import init, { Calibration, PoseDetector, PoseTracker, version } from '../pkg/cascade_pose.js';
import { groundGrid } from './ground.js';
import { fetchModel, rememberModel } from './model.js';

class PoseWorker {
  constructor() {
    this.wasm = null; // the init() result; .memory is the wasm's WebAssembly.Memory
    this.model = null; // {url, bytes, fromCache, remembered}
    this.detector = null; // a PoseDetector or a PoseTracker
    this.mode = 'detect';
    this.canvas = new OffscreenCanvas(1, 1);
    this.ctx = this.canvas.getContext('2d', { willReadFrequently: true });
  }

  async start() {
    this.wasm = await init();
    post({
      type: 'ready',
      version: version(),
      skeletonEdges: Array.from(PoseDetector.skeletonEdges()),
      jointNames: PoseDetector.jointNames(),
    });
  }

  async loadModel({ url }) {
    try {
      const { bytes, fromCache, url: href } = await fetchModel(url);
      this.model = { url: href, bytes, fromCache, remembered: fromCache };
      this.detector?.free();
      this.detector = null;
      post({ type: 'model', url: href, bytes: bytes.length, fromCache });
    } catch (error) {
      post({ type: 'error', during: 'model', message: messageOf(error), detectorAlive: this.detector !== null });
    }
  }

  async configure({ options, mode = 'detect' }) {
    let detector;
    try {
      if (this.wasm === null) throw new Error('the wasm module is not loaded');
      if (this.model === null) throw new Error('no model is loaded');
      if (mode !== 'detect' && mode !== 'track') throw new Error(`unknown mode ${mode}: the modes are detect and track`);
      detector = (mode === 'track' ? PoseTracker : PoseDetector).fromBytes(this.model.bytes, options);
    } catch (error) {
      const m = this.model;
      // A model that does not parse is named as such, with where it came from.
      const what = m && this.detector === null && !m.parsed ? `the model ${m.url} could not be loaded: ` : '';
      post({ type: 'error', during: 'configure', message: `${what}${messageOf(error)}`, detectorAlive: this.detector !== null });
      return;
    }
    this.detector?.free();
    this.detector = detector;
    this.mode = mode;
    this.model.parsed = true;
    if (!this.model.remembered) {
      this.model.remembered = true;
      await rememberModel(this.model.url, this.model.bytes).catch(() => {}); // a full cache only costs a refetch
    }
    post({ type: 'configured', options, mode, classes: detector.classes() });
  }

  frame({ id, bitmap, timestampMs }) {
    const d = this.detector;
    try {
      if (d === null) throw new Error('no PoseDetector: the model or the parameters were rejected');
      const { width, height } = bitmap;
      const t0 = performance.now();
      if (this.canvas.width !== width || this.canvas.height !== height) {
        this.canvas.width = width;
        this.canvas.height = height;
      }
      this.ctx.drawImage(bitmap, 0, 0);
      const imageData = this.ctx.getImageData(0, 0, width, height);
      const t1 = performance.now();
      const poses = this.mode === 'track' ? d.update(imageData, timestampMs) : d.detect(imageData);
      const t2 = performance.now();
      const saliency = d.saliency();
      // Pipeline order, as stats.js lists them: upload, the wasm's own stages, then the whole call.
      const stageMs = { upload: t1 - t0, ...d.stageMs(), detect: t2 - t1 };
      const transfer = [bitmap, saliency.values.buffer, ...poses.flatMap((p) => (p.classScores ? [p.classScores.buffer] : []))];
      post(
        { type: 'result', id, mode: this.mode, timestampMs, bitmap, width, height, poses, saliency, stageMs, wasmMemoryBytes: this.wasm.memory.buffer.byteLength },
        transfer,
      );
    } catch (error) {
      bitmap.close();
      post({ type: 'error', during: 'frame', id, message: messageOf(error), detectorAlive: this.detector !== null });
    }
  }

  calibrate({ id, text }) {
    let calibration;
    try {
      if (this.wasm === null) throw new Error('the wasm module is not loaded');
      calibration = Calibration.fromJson(text);
    } catch (error) {
      post({ type: 'calibration', id, valid: false, message: messageOf(error) });
      return;
    }
    try {
      const doc = JSON.parse(text);
      const vz = calibration.verticalVanishingPoint;
      post({
        type: 'calibration',
        id,
        valid: true,
        horizon: Array.from(calibration.horizon),
        verticalVanishingPoint: vz ? Array.from(vz) : null,
        hasHeadPlane: calibration.hasHeadPlane,
        grid: groundGrid((x, y) => calibration.groundToImage(x, y), doc, Array.from(calibration.horizon)),
      });
    } finally {
      calibration.free();
    }
  }
}

function post(message, transfer = []) {
  self.postMessage(message, transfer);
}

/** The message of whatever was thrown: wasm errors arrive as Error objects, but anything can be thrown. */
function messageOf(error) {
  return error instanceof Error ? error.message || error.name : String(error);
}

const worker = new PoseWorker();
// Every message waits for init() and for the message before it, so a frame never overtakes the
// 'configure' sent before it. If init() fails, that is reported once and every later message gets
// an error reply.
let queue = worker.start().catch((error) => {
  post({ type: 'error', during: 'init', message: `could not start the wasm module: ${messageOf(error)}`, detectorAlive: false });
});
self.onmessage = ({ data }) => {
  queue = queue.then(() => {
    if (data.type === 'model') return worker.loadModel(data);
    if (data.type === 'configure') return worker.configure(data);
    if (data.type === 'frame') return worker.frame(data);
    if (data.type === 'reset') return worker.detector?.reset();
    if (data.type === 'calibrate') return worker.calibrate(data);
    post({ type: 'error', during: 'frame', message: `worker: unknown message type ${data.type}`, detectorAlive: worker.detector !== null });
  });
};
