// calibrate.js: the click-points calibration tool. With the tool on, a click on the frame adds a
// point of the chosen kind instead of selecting a person:
//
//   ground point   a point on the ground; type its world X, Y (metres) in the table
//   head point     the head of a person standing at world X, Y (typed) at the head height (one for all)
//   vertical       two clicks: the ends of an image segment of a vertical world line (a wall's edge)
//
// Every change builds the calibration document of src/geometry/calibration.rs (version 1: image
// size, ground pairs, head_height_m with heads, verticals; points whose X or Y is not typed yet are
// left out) and has the Rust core validate it (`Calibration.fromJson`, in the worker). A valid one
// draws the horizon and a metric ground grid projected by H_g over the frame and can be downloaded as
// calibration.json; an invalid one shows the core's message. The limits live in one place, the Rust
// code: nothing is checked here but whether a coordinate has been typed.

import { lineInFrame } from './ground.js';

const KIND_COLORS = { ground: '#4dd0e1', head: '#f06292', vertical: '#ffb74d' };
const HORIZON_COLOR = '#ffeb3b';
const GRID_COLOR = 'rgba(255, 255, 255, 0.55)';
/** Image coordinates are written with this many decimals (clicks land on CSS pixels, finer than frame pixels). */
const DECIMALS = 2;

const round = (v) => Number(v.toFixed(DECIMALS));
/** A typed field as a number, or null if it is empty or not a number. */
const typed = (input) => (input.value.trim() === '' || !Number.isFinite(Number(input.value)) ? null : Number(input.value));

export class CalibrationTool {
  /**
   * @param {object} dom {panel, toggle, kinds (radio inputs), headHeight, clear, download, rows (tbody), status}
   * @param {(text: string) => Promise<object>} validate the worker's answer to {type: 'calibrate'}
   * @param {() => void} onChange called whenever what the tool draws changes
   */
  constructor(dom, validate, onChange) {
    this.dom = dom;
    this.validate = validate;
    this.onChange = onChange;
    this.items = []; // [{kind, image: [x, y], world: [X, Y] (nulls until typed)} | {kind: 'vertical', segment: [[x, y], [x, y]]}]
    this.pending = null; // the first end of a vertical being clicked
    this.frameSize = null; // {width, height} of the frame the points are clicked on
    this.revision = 0;
    this.result = null; // the last validation: {valid, message} or {valid, horizon, verticalVanishingPoint, hasHeadPlane, grid}
    this.text = null; // the document last validated, as JSON
    this.horizonSegment = null; // the horizon's part inside the frame, as last drawn
    dom.toggle.addEventListener('change', () => {
      dom.panel.hidden = !dom.toggle.checked;
      this.pending = null;
      this.onChange();
    });
    dom.panel.hidden = !dom.toggle.checked;
    dom.headHeight.addEventListener('input', () => this.#changed());
    dom.clear.addEventListener('click', () => {
      this.items = [];
      this.pending = null;
      this.#renderRows();
      this.#changed();
    });
    dom.download.addEventListener('click', () => this.#download());
    this.#changed(false);
  }

  /** Whether clicks on the frame go to the tool. */
  get active() {
    return this.dom.toggle.checked;
  }

  get kind() {
    return this.dom.kinds.find((r) => r.checked)?.value ?? 'ground';
  }

  /** The frame the points are clicked on; a new size changes the document's image. */
  setFrameSize(size) {
    if (this.frameSize?.width === size.width && this.frameSize?.height === size.height) return;
    this.frameSize = { ...size };
    this.#changed();
  }

  /** A click on the frame at pixel (x, y). */
  click(x, y) {
    const p = [round(x), round(y)];
    if (this.kind === 'vertical') {
      if (this.pending === null) {
        this.pending = p;
        this.onChange();
        return;
      }
      this.items.push({ kind: 'vertical', segment: [this.pending, p] });
      this.pending = null;
    } else {
      this.items.push({ kind: this.kind, image: p, world: [null, null] });
    }
    this.#renderRows();
    this.#changed();
  }

  /** The calibration document of the points so far (src/geometry/calibration.rs, version 1). */
  document() {
    const size = this.frameSize ?? { width: 0, height: 0 };
    const pairs = (kind) =>
      this.items.filter((i) => i.kind === kind && i.world.every((v) => v !== null)).map((i) => ({ world: [...i.world], image: [...i.image] }));
    const doc = { version: 1, image: { width: size.width, height: size.height }, ground: pairs('ground') };
    const heads = pairs('head');
    if (heads.length > 0) {
      const height = typed(this.dom.headHeight);
      if (height !== null) doc.head_height_m = height;
      doc.heads = heads;
    }
    const verticals = this.items.filter((i) => i.kind === 'vertical').map((i) => i.segment.map((p) => [...p]));
    if (verticals.length > 0) doc.verticals = verticals;
    return doc;
  }

  /** What the test hook shows. */
  state() {
    const r = this.result;
    return {
      active: this.active,
      points: this.items.length,
      valid: r?.valid ?? false,
      error: r && !r.valid ? r.message : null,
      horizon: r?.valid ? r.horizon : null,
      verticalVanishingPoint: r?.valid ? r.verticalVanishingPoint : null,
      gridLines: r?.valid ? r.grid.lines.length : 0,
      horizonSegment: this.horizonSegment,
      document: this.text === null ? null : JSON.parse(this.text),
    };
  }

  /** Draws the points, and for a valid document the ground grid and the horizon (a renderer layer). */
  draw(ctx, width, height) {
    this.horizonSegment = null;
    if (!this.active) return;
    ctx.save();
    const r = this.result;
    if (r?.valid) {
      ctx.strokeStyle = GRID_COLOR;
      ctx.lineWidth = 1;
      for (const line of r.grid.lines) {
        ctx.beginPath();
        ctx.moveTo(line[0], line[1]);
        for (let i = 2; i < line.length; i += 2) ctx.lineTo(line[i], line[i + 1]);
        ctx.stroke();
      }
      const seg = lineInFrame(r.horizon, width, height);
      if (seg) {
        this.horizonSegment = seg.map((p) => p.map((v) => Math.round(v * 10) / 10));
        ctx.strokeStyle = ctx.fillStyle = HORIZON_COLOR;
        ctx.lineWidth = 2;
        ctx.setLineDash([10, 6]);
        ctx.beginPath();
        ctx.moveTo(...seg[0]);
        ctx.lineTo(...seg[1]);
        ctx.stroke();
        ctx.setLineDash([]);
        const left = seg[0][0] <= seg[1][0] ? seg[0] : seg[1];
        ctx.font = '12px system-ui, sans-serif';
        ctx.textBaseline = 'bottom';
        ctx.fillText('horizon', Math.min(left[0] + 4, width - 50), Math.max(14, left[1] - 3));
      }
    }
    ctx.font = 'bold 11px system-ui, sans-serif';
    ctx.textBaseline = 'bottom';
    this.items.forEach((item, i) => {
      ctx.strokeStyle = ctx.fillStyle = KIND_COLORS[item.kind];
      ctx.lineWidth = 2;
      const at = item.kind === 'vertical' ? item.segment[1] : item.image;
      if (item.kind === 'vertical') {
        ctx.beginPath();
        ctx.moveTo(...item.segment[0]);
        ctx.lineTo(...item.segment[1]);
        ctx.stroke();
        for (const p of item.segment) ctx.fillRect(p[0] - 2, p[1] - 2, 4, 4);
      } else if (item.kind === 'head') {
        ctx.strokeRect(at[0] - 4, at[1] - 4, 8, 8);
      } else {
        ctx.beginPath();
        ctx.arc(at[0], at[1], 4.5, 0, 2 * Math.PI);
        ctx.stroke();
      }
      ctx.fillText(String(i + 1), at[0] + 6, at[1] - 4);
    });
    if (this.pending) {
      ctx.fillStyle = KIND_COLORS.vertical;
      ctx.beginPath();
      ctx.arc(this.pending[0], this.pending[1], 3, 0, 2 * Math.PI);
      ctx.fill();
    }
    ctx.restore();
  }

  #renderRows() {
    const rows = this.items.map((item, i) => {
      const tr = document.createElement('tr');
      tr.dataset.kind = item.kind;
      const cell = (content) => {
        const td = tr.insertCell();
        if (content instanceof Node) td.append(content);
        else td.textContent = content;
        return td;
      };
      cell(String(i + 1));
      cell(item.kind);
      if (item.kind === 'vertical') {
        cell(item.segment.map((p) => p.map((v) => v.toFixed(1)).join(', ')).join(' → ')).colSpan = 3;
      } else {
        cell(item.image.map((v) => v.toFixed(1)).join(', '));
        for (const [axis, name] of [[0, 'world-x'], [1, 'world-y']]) {
          const input = document.createElement('input');
          input.type = 'number';
          input.step = '0.1';
          input.className = name;
          input.title = `world ${axis === 0 ? 'X' : 'Y'} of this point, metres`;
          if (item.world[axis] !== null) input.value = String(item.world[axis]);
          input.addEventListener('input', () => {
            item.world[axis] = typed(input);
            this.#changed();
          });
          cell(input);
        }
      }
      const remove = document.createElement('button');
      remove.type = 'button';
      remove.className = 'remove';
      remove.textContent = '✕';
      remove.title = 'remove this point';
      remove.addEventListener('click', () => {
        this.items.splice(i, 1);
        this.#renderRows();
        this.#changed();
      });
      cell(remove);
      return tr;
    });
    this.dom.rows.replaceChildren(...rows);
  }

  /** Validates the document of the points so far, and shows the answer (the newest one wins). */
  #changed(notify = true) {
    const revision = ++this.revision;
    const status = this.dom.status;
    if (this.frameSize === null || this.items.length === 0) {
      this.result = null;
      this.text = null;
      this.dom.download.disabled = true;
      status.className = 'caption';
      status.textContent = this.frameSize === null ? 'open a source, then click the frame' : 'click the frame to add points: 4 or more ground points with their world X, Y';
      if (notify) this.onChange();
      return;
    }
    const text = JSON.stringify(this.document(), null, 2);
    this.validate(text).then(
      (result) => {
        if (revision !== this.revision) return;
        this.result = result;
        this.text = text;
        this.dom.download.disabled = !result.valid;
        const untyped = this.items.filter((i) => i.kind !== 'vertical' && i.world.some((v) => v === null)).length;
        const left = untyped > 0 ? ` (${untyped} point${untyped > 1 ? 's' : ''} without X, Y left out)` : '';
        status.className = result.valid ? 'caption valid' : 'caption invalid';
        status.textContent = result.valid ? `valid: ${this.#describe(result)}${left}` : `${result.message}${left}`;
        this.onChange();
      },
      (error) => {
        if (revision !== this.revision) return;
        this.result = { valid: false, message: error.message };
        status.className = 'caption invalid';
        status.textContent = error.message;
        this.onChange();
      },
    );
  }

  #describe({ horizon, verticalVanishingPoint, hasHeadPlane, grid }) {
    const { width, height } = this.frameSize;
    const [a, b, c] = horizon;
    const where = lineInFrame(horizon, width, height)
      ? 'the horizon crosses the frame'
      : Math.abs(b) > 1e-9
        ? `the horizon is outside the frame (y ${(-(a * width * 0.5 + c) / b).toFixed(0)} at its middle)`
        : 'the horizon is outside the frame';
    const vz = verticalVanishingPoint
      ? Math.abs(verticalVanishingPoint[2]) > 1e-9
        ? `v_Z at (${(verticalVanishingPoint[0] / verticalVanishingPoint[2]).toFixed(0)}, ${(verticalVanishingPoint[1] / verticalVanishingPoint[2]).toFixed(0)})`
        : 'v_Z at infinity'
      : 'no v_Z (add verticals or head points)';
    return `${where}; ${vz}${hasHeadPlane ? '; head plane' : ''}; grid every ${grid.stepM} m`;
  }

  #download() {
    if (this.text === null || !this.result?.valid) return;
    const url = URL.createObjectURL(new Blob([this.text + '\n'], { type: 'application/json' }));
    const a = document.createElement('a');
    a.href = url;
    a.download = 'calibration.json';
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  }
}
