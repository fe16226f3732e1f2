// A real client of the VRM outputs: three-vrm (@pixiv/three-vrm, @pixiv/three-vrm-animation) in
// headless Debian Chromium (playwright-core). For each dancer it loads the mannequin
// `mannequin-<role>.vrm` with VRMLoaderPlugin and the animation `<role>.vrma` with
// VRMAnimationLoaderPlugin, makes the clip with createVRMAnimationClip, plays it on the VRM and
// compares the world positions of all 22 humanoid bones (the raw bone nodes that skin the mesh,
// after vrm.update) at several times with the dancer's joint positions in `duet.json` (frame =
// time × fps). Then renders both dancers and saves a screenshot.
//   node three-vrm.mjs SAMPLES_DIR SCREENSHOT.png
import path from "node:path";
import { fileURLToPath } from "node:url";
import { runPage } from "./headless-page.mjs";

// Largest distance allowed between a bone and its JSON joint, metres. The avatar is the same
// skeleton as the animation, so three-vrm's hips scale is exactly 1, and what is left is the JSON
// document's rounding of positions to 1e-5 m per coordinate (up to 8.7 µm per joint) and float32
// through the bone chain: measured 7.8 µm at most on the 10 s samples. 1 mm, as the Rust and
// Blender round trips, leaves a wide margin while still catching any wrong rest pose, bone map or
// hips scale (each of which moves joints by centimetres).
const TOLERANCE_M = 1e-3;

const [samples, screenshotPath] = process.argv.slice(2);
if (!samples || !screenshotPath) {
  console.error("usage: node three-vrm.mjs SAMPLES_DIR SCREENSHOT.png");
  process.exit(2);
}
const here = path.dirname(fileURLToPath(import.meta.url));
const modules = path.join(here, "node_modules");
// What the page may fetch: the samples and these packages, nothing else.
const SERVED = {
  "/samples/": path.resolve(samples),
  "/three/": path.join(modules, "three"),
  "/three-vrm/": path.join(modules, "@pixiv", "three-vrm"),
  "/three-vrm-animation/": path.join(modules, "@pixiv", "three-vrm-animation"),
};

const PAGE = `<!doctype html><html><body style="margin:0;background:#fff">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
  "three/addons/": "/three/examples/jsm/",
  "@pixiv/three-vrm": "/three-vrm/lib/three-vrm.module.js",
  "@pixiv/three-vrm-animation": "/three-vrm-animation/lib/three-vrm-animation.module.js"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { renderAndCountColours } from "/harness/render.js";
import { VRMLoaderPlugin } from "@pixiv/three-vrm";
import { VRMAnimationLoaderPlugin, createVRMAnimationClip } from "@pixiv/three-vrm-animation";
try {
  const loader = new GLTFLoader();
  loader.register((parser) => new VRMLoaderPlugin(parser));
  loader.register((parser) => new VRMAnimationLoaderPlugin(parser));
  const duet = await (await fetch("/samples/duet.json")).json();
  const scene = new THREE.Scene();
  const out = { ok: true, dancers: {} };
  const players = [];
  for (const role of ["lead", "follow"]) {
    const vrm = (await loader.loadAsync("/samples/mannequin-" + role + ".vrm")).userData.vrm;
    const vrmAnimation = (await loader.loadAsync("/samples/" + role + ".vrma")).userData.vrmAnimations[0];
    const clip = createVRMAnimationClip(vrmAnimation, vrm);
    const mixer = new THREE.AnimationMixer(vrm.scene);
    const action = mixer.clipAction(clip);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;  // setTime(duration) shows the last frame
    action.play();
    scene.add(vrm.scene);
    players.push({ vrm, mixer, clip });

    const dancer = duet.dancers[role];
    const joints = dancer.skeleton.joint_names.length;
    const frames = dancer.positions.length;
    // The humanoid's bones in the JSON's SMPL joint order: the VRM rig's names per joint.
    const bones = ["hips", "leftUpperLeg", "rightUpperLeg", "spine", "leftLowerLeg", "rightLowerLeg",
      "chest", "leftFoot", "rightFoot", "upperChest", "leftToes", "rightToes", "neck", "leftShoulder",
      "rightShoulder", "head", "leftUpperArm", "rightUpperArm", "leftLowerArm", "rightLowerArm",
      "leftHand", "rightHand"];
    const nodes = bones.map((name) => vrm.humanoid.getRawBoneNode(name));
    const missing = bones.filter((name, i) => !nodes[i]);
    const checkFrames = [0, 1, 2, 17, Math.floor(frames / 4), Math.floor(frames / 3), Math.floor(frames / 2),
                         Math.floor((2 * frames) / 3), frames - 2, frames - 1];
    let worst = { error: 0, frame: 0, bone: "" };
    const perBone = {};
    const p = new THREE.Vector3();
    if (missing.length === 0) {
      for (const frame of checkFrames) {
        mixer.setTime(frame / duet.fps);
        vrm.update(0);  // normalized bones → raw bones
        vrm.scene.updateMatrixWorld(true);
        nodes.forEach((node, j) => {
          node.getWorldPosition(p);
          const row = dancer.positions[frame];
          const error = Math.hypot(p.x - row[3 * j], p.y - row[3 * j + 1], p.z - row[3 * j + 2]);
          perBone[bones[j]] = Math.max(perBone[bones[j]] ?? 0, error);
          if (error > worst.error) worst = { error, frame, bone: bones[j] };
        });
      }
    }
    out.dancers[role] = {
      name: vrm.meta.name, metaVersion: vrm.meta.metaVersion, authors: vrm.meta.authors,
      licenseUrl: vrm.meta.licenseUrl, humanBones: Object.keys(vrm.humanoid.humanBones).length,
      missing, joints, frames, fps: duet.fps, checkFrames,
      clipDuration: clip.duration, tracks: clip.tracks.length,
      animationHipsY: vrmAnimation.restHipsPosition.y,
      avatarHipsY: vrm.humanoid.normalizedRestPose.hips.position[1],
      worst, perBone,
    };
  }

  // One frame of both dancers a quarter into the dance.
  for (const { vrm, mixer, clip } of players) {
    mixer.setTime(clip.duration / 4);
    vrm.update(0);
  }
  const { bluish, orangish } = renderAndCountColours(scene);
  out.bluish = bluish;
  out.orangish = orangish;
  window.result = out;
} catch (e) {
  window.result = { ok: false, error: String(e && e.stack || e) };
}
</script></body></html>`;

// three-vrm reports a file it reads against the specification (a rest pose that is not the
// T-pose, translation outside the hips, an unknown spec version) as console warnings.
const onConsole = (m, failures) => {
  if (m.type() !== "warning" && m.type() !== "error") return;
  console.log(`     [console ${m.type()}] ${m.text()}`);
  if (/T-pose|not permitted|spec version|specVersion|Unknown/.test(m.text())) failures.push(`three-vrm: ${m.text()}`);
};
const { result, failures } = await runPage({ page: PAGE, folders: SERVED, screenshotPath, onConsole });
if (!result.ok) {
  failures.push(result.error);
} else {
  for (const [role, d] of Object.entries(result.dancers)) {
    console.log(`${role}: "${d.name}" (VRM ${d.metaVersion}, ${d.humanBones} human bones, ${d.licenseUrl}); ` +
                `clip ${d.clipDuration.toFixed(3)} s, ${d.tracks} tracks; rest hips height: avatar ` +
                `${d.avatarHipsY.toFixed(4)} m, animation ${d.animationHipsY.toFixed(4)} m`);
    const bones = Object.entries(d.perBone).map(([b, e]) => `${b} ${(e * 1000).toFixed(4)}`).join(", ");
    console.log(`  largest bone error over frames ${d.checkFrames.join(",")}: ` +
                `${(d.worst.error * 1000).toFixed(4)} mm (${d.worst.bone}, frame ${d.worst.frame}); per bone, mm: ${bones}`);
    if (d.missing.length > 0) failures.push(`${role}: the VRM lacks the human bones ${d.missing}`);
    if (d.metaVersion !== "1") failures.push(`${role}: meta version ${d.metaVersion}, expected VRM 1.0`);
    if (d.name !== `DuoDance mannequin (${role})`) failures.push(`${role}: meta name ${d.name}`);
    if (d.humanBones < 22) failures.push(`${role}: ${d.humanBones} human bones, expected 22`);
    // 22 rotations and the hips' translation.
    if (d.tracks !== 23) failures.push(`${role}: ${d.tracks} tracks, expected 23`);
    const expected = (d.frames - 1) / d.fps;
    if (!(Math.abs(d.clipDuration - expected) < 1e-3)) failures.push(`${role}: clip lasts ${d.clipDuration} s, expected ${expected} s`);
    if (!(Math.abs(d.avatarHipsY / d.animationHipsY - 1) < 1e-6)) failures.push(`${role}: hips scale ${d.avatarHipsY / d.animationHipsY}, expected 1`);
    if (!(d.worst.error < TOLERANCE_M)) {
      failures.push(`${role}: ${d.worst.bone} is ${d.worst.error} m from the JSON joint at frame ${d.worst.frame} (tolerance ${TOLERANCE_M} m)`);
    }
  }
  console.log(`rendered pixels: ${result.bluish} lead-blue, ${result.orangish} follow-orange`);
  if (result.bluish < 500 || result.orangish < 500) failures.push("a dancer is not visible in the rendered frame");
}
console.log(`screenshot: ${screenshotPath}`);
if (failures.length > 0) {
  for (const f of failures) console.error(`FAIL ${f}`);
  process.exit(1);
}
console.log("ok   three-vrm played each dancer's .vrma on its .vrm mannequin at the JSON positions");
