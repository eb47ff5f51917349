// package-pkg.mjs: turns wasm-pack's output into the npm package users install.
//
//   node scripts/lib/package-pkg.mjs PKG_DIR
//
// wasm-pack writes the wasm, its JS glue, the .d.ts (with our result types, from src/wasm.rs's
// typescript_custom_section) and a package.json that lists only those. This copies the shipped
// models into PKG_DIR/models/ and rewrites package.json so that the package names it:
//   "files"        gains models/<file>, so `npm pack` ships it;
//   "exports"      the module (with its types), the wasm, the models and package.json, so Node and
//                  bundlers can resolve `cascade-pose/models/cascades-v3.bin`;
//   "cascadePose"  {"models": {"detector": "models/cascades-v3.bin", "tracker": "models/torus-v1.bin"}}:
//                  which file is which.
// Run by scripts/build-wasm.sh after every wasm-pack build; running it twice gives the same result.

import { copyFileSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

/**
 * The models the package ships, by role: the detector's is the one PoseDetector and PoseTracker
 * need, the tracker's (the torus regressors) the one CalibratedTracker needs.
 */
const MODELS = { detector: 'cascades-v3.bin', tracker: 'torus-v1.bin' };

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
const pkgDir = process.argv[2];
if (!pkgDir) {
  console.error('usage: node scripts/lib/package-pkg.mjs PKG_DIR');
  process.exit(2);
}
const manifestPath = path.join(pkgDir, 'package.json');
const manifest = JSON.parse(readFileSync(manifestPath, 'utf8'));

mkdirSync(path.join(pkgDir, 'models'), { recursive: true });
const models = {};
for (const [role, file] of Object.entries(MODELS)) {
  copyFileSync(path.join(repo, 'models', file), path.join(pkgDir, 'models', file));
  models[role] = `models/${file}`;
}

const main = manifest.module ?? manifest.main;
manifest.files = [...new Set([...(manifest.files ?? []), ...Object.values(models)])];
manifest.exports = {
  '.': { types: `./${manifest.types}`, default: `./${main}` },
  [`./${main.replace(/\.js$/, '_bg.wasm')}`]: `./${main.replace(/\.js$/, '_bg.wasm')}`,
  './models/*': './models/*',
  './package.json': './package.json',
};
manifest.cascadePose = { models };
writeFileSync(manifestPath, `${JSON.stringify(manifest, null, 2)}\n`);
console.log(`package-pkg: ${pkgDir}: ${Object.values(models).join(', ')} added to the package`);
