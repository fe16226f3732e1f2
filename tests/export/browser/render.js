// Page-side half of the browser checks (served at /harness/ by headless-page.mjs): renders a
// scene of our two characters from the front and counts the pixels of each body's colour, so a
// check can tell that both dancers reach the screen.
import * as THREE from "three";

// Renders `scene` (lit here) at 800 × 600 into a canvas added to the page, the camera aimed at
// the skinned meshes' bounding box; returns { bluish, orangish }: pixels of the lead's blue and
// the follow's orange.
export function renderAndCountColours(scene) {
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setSize(800, 600);
  renderer.setClearColor(0xffffff);
  document.body.appendChild(renderer.domElement);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.5));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.set(2, 4, 3);
  scene.add(sun);
  scene.updateMatrixWorld(true);
  const box = new THREE.Box3();
  scene.traverse((o) => { if (o.isSkinnedMesh) { o.computeBoundingBox(); box.union(o.boundingBox); } });
  const centre = box.getCenter(new THREE.Vector3());
  const camera = new THREE.PerspectiveCamera(45, 800 / 600, 0.1, 100);
  camera.position.set(centre.x + 1.5, 1.4, centre.z + 4.0);
  camera.lookAt(centre.x, 0.9, centre.z);
  renderer.render(scene, camera);
  const gl = renderer.getContext();
  const pixels = new Uint8Array(800 * 600 * 4);
  gl.readPixels(0, 0, 800, 600, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
  let bluish = 0, orangish = 0;
  for (let i = 0; i < pixels.length; i += 4) {
    const [r, g, b] = [pixels[i], pixels[i + 1], pixels[i + 2]];
    if (b > r + 40 && b > g + 20) bluish++;
    if (r > b + 60 && r > g + 20) orangish++;
  }
  return { bluish, orangish };
}
