// The npm package as a user gets it: `npm pack` of pkg/, the tarball installed into a scratch folder,
// a user's script (consumer/use-package.mjs) that imports `cascade-pose`, loads the model the package
// ships, detects the golden walkers and checks the result shapes and the errors, and a TypeScript
// user's code (consumer/use-types.ts) type-checked against the package's .d.ts.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { copyFileSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const root = fileURLToPath(new URL('../../', import.meta.url));
const npm = (args, cwd) => execFileSync('npm', [...args, '--no-audit', '--no-fund', '--loglevel=error'], { cwd, encoding: 'utf8' });

test('npm pack of pkg/ installs into a fresh project and detects people from Node', { timeout: 120_000 }, () => {
  const scratch = mkdtempSync(path.join(tmpdir(), 'cascade-pose-pack-'));
  try {
    const [packed] = JSON.parse(npm(['pack', '--json', '--pack-destination', scratch], path.join(root, 'pkg')));
    const files = packed.files.map((f) => f.path).sort();
    for (const f of ['cascade_pose.js', 'cascade_pose.d.ts', 'cascade_pose_bg.wasm', 'models/cascades-v3.bin', 'models/torus-v1.bin', 'package.json', 'README.md']) {
      assert.ok(files.includes(f), `the tarball has no ${f}: ${files.join(', ')}`);
    }
    const project = path.join(scratch, 'project');
    execFileSync('mkdir', [project]);
    writeFileSync(path.join(project, 'package.json'), JSON.stringify({ name: 'user-project', private: true, type: 'module' }));
    npm(['install', '--offline', path.join(scratch, packed.filename)], project);
    copyFileSync(path.join(root, 'tests/node/consumer/use-package.mjs'), path.join(project, 'use-package.mjs'));
    const out = execFileSync('node', ['use-package.mjs', path.join(root, 'tests/golden/people.pgm')], { cwd: project, encoding: 'utf8' });
    const r = JSON.parse(out);
    // The types: a TypeScript user's code compiles against the installed package's .d.ts (strict,
    // the .d.ts itself checked too), and misuse marked @ts-expect-error is an error.
    copyFileSync(path.join(root, 'tests/node/consumer/use-types.ts'), path.join(project, 'use-types.ts'));
    const tsc = path.join(root, 'node_modules/typescript/bin/tsc');
    const tscArgs = ['--noEmit', '--strict', '--module', 'nodenext', '--moduleResolution', 'nodenext', '--target', 'es2022', '--lib', 'es2022,esnext.disposable,dom', 'use-types.ts'];
    try {
      execFileSync('node', [tsc, ...tscArgs], { cwd: project, encoding: 'utf8' });
    } catch (error) {
      assert.fail(`tsc found errors in the package's types:\n${error.stdout}${error.stderr}`);
    }

    assert.match(r.version, /^\d+\.\d+\.\d+$/);
    assert.equal(r.modelFile, 'models/cascades-v3.bin');
    assert.ok(r.modelBytes > 100_000);
    // tests/golden/people.truth.json: two rendered walkers.
    assert.equal(r.poses.length, 2, JSON.stringify(r.poses));
    for (const p of r.poses) {
      assert.equal(p.box.length, 4);
      assert.ok(p.box[2] > p.box[0] && p.box[3] > p.box[1]);
      assert.ok(p.score >= 0.2 && p.score <= 1, `score ${p.score}`);
      assert.equal(p.keypoints, 13);
      assert.equal(p.keypointNames[0], 'head');
      assert.equal(p.keypoints3D, 13);
      assert.ok(Number.isFinite(p.viewpoint) && p.phase >= 0 && p.phase < 1);
      assert.equal(p.classScoresType, '[object Float32Array]');
      assert.equal(p.classScoresLength, r.classes.count);
      assert.ok(Math.abs(p.classScoresSum - 1) < 1e-4, `class scores sum to ${p.classScoresSum}`);
      assert.ok(p.class >= 0 && p.class < r.classes.count);
    }
    assert.deepEqual({ grid: r.classes.grid, views: r.classes.views, phases: r.classes.phases, count: r.classes.count }, { grid: true, views: 8, phases: 8, count: 64 });
    assert.deepEqual(Object.keys(r.classes.first).sort(), ['phase', 'phaseIndex', 'viewIndex', 'viewpoint']);
    assert.deepEqual(r.saliency, { width: 40, height: 30, cellPx: 8, values: 1200 });
    assert.deepEqual(Object.keys(r.stageMs).sort(), ['cascades', 'gray', 'histograms', 'peaks', 'pyramid']);
    assert.ok(r.skeletonEdges > 0 && r.skeletonEdges % 2 === 0);

    assert.match(r.errors.corruptModel, /checksum mismatch: .*the file is corrupt/);
    assert.match(r.errors.emptyModel, /truncated/);
    assert.match(r.errors.unknownOption, /unknown option `threshold`; the options are .*minScore/);
    assert.match(r.errors.badOption, /min_height_px.*500/);
    assert.match(r.errors.shortFrame, /10 bytes but a 320x240 frame needs 307200/);
    assert.match(r.errors.notAFrame, /frame must be an ImageData or \{data, width, height\}/);
    assert.equal(r.afterErrors, 2, 'the detector still works after rejected input');
    assert.equal(r.saliencyAfterReset, 0);
  } finally {
    rmSync(scratch, { recursive: true, force: true });
  }
});
