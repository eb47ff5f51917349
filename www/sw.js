// sw.js: the demo's service worker, so that the page works offline once it has been loaded.
//
// Installing it stores the app shell (APP_FILES: the page, its modules, the wasm package) in the
// cache APP_CACHE. Every later GET of a same-origin file is answered from the network first, and the
// cached copy refreshed, so edits to the demo show up at once while online; when the network fails
// the cached copy answers. The model is not handled here: model.js keeps it in its own cache (it is
// versioned by name, so that cache is read first). Requests with a Range header (video) and other
// origins go to the network untouched.

const APP_CACHE = 'cascade-pose-app-v1';
/** Relative to this file (www/). A module the page imports but this list lacks fails offline; the e2e
 *  test of offline use would catch it. */
const APP_FILES = [
  './',
  './index.html',
  './main.js',
  './calibrate.js',
  './camera.js',
  './classes.js',
  './digest.js',
  './ground.js',
  './model.js',
  './params.js',
  './pose3d.js',
  './renderer.js',
  './stats.js',
  './torus.js',
  './tracks.js',
  './worker.js',
  '../pkg/cascade_pose.js',
  '../pkg/cascade_pose_bg.wasm',
];

self.addEventListener('install', (event) => {
  event.waitUntil(
    caches
      .open(APP_CACHE)
      .then((cache) => cache.addAll(APP_FILES.map((f) => new URL(f, self.location.href))))
      .then(() => self.skipWaiting()),
  );
});

self.addEventListener('activate', (event) => event.waitUntil(self.clients.claim()));

self.addEventListener('fetch', (event) => {
  const request = event.request;
  const url = new URL(request.url);
  if (request.method !== 'GET' || url.origin !== self.location.origin || request.headers.has('range') || url.pathname.endsWith('.bin')) return;
  event.respondWith(networkFirst(request));
});

async function networkFirst(request) {
  const cache = await caches.open(APP_CACHE);
  try {
    const response = await fetch(request);
    if (response.ok) await cache.put(request, response.clone());
    return response;
  } catch (error) {
    const cached = await cache.match(request, { ignoreSearch: true });
    if (cached) return cached;
    throw error;
  }
}
