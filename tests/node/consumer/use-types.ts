// use-types.ts: a TypeScript user's code against the packed package, type-checked (never run) by
// package.test.mjs with `tsc --strict`: every result object has a type, and misuse is an error.
import {
  Calibration,
  initSync,
  PoseDetector,
  PoseTracker,
  type JointName,
  type Keypoint,
  type Keypoint3D,
  type Pose,
  type PoseClass,
  type PoseClasses,
  type PoseDetectorOptions,
  type RgbaFrame,
  type SaliencyMap,
  type StageMs,
  type Track,
} from 'cascade-pose';

declare const wasmBytes: Uint8Array;
declare const modelBytes: Uint8Array;
declare const imageData: ImageData;
initSync({ module: wasmBytes });

const options: PoseDetectorOptions = { minHeightPx: 64, stridePx: 8, cascades: 100, filterCascades: 3, minScore: 0.2, seed: 1 };
const d: PoseDetector = PoseDetector.fromBytes(modelBytes, options);
const alsoD = new PoseDetector(modelBytes);
const frame: RgbaFrame = { data: new Uint8ClampedArray(4), width: 1, height: 1 };
const poses: Pose[] = d.detect(frame);
const fromImage: Pose[] = d.detect(imageData);
const fromBuffer: Pose[] = d.detect();
const p: Pose = poses[0];
const box: [number, number, number, number] = p.box;
const k: Keypoint = p.keypoints[0];
const name: JointName = k.name;
const k3: Keypoint3D = p.keypoints3D[0];
const depth: number = k3.z;
const scores: Float32Array = p.classScores;
const angles: number[] = [p.viewpoint, p.phase, p.score, p.class];
const stages: StageMs = d.stageMs();
const classes: PoseClasses = d.classes();
const first: PoseClass = classes.classes[0];
const cell: number = first.viewIndex * classes.phases + first.phaseIndex;
const map: SaliencyMap = d.saliency();
const values: Float32Array = map.values;
const names: JointName[] = PoseDetector.jointNames();
const edges: Uint32Array = PoseDetector.skeletonEdges();
d.reset();
d.free();
alsoD.free();

const t: PoseTracker = PoseTracker.fromBytes(modelBytes, options);
const tracks: Track[] = t.update(imageData, 40);
const tracked: [number, Keypoint3D, number, number] = [tracks[0].id, tracks[0].keypoints3D[0], tracks[0].age, t.trackCount];
const trackStages: StageMs = t.stageMs();
const trackMap: SaliencyMap = t.saliency();
const trackClasses: PoseClasses = t.classes();
t.reset();
t.free();

const c: Calibration = Calibration.fromJson('{}');
const horizon: Float64Array = c.horizon;
const feet: Float64Array | undefined = c.groundToImage(1, 2);
const vz: Float64Array | undefined = c.verticalVanishingPoint;
const calibrated: [number, number, boolean, string] = [c.width, c.height, c.hasHeadPlane, c.toJson()];
c.free();

// @ts-expect-error: `threshold` is not an option (it is `minScore`)
PoseDetector.fromBytes(modelBytes, { threshold: 0.3 });
// @ts-expect-error: a frame needs its data
d.detect({ width: 1, height: 1 });
// @ts-expect-error: not a joint
const wrong: JointName = 'nose';

export { box, name, depth, scores, angles, stages, cell, values, names, edges, fromImage, fromBuffer, wrong };
export { tracked, trackStages, trackMap, trackClasses, horizon, feet, vz, calibrated };
