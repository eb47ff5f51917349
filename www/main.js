// main.js: the demo page's app object. It wires the modules together and owns the frame loop:
//
//   camera.js (source) --ImageBitmap, transferred--> worker.js (wasm PoseDetector)
//        --poses, saliency, stage ms--> renderer.js (frame + overlay), classes.js, pose3d.js, stats.js
//   params.js re-creates the worker's detector on every change; model.js (in the worker) fetches the
//   model once and keeps it in the Cache API; sw.js keeps the page itself for offline use.
//
// At most one frame is in flight: while the worker is busy, new video frames are dropped; the next
// frame is submitted as soon as a result lands (or on the next animation frame). Every error (wasm
// exceptions, a bad model, camera and file failures, anything uncaught) is shown in #error and kept
// in window.__cascadePose.errors; nothing is swallowed.
//
// URL parameters: ?source=webcam|sample opens that source at start-up (the e2e tests use this);
// ?model=URL another model file (default ../pkg/models/cascades-v3.bin, the package's); ?repeat=1
// processes an image file over and over (a still video, for timing); detector options by name
// (?minHeightPx=64&cascades=50, see params.js); ?saliency=1 shows the saliency map.
//
// Test hook, updated after every processed frame: window.__cascadePose = {framesProcessed, version,
// model: {url, bytes, fromCache}, classes (count), running (options), lastFrameSize, lastPoses
// ([{box, score, class, viewpoint, phase, keypoints}]), lastStageMs, lastSaliency ({width, height, cellPx,
// max}), lastDigest (FNV-1a of the saliency values), wasmMemoryBytes, selected ({index, class,
// scoresSum} or null), hovered (the name of the joint under the mouse, or null), errors}.

import { openImageFile, openVideoFile, openVideoUrl, openWebcam } from './camera.js';
import { ClassPanel } from './classes.js';
import { fnv1a32 } from './digest.js';
import { Params } from './params.js';
import { Pose3dView } from './pose3d.js';
import { Renderer } from './renderer.js';
import { Stats } from './stats.js';

/** The package's detector model, versioned by name (a published version is never rewritten). */
const DEFAULT_MODEL_URL = new URL('../pkg/models/cascades-v3.bin', import.meta.url).href;
/** The bundled sample clip, made at build time by scripts/make-sample.sh (not committed). */
const SAMPLE_URL = new URL('./sample/sample.webm', import.meta.url).href;
/** A selected person is followed to the next frame's box that overlaps theirs at least this much. */
const FOLLOW_MIN_IOU = 0.3;

class App {
  constructor(dom, search) {
    this.dom = dom;
    this.search = search;
    this.params = new Params(dom.params, search);
    this.renderer = new Renderer(dom.frameCanvas, dom.overlayCanvas);
    this.classPanel = new ClassPanel(dom.classesCanvas, dom.classesCaption);
    this.pose3d = new Pose3dView(dom.pose3dCanvas);
    this.stats = new Stats(dom.statsTable, dom.fps);
    this.source = null;
    this.detectorAlive = false; // the worker has a PoseDetector and accepts frames
    this.inFlight = null; // {id, source, startedAt, captureMs} of the frame the worker is processing
    this.dirty = false; // the current frame must be processed again (new parameters)
    this.nextFrameId = 1;
    this.selectedBox = null; // the box of the selected person in the last frame, or null
    this.shownErrorCause = null; // see showError()
    this.hook = {
      framesProcessed: 0,
      version: null,
      model: null,
      classes: 0,
      running: null,
      lastFrameSize: null,
      lastPoses: [],
      lastStageMs: null,
      lastSaliency: null,
      lastDigest: null,
      wasmMemoryBytes: 0,
      selected: null,
      hovered: null,
      errors: [],
    };

    this.worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    this.worker.addEventListener('message', ({ data }) => this.#onWorkerMessage(data));
    this.worker.addEventListener('error', (event) => {
      // A worker that fails to load (a missing or broken pkg/) reports an ErrorEvent without a message.
      event.preventDefault();
      this.showError(event.message || 'the worker failed to start: is pkg/ built? (bash scripts/build-wasm.sh)');
    });
    this.worker.addEventListener('messageerror', () => this.showError('a message from the worker could not be read'));
    this.params.onChange((options) => this.worker.postMessage({ type: 'configure', options }));
  }

  /** Starts the frame loop and, if asked, a source. */
  start() {
    const { dom, search } = this;
    dom.sampleButton.addEventListener('click', () => this.#open(openVideoUrl(SAMPLE_URL, 'sample clip')));
    dom.webcamButton.addEventListener('click', () => this.#open(openWebcam()));
    dom.videoInput.addEventListener('change', () => this.#openFileFrom(dom.videoInput, openVideoFile));
    const repeat = search.get('repeat') === '1';
    dom.imageInput.addEventListener('change', () => this.#openFileFrom(dom.imageInput, (file) => openImageFile(file, { repeat })));
    dom.saliencyToggle.checked = search.get('saliency') === '1';
    const applySaliency = () => {
      this.renderer.showSaliency = dom.saliencyToggle.checked;
      this.renderer.redraw();
    };
    dom.saliencyToggle.addEventListener('change', applySaliency);
    applySaliency();
    this.#setUpPointer();
    const source = search.get('source');
    if (source === 'webcam') this.#open(openWebcam());
    else if (source === 'sample') this.#open(openVideoUrl(SAMPLE_URL, 'sample clip'));
    else if (source !== null) this.showError(`unknown ?source=${source}: the sources that can start from the URL are webcam and sample`);
    const tick = () => {
      this.#maybeSubmit();
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  /**
   * Shows `message` in #error and records it; an identical repeat (e.g. on every frame) is recorded
   * once. `cause` says what can make the error go away: 'params' (valid parameters), 'source' (a source
   * that opens), 'frame' (either of those), 'other' (nothing; it stays until another error replaces it).
   */
  showError(message, cause = 'other') {
    const text = String(message);
    if (this.hook.errors.at(-1) !== text) {
      this.hook.errors.push(text);
      console.error(`cascade-pose: ${text}`);
    }
    this.shownErrorCause = cause;
    this.dom.error.textContent = text;
    this.dom.error.hidden = false;
  }

  /** Hides #error if what it shows had one of `causes`. */
  clearError(...causes) {
    if (!causes.includes(this.shownErrorCause)) return;
    this.shownErrorCause = null;
    this.dom.error.hidden = true;
    this.dom.error.textContent = '';
  }

  /** Hover shows joint names; a click selects the person under the mouse (or nobody). */
  #setUpPointer() {
    const canvas = this.dom.overlayCanvas;
    const framePoint = (event) => {
      const rect = canvas.getBoundingClientRect();
      return {
        x: ((event.clientX - rect.left) * canvas.width) / Math.max(1, rect.width),
        y: ((event.clientY - rect.top) * canvas.height) / Math.max(1, rect.height),
      };
    };
    canvas.addEventListener('pointermove', (event) => {
      const p = framePoint(event);
      this.renderer.hover = p;
      this.hook.hovered = this.renderer.jointAt(p.x, p.y)?.keypoint.name ?? null;
      this.renderer.redraw();
    });
    canvas.addEventListener('pointerleave', () => {
      this.renderer.hover = null;
      this.hook.hovered = null;
      this.renderer.redraw();
    });
    canvas.addEventListener('click', (event) => {
      const { x, y } = framePoint(event);
      this.#select(this.renderer.personAt(x, y));
    });
  }

  /** Selects person `index` of the last frame (-1: nobody) and fills the panels. */
  #select(index) {
    const poses = this.renderer.last?.poses ?? [];
    const pose = poses[index];
    this.renderer.selected = pose ? index : -1;
    this.selectedBox = pose ? pose.box : null;
    this.#showSelected(pose ?? null);
    this.renderer.redraw();
  }

  #showSelected(pose) {
    if (pose) {
      this.classPanel.show(pose);
      this.pose3d.show(pose);
      this.hook.selected = { index: this.renderer.selected, class: pose.class, scoresSum: pose.classScores.reduce((a, b) => a + b, 0) };
    } else {
      this.classPanel.clear();
      this.pose3d.show(null);
      this.hook.selected = null;
    }
  }

  #openFileFrom(input, opener) {
    const file = input.files?.[0];
    if (file) this.#open(opener(file));
    input.value = ''; // choosing the same file again must fire 'change' again
  }

  async #open(opening) {
    try {
      const source = await opening;
      this.source?.close();
      this.source = source;
      this.worker.postMessage({ type: 'reset' });
      this.dirty = true;
      this.selectedBox = null;
      this.clearError('source', 'frame');
      this.dom.sourceLabel.textContent = source.label;
    } catch (error) {
      this.showError(error.message, 'source');
    }
  }

  #maybeSubmit() {
    const source = this.source;
    if (!this.detectorAlive || this.inFlight !== null || source === null) return;
    if (!this.dirty && !source.hasNewFrame()) return;
    this.dirty = false;
    const frame = { id: this.nextFrameId++, source, startedAt: performance.now(), captureMs: 0 };
    this.inFlight = frame;
    source.grab().then(
      (bitmap) => {
        frame.captureMs = performance.now() - frame.startedAt;
        this.worker.postMessage({ type: 'frame', id: frame.id, bitmap }, [bitmap]);
      },
      (error) => {
        this.inFlight = null;
        this.showError(`could not grab a frame from ${source.label}: ${error.message}`, 'frame');
      },
    );
  }

  #onWorkerMessage(message) {
    switch (message.type) {
      case 'ready':
        this.hook.version = message.version;
        this.dom.version.textContent = `v${message.version}`;
        this.renderer.setSkeleton(message.skeletonEdges);
        this.pose3d.setSkeleton(message.skeletonEdges);
        this.worker.postMessage({ type: 'model', url: this.search.get('model') ?? DEFAULT_MODEL_URL });
        break;
      case 'model': {
        const { url, bytes, fromCache } = message;
        this.hook.model = { url, bytes, fromCache };
        this.dom.modelStatus.textContent = `model ${url.split('/').pop()} (${(bytes / 1024).toFixed(0)} KB${fromCache ? ', cached' : ''})`;
        this.worker.postMessage({ type: 'configure', options: this.params.options });
        break;
      }
      case 'configured': {
        this.detectorAlive = true;
        this.dirty = true;
        this.clearError('params', 'frame');
        this.classPanel.setClasses(message.classes);
        this.hook.classes = message.classes.classes.length;
        this.hook.running = message.options;
        const o = message.options;
        const text = Object.entries(o).map(([k, v]) => `${k} ${v}`).join(', ');
        this.dom.running.textContent = text || 'the library defaults';
        break;
      }
      case 'result':
        this.#onResult(message);
        this.#maybeSubmit();
        break;
      case 'error':
        this.detectorAlive = message.detectorAlive;
        if (message.during === 'frame' && this.inFlight?.id === message.id) this.inFlight = null;
        if (message.during === 'configure') {
          const still = message.detectorAlive ? ' (still running the previous parameters)' : '';
          this.showError(`${message.message}${still}`, 'params');
          if (/model/.test(message.message) && !message.detectorAlive) this.dom.modelStatus.textContent = 'the model could not be loaded';
        } else if (message.during === 'model') {
          this.dom.modelStatus.textContent = 'no model';
          this.showError(message.message, 'other');
        } else {
          this.showError(message.message, message.during === 'frame' ? 'frame' : 'other');
        }
        break;
      default:
        this.showError(`unknown message from the worker: ${message.type}`);
    }
  }

  #onResult({ id, bitmap, width, height, poses, saliency, stageMs, wasmMemoryBytes }) {
    const frame = this.inFlight;
    this.inFlight = null;
    try {
      const t0 = performance.now();
      this.#follow(poses);
      this.renderer.draw(bitmap, poses, saliency);
      this.#showSelected(poses[this.renderer.selected] ?? null);
      const now = performance.now();
      const capture = frame?.id === id ? frame.captureMs : undefined;
      const whole = frame?.id === id ? now - frame.startedAt : undefined;
      const allStageMs = { capture, ...stageMs, render: now - t0, frame: whole };
      this.stats.record(allStageMs, now);
      this.dom.people.textContent = String(poses.length);
      let max = 0;
      for (const v of saliency.values) max = Math.max(max, v);
      Object.assign(this.hook, {
        framesProcessed: this.hook.framesProcessed + 1,
        lastFrameSize: { width, height },
        lastPoses: poses.map(({ box, score, class: c, viewpoint, phase, keypoints }) => ({ box, score, class: c, viewpoint, phase, keypoints })),
        lastStageMs: allStageMs,
        lastSaliency: { width: saliency.width, height: saliency.height, cellPx: saliency.cellPx, max },
        lastDigest: fnv1a32(saliency.values),
        wasmMemoryBytes,
      });
    } catch (error) {
      this.showError(`could not draw the frame: ${error.message}`, 'frame');
    } finally {
      bitmap.close();
    }
  }

  /** Keeps the selection on the person whose box best overlaps the selected one's last box. */
  #follow(poses) {
    if (this.selectedBox === null) {
      this.renderer.selected = -1;
      return;
    }
    let best = -1;
    let bestIou = FOLLOW_MIN_IOU;
    poses.forEach((p, i) => {
      const o = iou(p.box, this.selectedBox);
      if (o >= bestIou) [best, bestIou] = [i, o];
    });
    this.renderer.selected = best;
    this.selectedBox = best >= 0 ? poses[best].box : null;
  }
}

function iou(a, b) {
  const w = Math.max(0, Math.min(a[2], b[2]) - Math.max(a[0], b[0]));
  const h = Math.max(0, Math.min(a[3], b[3]) - Math.max(a[1], b[1]));
  const inter = w * h;
  const union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
  return union > 0 ? inter / union : 0;
}

const search = new URLSearchParams(location.search);
const $ = (selector) => document.querySelector(selector);
const app = new App(
  {
    params: $('#params'),
    frameCanvas: $('#frame'),
    overlayCanvas: $('#overlay'),
    classesCanvas: $('#classes'),
    classesCaption: $('#classes-caption'),
    pose3dCanvas: $('#pose3d'),
    statsTable: $('#stats'),
    fps: $('#fps'),
    people: $('#people'),
    error: $('#error'),
    version: $('#version'),
    modelStatus: $('#model-status'),
    running: $('#running'),
    sourceLabel: $('#source-label'),
    sampleButton: $('#source-sample'),
    webcamButton: $('#source-webcam'),
    videoInput: $('#source-video'),
    imageInput: $('#source-image'),
    saliencyToggle: $('#show-saliency'),
  },
  search,
);
window.__cascadePose = app.hook;
// Offline use once loaded (sw.js); where service workers are unavailable the page works online only.
navigator.serviceWorker?.register(new URL('./sw.js', import.meta.url)).catch((error) => {
  console.warn(`cascade-pose: no offline use: the service worker did not register (${error.message})`);
});
window.addEventListener('error', (event) => app.showError(`uncaught: ${event.message}`));
window.addEventListener('unhandledrejection', (event) => app.showError(`unhandled rejection: ${event.reason?.message ?? event.reason}`));
app.start();
