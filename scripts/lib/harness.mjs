// harness.mjs: serve the repository over HTTP and drive Debian's Chromium with playwright-core.
//
// The e2e tests (tests/e2e/) and the browser benchmark (scripts/bench-browser.mjs) use it. The server
// is in-process: it binds 127.0.0.1 on a port the OS picks (so nothing races for a port and nothing is
// left running), sends `.wasm` as application/wasm (which `WebAssembly.instantiateStreaming` requires),
// never caches, and refuses paths outside the repository. The page is served from the repo root, as in
// the demo: http://127.0.0.1:PORT/www/ loads ../pkg/cascade_pose.js the way a user's page would.
//
// Chromium comes from Debian (/usr/bin/chromium); playwright-core never downloads a browser. See
// ../shared/TOOLCHAIN.md for why these flags.

import { createServer } from 'node:http';
import { createReadStream } from 'node:fs';
import { stat } from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

/** Absolute path of the repository root (this file is scripts/lib/harness.mjs). */
export const REPO_ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');

/** Debian's Chromium; override with CHROMIUM=/path/to/chromium. */
export const CHROMIUM_PATH = process.env.CHROMIUM || '/usr/bin/chromium';

/** Flags that keep Chromium quiet and working as root in a container (verified in TOOLCHAIN.md). */
export const CHROMIUM_ARGS = [
  '--no-sandbox',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--no-first-run',
  '--disable-dev-shm-usage',
];

const CONTENT_TYPES = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.css': 'text/css; charset=utf-8',
  '.json': 'application/json',
  '.wasm': 'application/wasm',
  '.png': 'image/png',
  '.jpg': 'image/jpeg',
  '.svg': 'image/svg+xml',
  '.webm': 'video/webm',
  '.mp4': 'video/mp4',
  '.txt': 'text/plain; charset=utf-8',
  '.md': 'text/plain; charset=utf-8',
};

/**
 * Serves `root` (default: the repo) on 127.0.0.1 at a free port.
 * @returns {Promise<{origin: string, close: () => Promise<void>}>}
 */
export async function serveRepo(root = REPO_ROOT) {
  const server = createServer(async (req, res) => {
    const send = (status, body) => {
      res.writeHead(status, { 'content-type': 'text/plain; charset=utf-8', 'cache-control': 'no-store' });
      res.end(body);
    };
    if (req.method !== 'GET' && req.method !== 'HEAD') return send(405, 'method not allowed');
    let pathname;
    try {
      pathname = decodeURIComponent(new URL(req.url, 'http://localhost').pathname);
    } catch {
      return send(400, 'bad url');
    }
    let file = path.join(root, pathname);
    if (file !== root && !file.startsWith(root + path.sep)) return send(403, 'outside the served root');
    try {
      let info = await stat(file);
      if (info.isDirectory()) {
        if (!pathname.endsWith('/')) {
          res.writeHead(301, { location: pathname + '/' });
          return res.end();
        }
        file = path.join(file, 'index.html');
        info = await stat(file);
      }
      res.writeHead(200, {
        'content-type': CONTENT_TYPES[path.extname(file).toLowerCase()] || 'application/octet-stream',
        'content-length': info.size,
        'cache-control': 'no-store',
      });
      if (req.method === 'HEAD') return res.end();
      createReadStream(file).on('error', () => res.destroy()).pipe(res);
    } catch {
      send(404, `not found: ${pathname}`);
    }
  });
  await new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(0, '127.0.0.1', resolve);
  });
  const { port } = server.address();
  return {
    origin: `http://127.0.0.1:${port}`,
    close: () =>
      new Promise((resolve) => {
        server.closeAllConnections();
        server.close(() => resolve());
      }),
  };
}

/**
 * Launches headless Chromium. With `fakeVideo` (a .mjpeg or .y4m file) getUserMedia is granted without
 * a prompt and delivers that clip's frames in a loop; `args` are more Chromium flags.
 * @param {{fakeVideo?: string, args?: string[]}} [options]
 */
export async function launchChromium({ fakeVideo, args: extra = [] } = {}) {
  const { chromium } = await import('playwright-core');
  const args = [...CHROMIUM_ARGS, ...extra];
  if (fakeVideo) {
    args.push(
      '--use-fake-ui-for-media-stream',
      '--use-fake-device-for-media-stream',
      `--use-file-for-fake-video-capture=${fakeVideo}`,
    );
  }
  return chromium.launch({ executablePath: CHROMIUM_PATH, args });
}
