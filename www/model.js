// model.js: fetches a model file once and keeps it in the Cache API, so later visits (and offline
// ones) load it from the cache.
//
// Model files have versioned names (models/cascades-v3.bin) and a published version is never
// rewritten, so a cached copy never goes stale: the cache is looked at first. A download is only put
// in the cache once the caller has parsed it (remember()), so a corrupt or truncated file is never
// kept. Without the Cache API (an insecure origin, some private modes) every load fetches.

/** The cache's name; bump it only if what is stored under a URL changes meaning. */
export const MODEL_CACHE = 'cascade-pose-models-v1';

/**
 * The bytes of the model at `url`.
 * @returns {Promise<{bytes: Uint8Array, fromCache: boolean, url: string}>}
 */
export async function fetchModel(url) {
  const href = new URL(url, self.location.href).href;
  const cache = await openCache();
  const cached = await cache?.match(href);
  if (cached) return { bytes: new Uint8Array(await cached.arrayBuffer()), fromCache: true, url: href };
  let response;
  try {
    response = await fetch(href);
  } catch (error) {
    throw new Error(`could not fetch the model ${href}: ${error.message}`);
  }
  if (!response.ok) throw new Error(`could not fetch the model ${href}: HTTP ${response.status} ${response.statusText}`);
  return { bytes: new Uint8Array(await response.arrayBuffer()), fromCache: false, url: href };
}

/** Stores `bytes` as the model at `url` (after they were parsed successfully). */
export async function rememberModel(url, bytes) {
  const cache = await openCache();
  await cache?.put(url, new Response(bytes, { headers: { 'content-type': 'application/octet-stream' } }));
}

async function openCache() {
  try {
    return typeof caches === 'undefined' ? null : await caches.open(MODEL_CACHE);
  } catch {
    return null; // e.g. a storage-less context: fetch every time
  }
}
