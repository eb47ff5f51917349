// renderer.js: draws a frame and what the detector found in it.
//
// Two canvases stacked at the same size: #frame holds the video frame, #overlay everything drawn
// over it (so drawings can be checked or screenshotted on their own). Both have the frame's size in
// pixels and are scaled together by CSS, so overlay coordinates are frame pixels.
//
// On the overlay, per person: the body box, the skeleton (the library's skeletonEdges; each bone as
// sure as its less sure joint), the joints, a viewpoint arrow on an ellipse at the feet (the way the
// person faces, seen from the camera: θ = 0 faces the camera, θ = π/2 shows the left side, so the
// person faces image-left), and the score. The selected person is drawn thicker, in yellow. Under
// them, if shown, the saliency map (each cell's peak saliency as a translucent heat colour), then the
// layers (objects with draw(ctx, width, height): the calibration tool's points, grid and horizon,
// track mode's trajectories); over them, the name of the joint under the mouse.
//
// A tracked person (track mode: the pose has an `id`) is drawn in the colour of its id, thicker when
// selected, and labelled with the id.

/** Person colours, cycled by rank; the selected person is drawn in SELECTED_COLOR. */
const COLORS = ['#4dd0e1', '#ff8a65', '#aed581', '#ba68c8', '#4fc3f7', '#f06292', '#90a4ae', '#dce775'];
const SELECTED_COLOR = '#ffeb3b';
/** Joints less sure than this are not drawn, nor the bones that end in them. */
const MIN_JOINT_SCORE = 0.02;
/** How near (frame px) the mouse must be to a joint for its name to show. */
export const HOVER_RADIUS_PX = 10;
/** Saliency below this is left transparent, so the frame stays visible where nothing votes. */
const MIN_SHOWN_SALIENCY = 0.05;

export class Renderer {
  /**
   * @param {HTMLCanvasElement} frameCanvas
   * @param {HTMLCanvasElement} overlayCanvas
   */
  constructor(frameCanvas, overlayCanvas) {
    this.frameCanvas = frameCanvas;
    this.overlayCanvas = overlayCanvas;
    this.frameCtx = frameCanvas.getContext('2d');
    this.overlayCtx = overlayCanvas.getContext('2d');
    this.edges = []; // [[a, b], ...] keypoint index pairs
    this.showSaliency = false;
    this.selected = -1; // index into the last poses, -1 for none
    this.hover = null; // {x, y} in frame px, or null
    this.last = null; // {poses, saliency} of the last frame drawn
    this.layers = []; // drawn between the saliency map and the people
    this.colorOfId = () => SELECTED_COLOR; // the colour of a track id (track mode)
    this.saliencyCanvas = new OffscreenCanvas(1, 1);
  }

  /** The skeleton's bones from PoseDetector.skeletonEdges() (flat index pairs). */
  setSkeleton(flatEdges) {
    this.edges = [];
    for (let i = 0; i + 1 < flatEdges.length; i += 2) this.edges.push([flatEdges[i], flatEdges[i + 1]]);
  }

  /** Draws `bitmap` (not closed here) and what was found in it. */
  draw(bitmap, poses, saliency) {
    this.#resize(bitmap.width, bitmap.height);
    this.frameCtx.drawImage(bitmap, 0, 0);
    this.last = { poses, saliency };
    this.redraw();
  }

  /** Draws the overlay of the last frame again (after a selection, hover or display change). */
  redraw() {
    const ctx = this.overlayCtx;
    ctx.clearRect(0, 0, this.overlayCanvas.width, this.overlayCanvas.height);
    if (!this.last) return;
    const { poses, saliency } = this.last;
    if (this.showSaliency) this.#drawSaliency(saliency);
    for (const layer of this.layers) layer.draw(ctx, this.overlayCanvas.width, this.overlayCanvas.height);
    poses.forEach((pose, i) => {
      const color = pose.id !== undefined ? this.colorOfId(pose.id) : i === this.selected ? SELECTED_COLOR : COLORS[i % COLORS.length];
      this.#drawPose(pose, color, i === this.selected);
    });
    this.#drawHover(poses);
  }

  /** The index of the person at frame pixel (x, y): the smallest box holding it, or -1. */
  personAt(x, y) {
    let best = -1;
    let bestArea = Infinity;
    (this.last?.poses ?? []).forEach((p, i) => {
      const [x1, y1, x2, y2] = p.box;
      const area = (x2 - x1) * (y2 - y1);
      if (x >= x1 && x <= x2 && y >= y1 && y <= y2 && area < bestArea) [best, bestArea] = [i, area];
    });
    return best;
  }

  /** The joint nearest frame pixel (x, y) within HOVER_RADIUS_PX: {pose, keypoint} or null. */
  jointAt(x, y) {
    let best = null;
    let bestD = HOVER_RADIUS_PX;
    for (const [pose, p] of (this.last?.poses ?? []).entries()) {
      for (const k of p.keypoints) {
        const d = Math.hypot(k.x - x, k.y - y);
        if (k.score >= MIN_JOINT_SCORE && d <= bestD) [best, bestD] = [{ pose, keypoint: k }, d];
      }
    }
    return best;
  }

  #resize(width, height) {
    for (const canvas of [this.frameCanvas, this.overlayCanvas]) {
      // Assigning the size clears a canvas, so only do it when it changes.
      if (canvas.width !== width) canvas.width = width;
      if (canvas.height !== height) canvas.height = height;
    }
  }

  #drawSaliency({ width, height, cellPx, values }) {
    if (width === 0 || height === 0) return;
    const c = this.saliencyCanvas;
    if (c.width !== width || c.height !== height) [c.width, c.height] = [width, height];
    const cctx = c.getContext('2d');
    const image = cctx.createImageData(width, height);
    for (let i = 0; i < values.length; i++) {
      const v = values[i];
      if (!(v >= MIN_SHOWN_SALIENCY)) continue;
      const [r, g, b] = heat(v);
      image.data.set([r, g, b, Math.round(90 + 140 * v)], 4 * i);
    }
    cctx.putImageData(image, 0, 0);
    const ctx = this.overlayCtx;
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(c, 0, 0, width * cellPx, height * cellPx);
  }

  #drawPose(pose, color, selected) {
    const ctx = this.overlayCtx;
    const [x1, y1, x2, y2] = pose.box;
    const k = pose.keypoints;
    ctx.save();
    ctx.strokeStyle = color;
    ctx.fillStyle = color;
    ctx.lineWidth = selected ? 3 : 2;
    ctx.strokeRect(x1, y1, x2 - x1, y2 - y1);
    // The skeleton.
    ctx.lineWidth = selected ? 3 : 2;
    ctx.lineCap = 'round';
    for (const [a, b] of this.edges) {
      const s = Math.min(k[a].score, k[b].score);
      if (!(s >= MIN_JOINT_SCORE)) continue;
      ctx.globalAlpha = 0.35 + 0.65 * Math.min(1, s / pose.score);
      ctx.beginPath();
      ctx.moveTo(k[a].x, k[a].y);
      ctx.lineTo(k[b].x, k[b].y);
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
    for (const j of k) {
      if (!(j.score >= MIN_JOINT_SCORE)) continue;
      ctx.beginPath();
      ctx.arc(j.x, j.y, selected ? 3 : 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
    // The viewpoint arrow on the ground at the feet: facing = (-sin θ, cos θ) in (image x, towards the camera).
    const h = y2 - y1;
    const [cx, cy, rx, ry] = [(x1 + x2) / 2, y2, 0.3 * h, 0.08 * h];
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.ellipse(cx, cy, rx, ry, 0, 0, 2 * Math.PI);
    ctx.globalAlpha = 0.6;
    ctx.stroke();
    ctx.globalAlpha = 1;
    const [dx, dy] = [-Math.sin(pose.viewpoint) * rx, Math.cos(pose.viewpoint) * ry];
    arrow(ctx, cx, cy, cx + dx, cy + dy, Math.max(5, 0.06 * h));
    // The score above the box.
    ctx.font = `${selected ? 'bold ' : ''}12px system-ui, sans-serif`;
    ctx.textBaseline = 'bottom';
    const id = pose.id !== undefined ? `#${pose.id} · ` : '';
    const label = `${id}${pose.score.toFixed(2)} · θ ${Math.round((pose.viewpoint * 180) / Math.PI)}° · µ ${pose.phase.toFixed(2)}`;
    ctx.fillText(label, x1, Math.max(12, y1 - 2));
    ctx.restore();
  }

  #drawHover(poses) {
    if (!this.hover || poses.length === 0) return;
    const hit = this.jointAt(this.hover.x, this.hover.y);
    if (!hit) return;
    const ctx = this.overlayCtx;
    const { keypoint } = hit;
    const text = `${keypoint.name} (${keypoint.score.toFixed(2)})`;
    ctx.save();
    ctx.font = '12px system-ui, sans-serif';
    const w = ctx.measureText(text).width + 8;
    const x = Math.min(keypoint.x + 8, this.overlayCanvas.width - w);
    const y = Math.max(keypoint.y - 22, 0);
    ctx.fillStyle = 'rgba(0, 0, 0, 0.75)';
    ctx.fillRect(x, y, w, 18);
    ctx.fillStyle = 'white';
    ctx.textBaseline = 'middle';
    ctx.fillText(text, x + 4, y + 9);
    ctx.beginPath();
    ctx.arc(keypoint.x, keypoint.y, 5, 0, 2 * Math.PI);
    ctx.strokeStyle = 'white';
    ctx.lineWidth = 2;
    ctx.stroke();
    ctx.restore();
  }
}

/** A line from (x0, y0) to (x1, y1) with a head of `size` px. */
function arrow(ctx, x0, y0, x1, y1, size) {
  const a = Math.atan2(y1 - y0, x1 - x0);
  ctx.beginPath();
  ctx.moveTo(x0, y0);
  ctx.lineTo(x1, y1);
  ctx.stroke();
  ctx.beginPath();
  ctx.moveTo(x1, y1);
  ctx.lineTo(x1 - size * Math.cos(a - 0.5), y1 - size * Math.sin(a - 0.5));
  ctx.lineTo(x1 - size * Math.cos(a + 0.5), y1 - size * Math.sin(a + 0.5));
  ctx.closePath();
  ctx.fill();
}

/** A heat colour for v in [0, 1]: dark blue, through red, to yellow. */
export function heat(v) {
  const t = Math.max(0, Math.min(1, v));
  return [Math.round(255 * Math.min(1, 2 * t)), Math.round(255 * Math.max(0, 2 * t - 1)), Math.round(160 * (1 - t))];
}
