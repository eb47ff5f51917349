// screenshot.mjs: remakes docs/demo.png, the README's screenshot of the demo on a real frame.
//
//   node scripts/screenshot.mjs [--frame IMAGE] [--query '?minHeightPx=64'] [--out docs/demo.png]
//
// Needs pkg/ (bash scripts/build-wasm.sh), playwright-core (npm ci), Chromium and ffmpeg
// (scripts/setup.sh). The frame is, by default, frame 50 of the vtest surveillance clip
// (../shared/data/video/vtest-frames/0050.jpg) when ../shared is present, else the committed golden
// frame of two rendered walkers (tests/golden/people.pgm). The demo opens it through its image file
// input with the query's parameters, the strongest person is clicked (class heat map, 3D pose), the
// saliency map is shown, and the page is captured and quantised to 256 colours (ffmpeg) to stay small.

import { execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, readFileSync, rmSync, statSync } from 'node:fs';
import path from 'node:path';
import { launchChromium, REPO_ROOT, serveRepo } from './lib/harness.mjs';
import { encodePng, pgmToRgba } from '../tests/e2e/png.mjs';

const VTEST_FRAME = path.join(path.dirname(REPO_ROOT), 'shared', 'data', 'video', 'vtest-frames', '0050.jpg');
const args = Object.fromEntries(
  process.argv.slice(2).reduce((pairs, a, i, all) => (a.startsWith('--') ? [...pairs, [a.slice(2), all[i + 1]]] : pairs), []),
);
const out = path.resolve(args.out ?? path.join(REPO_ROOT, 'docs', 'demo.png'));
let frame = args.frame ?? (existsSync(VTEST_FRAME) ? VTEST_FRAME : null);
let file;
if (frame === null) {
  const g = pgmToRgba(readFileSync(path.join(REPO_ROOT, 'tests', 'golden', 'people.pgm')));
  file = { name: 'people.png', mimeType: 'image/png', buffer: encodePng(g.width, g.height, g.rgba) };
  frame = 'tests/golden/people.pgm';
} else {
  file = { name: path.basename(frame), mimeType: frame.endsWith('.png') ? 'image/png' : 'image/jpeg', buffer: readFileSync(frame) };
}
const query = args.query ?? (frame === VTEST_FRAME ? '?minHeightPx=64&saliency=1' : '?saliency=1');

const server = await serveRepo();
const browser = await launchChromium();
try {
  const page = await browser.newPage({ viewport: { width: 1200, height: 760 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  await page.goto(`${server.origin}/www/${query}`);
  await page.setInputFiles('#source-image', file);
  await page.waitForFunction(() => window.__cascadePose?.framesProcessed >= 1 || window.__cascadePose?.errors.length, null, { timeout: 60_000 });
  const hook = await page.evaluate(() => window.__cascadePose);
  if (hook.errors.length || errors.length) throw new Error(`the demo reported: ${[...hook.errors, ...errors].join('; ')}`);
  if (hook.lastPoses.length > 0) {
    const [x1, y1, x2, y2] = hook.lastPoses[0].box;
    const box = await page.locator('#overlay').boundingBox();
    const { width, height } = hook.lastFrameSize;
    await page.mouse.click(box.x + (((x1 + x2) / 2) * box.width) / width, box.y + (((y1 + y2) / 2) * box.height) / height);
    await page.waitForFunction(() => window.__cascadePose.selected !== null, null, { timeout: 10_000 });
    await page.mouse.move(0, 0);
  }
  mkdirSync(path.dirname(out), { recursive: true });
  const raw = `${out}.raw.png`;
  await page.screenshot({ path: raw });
  execFileSync('ffmpeg', ['-hide_banner', '-loglevel', 'error', '-y', '-i', raw, '-vf', 'split[a][b];[a]palettegen=max_colors=256[p];[b][p]paletteuse=dither=none', out]);
  rmSync(raw);
  console.log(`screenshot: ${path.relative(REPO_ROOT, out)} (${(statSync(out).size / 1024).toFixed(0)} KB) of ${frame}, ${hook.lastPoses.length} people, ${query}`);
} finally {
  await browser.close();
  await server.close();
}
