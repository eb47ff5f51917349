// ground.js: the ground plane's drawing geometry for the calibration tool, as pure functions: the
// worker projects a metric grid with the wasm Calibration's groundToImage (H_g), the page clips the
// horizon to the frame. Lines are homogeneous (a, b, c): a x + b y + c = 0 for their pixels.
//
// A homography sends the ground's far side of the horizon (points behind the camera) to the image's
// far side of the horizon too: for a ground point p, horizon · H_g p has the sign of p's depth. So a
// projected point on the other side of the horizon from the document's own ground pixels is behind
// the camera, and breaks a grid line instead of being drawn mirrored above the horizon.

/** The most grid lines each way. */
export const MAX_GRID_LINES = 16;
/** Points along each grid line (a homography bends nothing, but lines are cut at the horizon). */
const SAMPLES_PER_LINE = 40;
/** Projected points farther than this many frame sizes outside the frame break a line (near the horizon, points run off far). */
const FAR_OUTSIDE = 2;

/** A round step, 1, 2 or 5 x 10^k metres, that gives at most `maxLines` lines over `extentM` metres. */
export function gridStep(extentM, maxLines = MAX_GRID_LINES) {
  const raw = Math.max(extentM, 1e-3) / Math.max(1, maxLines - 2);
  const power = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * power >= raw) return m * power;
  return 10 * power;
}

/** The signed value of line `l` at pixel `p`. */
export function sideOf(l, [x, y]) {
  return l[0] * x + l[1] * y + l[2];
}

/**
 * The metric grid over the document's world points (ground and head pairs' X, Y), one step wider
 * each way, projected by `project(X, Y) -> [x, y] | undefined`: polylines, each a flat array
 * [x0, y0, x1, y1, ...] in frame pixels, cut where they cross the horizon or run far off the frame.
 * Returns {stepM, lines}.
 */
export function groundGrid(project, doc, horizon) {
  const world = [...doc.ground, ...(doc.heads ?? [])].map((p) => p.world);
  const side = Math.sign(doc.ground.reduce((s, p) => s + sideOf(horizon, p.image), 0)) || 1;
  const [w, h] = [doc.image.width, doc.image.height];
  const xs = world.map((p) => p[0]);
  const ys = world.map((p) => p[1]);
  const stepM = gridStep(Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys)));
  const lo = (v) => (Math.floor(Math.min(...v) / stepM) - 1) * stepM;
  const hi = (v) => (Math.ceil(Math.max(...v) / stepM) + 1) * stepM;
  const [x0, x1, y0, y1] = [lo(xs), hi(xs), lo(ys), hi(ys)];
  const visible = (p) =>
    p !== undefined && Math.sign(sideOf(horizon, p)) === side && p[0] > -FAR_OUTSIDE * w && p[0] < (1 + FAR_OUTSIDE) * w && p[1] > -FAR_OUTSIDE * h && p[1] < (1 + FAR_OUTSIDE) * h;
  const lines = [];
  const trace = (at) => {
    let line = [];
    for (let i = 0; i <= SAMPLES_PER_LINE; i++) {
      const p = at(i / SAMPLES_PER_LINE);
      if (visible(p)) {
        line.push(p[0], p[1]);
      } else {
        if (line.length >= 4) lines.push(line);
        line = [];
      }
    }
    if (line.length >= 4) lines.push(line);
  };
  // Round to the step so that 0.1 + 0.2 style sums do not add a line or miss one.
  const count = (a, b) => Math.round((b - a) / stepM);
  for (let k = 0; k <= count(x0, x1); k++) {
    const x = x0 + k * stepM;
    trace((t) => project(x, y0 + t * (y1 - y0)));
  }
  for (let k = 0; k <= count(y0, y1); k++) {
    const y = y0 + k * stepM;
    trace((t) => project(x0 + t * (x1 - x0), y));
  }
  return { stepM, lines };
}

/** The part of line `l` inside the w x h frame, [[x0, y0], [x1, y1]], or null if it misses it. */
export function lineInFrame(l, w, h) {
  const [a, b, c] = l;
  const points = [];
  const add = (x, y) => {
    const eps = 1e-6 * Math.max(w, h);
    if (x >= -eps && x <= w + eps && y >= -eps && y <= h + eps) points.push([x, y]);
  };
  if (Math.abs(b) > 1e-12) {
    add(0, -c / b);
    add(w, -(a * w + c) / b);
  }
  if (Math.abs(a) > 1e-12) {
    add(-c / a, 0);
    add(-(b * h + c) / a, h);
  }
  let best = null;
  let bestD = 0;
  for (const p of points) {
    for (const q of points) {
      const d = Math.hypot(p[0] - q[0], p[1] - q[1]);
      if (d > bestD) [best, bestD] = [[p, q], d];
    }
  }
  return best;
}
