// main.js: the demo page's app object. It wires the modules together and owns the frame loop:
//
//   camera.js (source) --ImageBitmap + timestamp, transferred--> worker.js (wasm PoseDetector or PoseTracker)
//        --poses or tracks, saliency, stage ms--> renderer.js (frame + overlay), classes.js, pose3d.js, stats.js
//        and in track mode tracks.js (history, trajectories) and torus.js (paths on the torus)
//   params.js re-creates the worker's detector on every change; model.js (in the worker) fetches the
//   model once and keeps it in the Cache API; sw.js keeps the page itself for offline use;
//   calibrate.js (the calibration tool) has the worker validate its documents (ground.js: the grid).
//
// Modes: detect (every frame on its own) and track (the PoseTracker, fed each frame's timestamp from
// its source, made monotonic here). Track mode starts over, new tracks and an empty history, on a new
// source, a change of mode and a change of parameters (a new PoseTracker counts ids from 1 again;
// after a new source the same tracker's ids count on).
//
// At most one frame is in flight: while the worker is busy, new video frames are dropped; the next
// frame is submitted as soon as a result lands (or on the next animation frame). Every error (wasm
// exceptions, a bad model, camera and file failures, anything uncaught) is shown in #error and kept
// in window.__cascadePose.errors; nothing is swallowed.
//
// URL parameters: ?source=webcam|sample opens that source at start-up (the e2e tests use this);
// ?mode=track starts in track mode;
// ?model=URL another model file (default ../pkg/models/cascades-v3.bin, the package's); ?repeat=1
// processes an image file over and over (a still video, for timing); detector options by name
// (?minHeightPx=64&cascades=50, see params.js); ?saliency=1 shows the saliency map.
//
// Test hook, updated after every processed frame: window.__cascadePose = {framesProcessed, version,
// model: {url, bytes, fromCache}, classes (count), running (options), lastFrameSize, lastPoses
// ([{box, score, class, viewpoint, phase, keypoints}]), lastStageMs, lastSaliency ({width, height, cellPx,
// max}), lastDigest (FNV-1a of the saliency values), wasmMemoryBytes, selected ({index, class,
// scoresSum} or null; in track mode {index, id}), hovered (the name of the joint under the mouse, or
// null), errors, mode (the running one), trackLog (each processed frame's track ids since the last
// reset, the last TRACK_LOG_FRAMES), trajectories ({id: [[x, y], ...] foot points kept, oldest
// first}), torus (what the torus panel last drew: {tracks, samples, seamCrossings}), calibration
// (the tool's state: {active, points, valid, error, horizon, verticalVanishingPoint, gridLines,
// horizonSegment, document})}. In track mode lastPoses are the tracks, each with its id, age and
// velocity.

import { CalibrationTool } from './calibrate.js';
import { openImageFile, openVideoFile, openVideoUrl, openWebcam } from './camera.js';
import { ClassPanel } from './classes.js';
import { fnv1a32 } from './digest.js';
import { Params } from './params.js';
import { Pose3dView } from './pose3d.js';
import { Renderer } from './renderer.js';
import { Stats } from './stats.js';
import { TorusPanel } from './torus.js';
import { TrackHistory, TrajectoryLayer, trackColor } from './tracks.js';

/** The package's detector model, versioned by name (a published version is never rewritten). */
const DEFAULT_MODEL_URL = new URL('../pkg/models/cascades-v3.bin', import.meta.url).href;
/** The bundled sample clip, made at build time by scripts/make-sample.sh (not committed). */
const SAMPLE_URL = new URL('./sample/sample.webm', import.meta.url).href;
/** A selected person is followed to the next frame's box that overlaps theirs at least this much. */
const FOLLOW_MIN_IOU = 0.3;
/** Frames of track ids kept for the test hook. */
const TRACK_LOG_FRAMES = 200;
const MODES = ['detect', 'track'];

class App {
  constructor(dom, search) {
    this.dom = dom;
    this.search = search;
    this.params = new Params(dom.params, search);
    this.renderer = new Renderer(dom.frameCanvas, dom.overlayCanvas);
    this.classPanel = new ClassPanel(dom.classesCanvas, dom.classesCaption);
    this.pose3d = new Pose3dView(dom.pose3dCanvas);
    this.stats = new Stats(dom.statsTable, dom.fps);
    this.torusPanel = new TorusPanel(dom.torusCanvas, dom.torusCaption);
    this.history = new TrackHistory();
    this.trajectories = new TrajectoryLayer(this.history);
    this.calibrationRequests = new Map(); // id -> resolve of a 'calibrate' sent to the worker
    this.nextCalibrationId = 1;
    this.mode = 'detect'; // the mode asked for; activeMode is the one running in the worker
    this.activeMode = null;
    this.selectedId = null; // track mode: the id of the selected track, or null
    this.selectedTrack = null; // track mode: the selected track as last reported
    this.lastTimestampMs = -Infinity;
    this.generation = 0; // counts new sources and trackers: a frame sent before the last one is not tracked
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
      mode: null,
      trackLog: [],
      trajectories: {},
      torus: this.torusPanel.drawn,
      calibration: null,
    };
    this.calibration = new CalibrationTool(
      dom.calibration,
      (text) => this.#validateCalibration(text),
      () => {
        this.renderer.redraw();
        this.hook.calibration = this.calibration.state(); // with the horizon as drawn
      },
    );
    this.renderer.layers = [this.calibration, this.trajectories];
    this.renderer.colorOfId = trackColor;

    this.worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    this.worker.addEventListener('message', ({ data }) => this.#onWorkerMessage(data));
    this.worker.addEventListener('error', (event) => {
      // A worker that fails to load (a missing or broken pkg/) reports an ErrorEvent without a message.
      event.preventDefault();
      this.showError(event.message || 'the worker failed to start: is pkg/ built? (bash scripts/build-wasm.sh)');
    });
    this.worker.addEventListener('messageerror', () => this.showError('a message from the worker could not be read'));
    this.params.onChange(() => this.#configure());
  }

  /** (Re-)creates the worker's detector or tracker with the current parameters and mode. */
  #configure() {
    this.generation++;
    this.worker.postMessage({ type: 'configure', options: this.params.options, mode: this.mode });
  }

  /** Asks the worker's core whether `text` is a valid calibration document (see calibrate.js). */
  #validateCalibration(text) {
    const id = this.nextCalibrationId++;
    return new Promise((resolve) => {
      this.calibrationRequests.set(id, resolve);
      this.worker.postMessage({ type: 'calibrate', id, text });
    });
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
    const mode = search.get('mode') ?? 'detect';
    if (MODES.includes(mode)) this.mode = mode;
    else this.showError(`unknown ?mode=${mode}: the modes are ${MODES.join(' and ')}`);
    for (const radio of dom.modeRadios) {
      radio.checked = radio.value === this.mode;
      radio.addEventListener('change', () => {
        if (!radio.checked) return;
        this.mode = radio.value;
        this.#configure();
      });
    }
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
      if (this.calibration.active) this.calibration.click(x, y);
      else this.#select(this.renderer.personAt(x, y));
    });
  }

  /** Selects person `index` of the last frame (-1: nobody) and fills the panels. */
  #select(index) {
    const poses = this.renderer.last?.poses ?? [];
    const pose = poses[index];
    this.renderer.selected = pose ? index : -1;
    this.selectedBox = pose ? pose.box : null;
    this.selectedId = pose?.id ?? null;
    this.#showSelected(pose ?? null);
    this.renderer.redraw();
  }

  #showSelected(pose) {
    if (this.activeMode === 'track') {
      // A selected track missed in this frame (coasting) shows its last pose.
      if (pose) this.selectedTrack = pose;
      const shown = pose ?? (this.selectedId !== null ? this.selectedTrack : null);
      this.pose3d.show(shown);
      this.hook.selected = shown ? { index: this.renderer.selected, id: shown.id } : null;
      this.trajectories.selectedId = this.selectedId;
      this.#drawTorus();
    } else if (pose) {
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
      this.generation++;
      this.#resetTracks();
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
    const frame = { id: this.nextFrameId++, source, generation: this.generation, startedAt: performance.now(), captureMs: 0 };
    this.inFlight = frame;
    const grabbing = source.grab();
    // The tracker takes no step back in time: a source's clock is monotonic, and this makes sure.
    const timestampMs = Math.max(source.frameTimeMs, this.lastTimestampMs);
    this.lastTimestampMs = timestampMs;
    grabbing.then(
      (bitmap) => {
        frame.captureMs = performance.now() - frame.startedAt;
        this.worker.postMessage({ type: 'frame', id: frame.id, bitmap, timestampMs }, [bitmap]);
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
        this.#configure();
        break;
      }
      case 'configured': {
        this.detectorAlive = true;
        this.dirty = true;
        this.clearError('params', 'frame');
        this.#setMode(message.mode);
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
      case 'calibration': {
        const resolve = this.calibrationRequests.get(message.id);
        this.calibrationRequests.delete(message.id);
        resolve?.(message);
        break;
      }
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

  #onResult({ id, mode, timestampMs, bitmap, width, height, poses, saliency, stageMs, wasmMemoryBytes }) {
    const frame = this.inFlight;
    this.inFlight = null;
    try {
      const t0 = performance.now();
      const tracking = mode === 'track';
      // A frame sent before the last new source or tracker is drawn but not tracked.
      if (tracking && frame?.id === id && frame.generation === this.generation) {
        this.history.add(poses, timestampMs);
        this.hook.trackLog.push(poses.map((p) => p.id));
        if (this.hook.trackLog.length > TRACK_LOG_FRAMES) this.hook.trackLog.shift();
        this.hook.trajectories = this.history.footPoints();
      }
      if (tracking) this.#followId(poses);
      else this.#follow(poses);
      this.calibration.setFrameSize({ width, height });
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
        lastPoses: tracking
          ? poses.map(({ id, box, score, viewpoint, phase, keypoints, age, velocity }) => ({ id, box, score, viewpoint, phase, keypoints, age, velocity }))
          : poses.map(({ box, score, class: c, viewpoint, phase, keypoints }) => ({ box, score, class: c, viewpoint, phase, keypoints })),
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

  /** Switches the page to the mode the worker now runs (after every 'configured': a fresh start). */
  #setMode(mode) {
    this.activeMode = mode;
    this.hook.mode = mode;
    const tracking = mode === 'track';
    this.dom.classesSection.hidden = tracking;
    this.dom.torusSection.hidden = !tracking;
    this.trajectories.enabled = tracking;
    this.#resetTracks();
    this.selectedBox = null;
    this.renderer.selected = -1;
    this.#showSelected(null);
  }

  /** Forgets the tracks' history (a new source, mode or tracker). */
  #resetTracks() {
    this.history.clear();
    this.selectedId = null;
    this.selectedTrack = null;
    this.trajectories.selectedId = null;
    this.lastTimestampMs = -Infinity;
    Object.assign(this.hook, { trackLog: [], trajectories: {} });
    this.#drawTorus();
    this.renderer.redraw();
  }

  #drawTorus() {
    this.torusPanel.draw(this.history.entries(), this.selectedId, trackColor);
    this.hook.torus = this.torusPanel.drawn;
  }

  /** Track mode: keeps the selection on the selected id while the track lasts. */
  #followId(tracks) {
    const i = this.selectedId === null ? -1 : tracks.findIndex((t) => t.id === this.selectedId);
    this.renderer.selected = i;
    // A track coasting through a missed frame is not reported; its history keeps the selection.
    if (i < 0 && this.selectedId !== null && !this.history.tracks.has(this.selectedId)) this.selectedId = null;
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
    modeRadios: [...document.querySelectorAll('input[name="mode"]')],
    classesSection: $('#classes-section'),
    torusSection: $('#torus-section'),
    torusCanvas: $('#torus'),
    torusCaption: $('#torus-caption'),
    calibration: {
      panel: $('#calibration'),
      toggle: $('#calibrate'),
      kinds: [...document.querySelectorAll('input[name="calib-kind"]')],
      headHeight: $('#calib-head-height'),
      clear: $('#calib-clear'),
      download: $('#calib-download'),
      rows: $('#calib-points tbody'),
      status: $('#calib-status'),
    },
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
