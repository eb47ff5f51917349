// torus.js: track mode's panel of each person's path on the pose-viewpoint torus, unrolled: the
// gait phase µ in [0, 1) across, the viewpoint θ in [0°, 360°) down (the rows and columns of the
// class heat map, classes.js). Each remembered track's recent (θ, µ) samples are a path in the
// track's colour, fading with age, the newest a dot; the selected track's is drawn thicker, on top.
//
// Both axes wrap: a step from µ 0.95 to 0.05 is the short way round, +0.1, not -0.9. Each step is
// drawn as the shortest move on the torus, once in place and once shifted by a period in every
// direction it leaves the square through, so that it runs out at one seam and in at the other;
// the plot is clipped to the square.

const BACKGROUND = '#222';
const MARGIN_LEFT = 36;
const MARGIN_TOP = 16;
const MARGIN_RIGHT = 6;
const MARGIN_BOTTOM = 6;
const TWO_PI = 2 * Math.PI;
/** Reference lines: the model's 8 x 8 class grid. */
const GRID = 8;
const OLDEST_ALPHA = 0.15;

/** `v` wrapped into [0, period). */
export function wrap(v, period) {
  return ((v % period) + period) % period;
}

/** The shortest signed step from `a` to `b` on a circle of `period`, in [-period / 2, period / 2). */
export function shortestStep(a, b, period) {
  return wrap(b - a + period / 2, period) - period / 2;
}

export class TorusPanel {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {HTMLElement} caption
   */
  constructor(canvas, caption) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.caption = caption;
    /** What the last draw() drew: {tracks, samples, seamCrossings}. */
    this.drawn = { tracks: 0, samples: 0, seamCrossings: 0 };
    this.draw([], null, () => '#fff');
  }

  /**
   * Draws the paths of `entries` ([[id, samples], ...] of TrackHistory), `selectedId`'s on top.
   * @param {(id: number) => string} colorOf
   */
  draw(entries, selectedId, colorOf) {
    const { ctx, canvas } = this;
    const [w, h] = [canvas.width, canvas.height];
    const plot = { x: MARGIN_LEFT, y: MARGIN_TOP, w: w - MARGIN_LEFT - MARGIN_RIGHT, h: h - MARGIN_TOP - MARGIN_BOTTOM };
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, w, h);
    this.#drawAxes(plot);
    const toPx = (mu, theta) => [plot.x + mu * plot.w, plot.y + (theta / TWO_PI) * plot.h];
    ctx.save();
    ctx.beginPath();
    ctx.rect(plot.x, plot.y, plot.w, plot.h);
    ctx.clip();
    ctx.lineCap = 'round';
    const ordered = [...entries].sort(([a], [b]) => (a === selectedId) - (b === selectedId));
    let samplesDrawn = 0;
    let seamCrossings = 0;
    for (const [id, samples] of ordered) {
      const selected = id === selectedId;
      ctx.strokeStyle = ctx.fillStyle = colorOf(id);
      ctx.lineWidth = selected ? 3 : 1.5;
      const dim = selectedId === null || selected ? 1 : 0.6;
      for (let i = 1; i < samples.length; i++) {
        const mu0 = wrap(samples[i - 1].mu, 1);
        const th0 = wrap(samples[i - 1].theta, TWO_PI);
        const mu1 = mu0 + shortestStep(mu0, samples[i].mu, 1);
        const th1 = th0 + shortestStep(th0, samples[i].theta, TWO_PI);
        ctx.globalAlpha = dim * (OLDEST_ALPHA + (1 - OLDEST_ALPHA) * (i / (samples.length - 1)));
        // The periods to shift by: none, and the one of each seam the step leaves through.
        const sx = mu1 >= 1 ? [0, -1] : mu1 < 0 ? [0, 1] : [0];
        const sy = th1 >= TWO_PI ? [0, -1] : th1 < 0 ? [0, 1] : [0];
        if (sx.length > 1 || sy.length > 1) seamCrossings++;
        for (const dx of sx) {
          for (const dy of sy) {
            ctx.beginPath();
            ctx.moveTo(...toPx(mu0 + dx, th0 + dy * TWO_PI));
            ctx.lineTo(...toPx(mu1 + dx, th1 + dy * TWO_PI));
            ctx.stroke();
          }
        }
      }
      const last = samples.at(-1);
      if (last) {
        ctx.globalAlpha = dim;
        ctx.beginPath();
        ctx.arc(...toPx(wrap(last.mu, 1), wrap(last.theta, TWO_PI)), selected ? 5 : 3.5, 0, TWO_PI);
        ctx.fill();
        samplesDrawn += samples.length;
      }
    }
    ctx.restore();
    this.drawn = { tracks: entries.length, samples: samplesDrawn, seamCrossings };
    const sel = entries.find(([id]) => id === selectedId);
    const now = sel?.[1].at(-1);
    this.caption.textContent =
      entries.length === 0
        ? 'no tracks yet'
        : now
          ? `track ${selectedId}: θ ${Math.round((wrap(now.theta, TWO_PI) * 180) / Math.PI)}°, µ ${wrap(now.mu, 1).toFixed(2)}; ${entries.length} tracks`
          : `${entries.length} tracks; click a person to follow one`;
  }

  #drawAxes(plot) {
    const { ctx } = this;
    ctx.save();
    ctx.fillStyle = '#2c2c2c';
    ctx.fillRect(plot.x, plot.y, plot.w, plot.h);
    ctx.strokeStyle = '#3a3a3a';
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let k = 1; k < GRID; k++) {
      const x = Math.round(plot.x + (k / GRID) * plot.w) + 0.5;
      const y = Math.round(plot.y + (k / GRID) * plot.h) + 0.5;
      ctx.moveTo(x, plot.y);
      ctx.lineTo(x, plot.y + plot.h);
      ctx.moveTo(plot.x, y);
      ctx.lineTo(plot.x + plot.w, y);
    }
    ctx.stroke();
    ctx.fillStyle = '#ccc';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    for (const deg of [0, 90, 180, 270, 360]) {
      const y = Math.min(plot.y + plot.h - 5, Math.max(plot.y + 5, plot.y + (deg / 360) * plot.h));
      ctx.fillText(`${deg}°`, plot.x - 4, y);
    }
    ctx.textBaseline = 'bottom';
    ctx.fillText('θ \\ µ', plot.x - 4, plot.y - 3);
    ctx.textAlign = 'center';
    // µ 0 is the corner, under the axes' label.
    for (const mu of [0.25, 0.5, 0.75, 1]) ctx.fillText(String(mu), Math.min(plot.x + mu * plot.w, plot.x + plot.w - 6), plot.y - 3);
    ctx.restore();
  }
}
