// A real client of the GLB: three.js GLTFLoader in headless Debian Chromium (playwright-core).
// Loads the file from a localhost server, plays its animation, checks that both dancers'
// skinned bounding boxes move and that both body colours reach the screen, and saves a
// screenshot.
//   node three-playback.mjs FILE.glb SCREENSHOT.png
import path from "node:path";
import { fileURLToPath } from "node:url";
import { runPage } from "./headless-page.mjs";

const [glbPath, screenshotPath] = process.argv.slice(2);
if (!glbPath || !screenshotPath) {
  console.error("usage: node three-playback.mjs FILE.glb SCREENSHOT.png");
  process.exit(2);
}
const here = path.dirname(fileURLToPath(import.meta.url));
const threeRoot = path.join(here, "node_modules", "three");

// The page: loads /asset.glb, samples the animation at a few times, renders one frame.
const PAGE = `<!doctype html><html><body style="margin:0;background:#fff">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
  "three/addons/": "/three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { renderAndCountColours } from "/harness/render.js";
try {
  const gltf = await new GLTFLoader().loadAsync("/asset.glb");
  const scene = gltf.scene;
  const clip = gltf.animations[0];
  const mixer = new THREE.AnimationMixer(scene);
  const action = mixer.clipAction(clip);
  action.setLoop(THREE.LoopOnce, 1);
  action.clampWhenFinished = true;  // setTime(duration) shows the last frame, not the first
  action.play();
  const bodies = { lead: scene.getObjectByName("lead_body"), follow: scene.getObjectByName("follow_body") };
  const boxAt = (t) => {
    mixer.setTime(t);
    scene.updateMatrixWorld(true);
    const out = {};
    for (const [role, body] of Object.entries(bodies)) {
      body.computeBoundingBox();  // skinned: uses the animated bones
      const b = body.boundingBox;
      out[role] = { min: b.min.toArray(), max: b.max.toArray() };
    }
    return out;
  };
  const times = [0, clip.duration / 2, clip.duration];
  const boxes = times.map(boxAt);

  mixer.setTime(clip.duration / 4);
  const { bluish, orangish } = renderAndCountColours(scene);
  window.result = { ok: true, duration: clip.duration, tracks: clip.tracks.length, times, boxes,
                    userData: scene.userData, bluish, orangish };
} catch (e) {
  window.result = { ok: false, error: String(e && e.stack || e) };
}
</script></body></html>`;

const { result, failures } = await runPage({
  page: PAGE,
  files: { "/asset.glb": glbPath },
  folders: { "/three/": threeRoot },
  screenshotPath,
});
if (!result.ok) {
  failures.push(result.error);
} else {
  console.log(`animation: ${result.duration.toFixed(3)} s, ${result.tracks} tracks; ` +
              `tempo ${result.userData.tempo_bpm} bpm, ${result.userData.beats_s?.length} beats`);
  const expected = (result.userData.frame_count - 1) / result.userData.fps;
  if (!(Math.abs(result.duration - expected) < 1e-3)) failures.push(`clip lasts ${result.duration} s, expected ${expected} s`);
  // 22 rotations + the pelvis translation per dancer, and a root bone's translation and rotation.
  const perDancer = 23 + (result.userData.root_bone ? 2 : 0);
  if (result.tracks !== 2 * perDancer) failures.push(`expected ${2 * perDancer} tracks per the scene's root_bone, got ${result.tracks}`);
  for (const role of ["lead", "follow"]) {
    const centres = result.boxes.map((b) => b[role].min.map((v, i) => (v + b[role].max[i]) / 2));
    const heights = result.boxes.map((b) => b[role].max[1] - b[role].min[1]);
    const moved = Math.max(...centres.map((c) => Math.hypot(...c.map((v, i) => v - centres[0][i]))));
    console.log(`${role}: box centres ${centres.map((c) => c.map((v) => v.toFixed(2)).join(",")).join(" → ")}; ` +
                `heights ${heights.map((h) => h.toFixed(2)).join(", ")} m; moved ${moved.toFixed(2)} m`);
    if (!(moved > 0.1)) failures.push(`${role}'s bounding box did not move (${moved} m)`);
    if (!heights.every((h) => h > 1.0 && h < 2.5)) failures.push(`${role}'s height is implausible: ${heights}`);
  }
  console.log(`rendered pixels: ${result.bluish} lead-blue, ${result.orangish} follow-orange`);
  if (result.bluish < 500 || result.orangish < 500) failures.push("a dancer is not visible in the rendered frame");
}
console.log(`screenshot: ${screenshotPath}`);
if (failures.length > 0) {
  for (const f of failures) console.error(`FAIL ${f}`);
  process.exit(1);
}
console.log("ok   three.js loaded and played the GLB");
