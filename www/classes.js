// classes.js: the class distribution of the selected person as a views x phases heat map: the
// pose-viewpoint torus unrolled, one row per viewpoint θ and one column per gait phase µ, each cell
// coloured by the person's classScores for that class relative to the highest one (so the shape of
// the distribution shows whatever its peak). The winning class is outlined.

import { heat } from './renderer.js';

const MARGIN_LEFT = 44;
const MARGIN_TOP = 18;
const BACKGROUND = '#222';

export class ClassPanel {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {HTMLElement} caption gets a one-line description of what is shown
   */
  constructor(canvas, caption) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.caption = caption;
    this.classes = null; // PoseDetector.classes()
    this.clear();
  }

  /** The model's classes (PoseDetector.classes()): the layout of the map. */
  setClasses(classes) {
    this.classes = classes;
  }

  /** Empties the map: nobody selected. */
  clear(message = 'click a person to see their class distribution') {
    const { ctx, canvas } = this;
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    this.caption.textContent = message;
  }

  /** Draws `pose.classScores` laid out as views x phases. */
  show(pose) {
    const c = this.classes;
    if (!c || pose.classScores.length !== c.classes.length) {
      this.clear(`the model has ${c?.classes.length ?? 0} classes but the pose has ${pose.classScores.length} scores`);
      return;
    }
    const { ctx, canvas } = this;
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    const cw = (canvas.width - MARGIN_LEFT) / c.phases;
    const ch = (canvas.height - MARGIN_TOP) / c.views;
    let peak = 0;
    for (const s of pose.classScores) peak = Math.max(peak, s);
    for (const [k, cls] of c.classes.entries()) {
      const v = peak > 0 ? pose.classScores[k] / peak : 0;
      const [r, g, b] = heat(v);
      ctx.fillStyle = `rgb(${r}, ${g}, ${b})`;
      ctx.fillRect(MARGIN_LEFT + cls.phaseIndex * cw, MARGIN_TOP + cls.viewIndex * ch, cw - 1, ch - 1);
    }
    const win = c.classes[pose.class];
    if (win) {
      ctx.strokeStyle = 'white';
      ctx.lineWidth = 2;
      ctx.strokeRect(MARGIN_LEFT + win.phaseIndex * cw + 1, MARGIN_TOP + win.viewIndex * ch + 1, cw - 3, ch - 3);
    }
    // Axis labels: θ of each row, µ of every other column.
    ctx.fillStyle = '#ccc';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textBaseline = 'middle';
    ctx.textAlign = 'right';
    for (let v = 0; v < c.views; v++) {
      const cls = c.classes[v * c.phases];
      if (c.grid && cls) ctx.fillText(`${Math.round((cls.viewpoint * 180) / Math.PI)}°`, MARGIN_LEFT - 4, MARGIN_TOP + (v + 0.5) * ch);
    }
    ctx.textAlign = 'center';
    ctx.textBaseline = 'bottom';
    for (let p = 0; p < c.phases; p += 2) {
      const cls = c.classes[p];
      if (c.grid && cls) ctx.fillText(`µ ${cls.phase.toFixed(2)}`, MARGIN_LEFT + (p + 0.5) * cw, MARGIN_TOP - 3);
    }
    const share = pose.classScores[pose.class] ?? 0;
    this.caption.textContent = `${c.views} views (rows, θ) x ${c.phases} phases (columns, µ); class ${pose.class} has ${(100 * share).toFixed(0)} % of the votes`;
  }
}
