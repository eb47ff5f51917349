// tracks.js: what track mode remembers of each track between frames, and the trajectories it draws.
//
// The history holds, per track id, its recent samples: the foot point (the bottom middle of the box,
// where the person stands), the viewpoint θ and the phase µ, and the frame's timestamp. A track that
// has not been seen for FORGET_AFTER_MS has ended (the tracker coasts for a few frames at most) and is
// dropped. It is cleared on every reset: a new source, a new mode, new parameters (a new PoseTracker
// counts ids from 1 again).
//
// Every track is drawn in its own colour, fixed by its id (golden-angle hues, so that neighbouring ids
// differ), on the overlay (box, skeleton, trajectory) and in the torus panel (torus.js).

/** Samples kept per track: about 4 s at 15 processed frames a second. */
export const MAX_SAMPLES = 60;
/** A track unseen for this long has ended. */
const FORGET_AFTER_MS = 3000;
/** The trajectory's oldest segment is drawn this opaque, the newest fully. */
const OLDEST_ALPHA = 0.1;

/** The colour of track `id`, the same for the track's whole life. */
export function trackColor(id) {
  const hue = (id * 137.508) % 360;
  return `hsl(${hue.toFixed(1)}, 85%, 60%)`;
}

export class TrackHistory {
  constructor(maxSamples = MAX_SAMPLES) {
    this.maxSamples = maxSamples;
    this.tracks = new Map(); // id -> {samples: [{x, y, theta, mu, t}], lastSeenMs}
  }

  clear() {
    this.tracks.clear();
  }

  /** Adds one frame's tracks (as PoseTracker.update returns them) at `timestampMs`. */
  add(tracks, timestampMs) {
    for (const t of tracks) {
      let entry = this.tracks.get(t.id);
      if (!entry) {
        entry = { samples: [], lastSeenMs: timestampMs };
        this.tracks.set(t.id, entry);
      }
      const [x1, , x2, y2] = t.box;
      entry.samples.push({ x: (x1 + x2) / 2, y: y2, theta: t.viewpoint, mu: t.phase, t: timestampMs });
      if (entry.samples.length > this.maxSamples) entry.samples.shift();
      entry.lastSeenMs = timestampMs;
    }
    for (const [id, entry] of this.tracks) if (timestampMs - entry.lastSeenMs > FORGET_AFTER_MS) this.tracks.delete(id);
  }

  /** [[id, samples], ...], oldest track first. */
  entries() {
    return [...this.tracks].map(([id, e]) => [id, e.samples]);
  }

  /** {id: [[x, y], ...]} of every track remembered: its foot points, oldest first. */
  footPoints() {
    return Object.fromEntries([...this.tracks].map(([id, e]) => [id, e.samples.map((p) => [p.x, p.y])]));
  }
}

/** A layer of the renderer (renderer.js): every remembered track's foot points as a fading polyline. */
export class TrajectoryLayer {
  /** @param {TrackHistory} history */
  constructor(history) {
    this.history = history;
    this.enabled = false;
    this.selectedId = null;
  }

  draw(ctx) {
    if (!this.enabled) return;
    ctx.save();
    ctx.lineCap = 'round';
    ctx.lineJoin = 'round';
    for (const [id, samples] of this.history.entries()) {
      ctx.strokeStyle = trackColor(id);
      ctx.lineWidth = id === this.selectedId ? 4 : 2.5;
      for (let i = 1; i < samples.length; i++) {
        ctx.globalAlpha = OLDEST_ALPHA + (1 - OLDEST_ALPHA) * (i / (samples.length - 1));
        ctx.beginPath();
        ctx.moveTo(samples[i - 1].x, samples[i - 1].y);
        ctx.lineTo(samples[i].x, samples[i].y);
        ctx.stroke();
      }
    }
    ctx.restore();
  }
}
