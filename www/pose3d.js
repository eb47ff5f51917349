// pose3d.js: a small 3D view of a pose's keypoints3D, drawn with canvas 2D (orthographic
// projection; no WebGL). It starts from the detected viewpoint, so it looks like the person in the
// frame; dragging with the mouse turns it (horizontal: around the vertical axis, vertical: tilt).
//
// Keypoints are body-centred metres, Z up, the person facing +Y at θ = 0 (src/geometry/camera.rs).
// A camera at azimuth a looks along (sin a, -cos a, 0); its right is (-cos a, -sin a, 0).

const BACKGROUND = '#222';
/** Radians of turn per pixel dragged. */
const TURN_PER_PX = 0.01;
const MAX_TILT_RAD = 1.4;

export class Pose3dView {
  /** @param {HTMLCanvasElement} canvas */
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.edges = [];
    this.yaw = 0; // added to the pose's viewpoint
    this.tilt = 0.25; // radians looking down
    this.pose = null;
    let drag = null;
    canvas.addEventListener('pointerdown', (e) => {
      drag = { x: e.clientX, y: e.clientY };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.yaw -= (e.clientX - drag.x) * TURN_PER_PX;
      this.tilt = Math.max(-MAX_TILT_RAD, Math.min(MAX_TILT_RAD, this.tilt + (e.clientY - drag.y) * TURN_PER_PX));
      drag = { x: e.clientX, y: e.clientY };
      this.draw();
    });
    const end = () => (drag = null);
    canvas.addEventListener('pointerup', end);
    canvas.addEventListener('pointercancel', end);
    this.draw();
  }

  setSkeleton(flatEdges) {
    this.edges = [];
    for (let i = 0; i + 1 < flatEdges.length; i += 2) this.edges.push([flatEdges[i], flatEdges[i + 1]]);
  }

  /** Shows `pose` (or nothing for null). */
  show(pose) {
    this.pose = pose;
    this.draw();
  }

  draw() {
    const { ctx, canvas } = this;
    const [w, h] = [canvas.width, canvas.height];
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, w, h);
    const pose = this.pose;
    if (!pose) return;
    const a = pose.viewpoint + this.yaw;
    const [right, look] = [[-Math.cos(a), -Math.sin(a)], [Math.sin(a), -Math.cos(a)]];
    const [ct, st] = [Math.cos(this.tilt), Math.sin(this.tilt)];
    const pts = pose.keypoints3D.map(({ x, y, z }) => {
      const u = x * right[0] + y * right[1];
      const depth = x * look[0] + y * look[1];
      // Tilting the camera down: up on screen mixes height and depth.
      return { u, v: z * ct + depth * st, depth: depth * ct - z * st };
    });
    // Fit the body (about 1.8 m) into the canvas, centred on its middle height.
    const scale = (0.8 * h) / 2.0;
    const [ox, oy] = [w / 2, h / 2];
    const mid = pts.reduce((s, p) => s + p.v, 0) / Math.max(1, pts.length);
    const screen = (p) => [ox + p.u * scale, oy - (p.v - mid) * scale];
    // The ground under the feet, as a reference.
    ctx.strokeStyle = '#555';
    ctx.lineWidth = 1;
    ctx.beginPath();
    const g = Math.min(...pose.keypoints3D.map((k) => k.z));
    for (let i = 0; i <= 32; i++) {
      const t = (i / 32) * 2 * Math.PI;
      const [x, y] = [0.5 * Math.cos(t), 0.5 * Math.sin(t)];
      const p = { u: x * right[0] + y * right[1], v: g * ct + (x * look[0] + y * look[1]) * st };
      const [sx, sy] = screen(p);
      if (i === 0) ctx.moveTo(sx, sy);
      else ctx.lineTo(sx, sy);
    }
    ctx.stroke();
    // Bones, far ones first and dimmer.
    const bones = this.edges.map(([i, j]) => ({ i, j, depth: (pts[i].depth + pts[j].depth) / 2 })).sort((p, q) => q.depth - p.depth);
    ctx.lineCap = 'round';
    for (const { i, j, depth } of bones) {
      const left = /left/.test(pose.keypoints3D[i].name) || /left/.test(pose.keypoints3D[j].name);
      ctx.strokeStyle = left ? '#4dd0e1' : /right/.test(pose.keypoints3D[j].name) ? '#ff8a65' : '#eee';
      ctx.globalAlpha = depth > 0 ? 0.55 : 1;
      ctx.lineWidth = 3;
      const [x0, y0] = screen(pts[i]);
      const [x1, y1] = screen(pts[j]);
      ctx.beginPath();
      ctx.moveTo(x0, y0);
      ctx.lineTo(x1, y1);
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
    ctx.fillStyle = '#ccc';
    ctx.font = '10px system-ui, sans-serif';
    ctx.fillText('drag to turn; cyan = left', 4, h - 4);
  }
}
