// stats.js: milliseconds per frame for every stage of the pipeline, and frames per second.
//
// Stages, in pipeline order (main = main thread, worker = worker.js, wasm = PoseDetector.stageMs()):
//   capture     main    createImageBitmap of the source's frame
//   upload      worker  drawImage onto the OffscreenCanvas and getImageData
//   gray ...    wasm    whatever stages d.stageMs() reports (gray, pyramid, histograms, cascades,
//                       peaks), as the wasm measures them; listed as they come, so the demo follows
//                       the library
//   detect      worker  performance.now() around d.detect(imageData), or in track mode
//                       t.update(imageData, timestampMs) (the wasm's stages + the copy into wasm
//                       memory + tracking + building the poses for JS)
//   render      main    drawing the frame, the overlay and the panels
//   frame       main    capture start to render end (includes the postMessage hops)
// The table shows the last value and an exponential moving average; fps counts the frames rendered in
// the last FPS_WINDOW_MS.

/** Labels of the stages the demo itself measures; a wasm stage is labelled by its key. */
const JS_STAGE_LABELS = {
  capture: 'capture (main)',
  upload: 'upload (worker)',
  detect: 'detect() call (worker)',
  render: 'render (main)',
  frame: 'whole frame (main)',
};
/** Labels of wasm stages whose key alone would not say enough. */
const WASM_LABELS = { cascades: 'cascades: the scan (wasm)', peaks: 'peaks and poses (wasm)' };

/** Weight of the newest frame in the moving average (about the last 10 frames). */
const AVERAGE_WEIGHT = 0.1;

/** Frames per second are counted over this window. */
const FPS_WINDOW_MS = 1000;

/** The DOM is rewritten at most this often, so the stats don't cost what they measure. */
const DISPLAY_INTERVAL_MS = 250;

export class Stats {
  /**
   * @param {HTMLTableElement} table gets one row per stage, in the order stages first appear
   * @param {HTMLElement} fpsElement
   */
  constructor(table, fpsElement) {
    this.body = table.tBodies[0] ?? table.createTBody();
    this.body.replaceChildren();
    this.fpsElement = fpsElement;
    this.rows = new Map(); // stage key -> {last, mean, lastCell, meanCell}
    this.frameTimes = [];
    this.lastDisplay = -Infinity;
  }

  /**
   * Records one rendered frame at time `now` (performance.now()).
   * @param {Record<string, number>} stageMs ms per stage, keys in pipeline order
   */
  record(stageMs, now = performance.now()) {
    for (const [key, ms] of Object.entries(stageMs)) {
      if (typeof ms !== 'number' || !Number.isFinite(ms)) continue;
      const row = this.rows.get(key) ?? this.#addRow(key);
      row.mean = row.last === undefined ? ms : row.mean + AVERAGE_WEIGHT * (ms - row.mean);
      row.last = ms;
    }
    this.frameTimes.push(now);
    while (this.frameTimes[0] <= now - FPS_WINDOW_MS) this.frameTimes.shift();
    if (now - this.lastDisplay >= DISPLAY_INTERVAL_MS) {
      this.lastDisplay = now;
      this.#display();
    }
  }

  /** Frames rendered per second, over the last FPS_WINDOW_MS. */
  get fps() {
    return this.frameTimes.length * (1000 / FPS_WINDOW_MS);
  }

  #addRow(key) {
    const tr = this.body.insertRow();
    tr.dataset.stage = key;
    tr.insertCell().textContent = JS_STAGE_LABELS[key] ?? WASM_LABELS[key] ?? `${key} (wasm)`;
    const row = { last: undefined, mean: undefined, lastCell: tr.insertCell(), meanCell: tr.insertCell() };
    row.lastCell.className = 'last';
    row.meanCell.className = 'mean';
    this.rows.set(key, row);
    return row;
  }

  #display() {
    for (const row of this.rows.values()) {
      row.lastCell.textContent = row.last.toFixed(2);
      row.meanCell.textContent = row.mean.toFixed(2);
    }
    this.fpsElement.textContent = this.fps.toFixed(1);
  }
}
