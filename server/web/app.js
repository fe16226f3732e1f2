// The DuoDance page: upload a song as a job (POST v1/jobs), follow its progress over Server-Sent
// Events, then play the GLB result in a three.js viewer driven by the <audio> element's clock, so
// both dancers stay on the music whatever the frame rate, and seeking the player seeks the dance.
// The HTTP contract is openapi.yaml; every URL here is relative so the page works under a prefix.
//
// For the browser test (tests/web/) the page publishes its state on <body data-phase> (idle,
// uploading, queued, running, loading, ready, playing, failed), and on <div id="viewer"> the
// animation clock (data-anim-time, seconds) and the number of dancers drawn (data-dancers).

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const TERMINAL_STATES = new Set(['succeeded', 'failed', 'canceled']);
/** How often to poll GET v1/jobs/{id} when the event stream is unavailable, milliseconds. */
const POLL_INTERVAL_MS = 1000;

// ---------------------------------------------------------------------------------------------
// API client

/** Reads the `Authorization` header to send: the API key field, kept for this browser tab. */
function authHeaders() {
  const key = sessionStorage.getItem('duodance-api-key');
  return key ? { Authorization: `Bearer ${key}` } : {};
}

/** fetch() with the API key; a non-2xx answer throws an Error with the problem's detail. */
async function api(path, init = {}) {
  const response = await fetch(path, { ...init, headers: { ...authHeaders(), ...init.headers } });
  if (response.ok) return response;
  let problem = {};
  try {
    problem = await response.json();
  } catch {
    // Not problem+json (e.g. a proxy's error page): fall back to the status line below.
  }
  throw new Error(problem.detail || problem.title || `${response.status} ${response.statusText}`);
}

/** The models the server offers, for the model picker: [{name, description, default, …}]. */
async function listModels() {
  return (await (await api('v1/models')).json()).models;
}

/** Queues a generation of `file` with the given query parameters; answers the job ({id, state, …}). */
async function submitJob(file, params) {
  const query = new URLSearchParams(params).toString();
  const response = await api(`v1/jobs?${query}`, {
    method: 'POST',
    headers: { 'Content-Type': file.type || 'application/octet-stream' },
    body: file,
  });
  return response.json();
}

function cancelJob(id) {
  return api(`v1/jobs/${encodeURIComponent(id)}`, { method: 'DELETE' });
}

/** `dancer` (lead | follow) picks one skeleton for BVH, which holds only one. */
function resultPath(id, format, dancer) {
  const query = new URLSearchParams(dancer ? { format, dancer } : { format });
  return `v1/jobs/${encodeURIComponent(id)}/result?${query}`;
}

/**
 * Parses a text/event-stream body into {type, data} events (the WHATWG SSE framing: blocks
 * separated by a blank line, `event:` and `data:` fields, `:` comments). fetch() is used instead
 * of EventSource because EventSource cannot send the Authorization header.
 */
async function* serverSentEvents(response) {
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = '';
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += value.replace(/\r\n?/g, '\n');
    let blockEnd;
    while ((blockEnd = buffer.indexOf('\n\n')) >= 0) {
      const block = buffer.slice(0, blockEnd);
      buffer = buffer.slice(blockEnd + 2);
      let type = 'message';
      const data = [];
      for (const line of block.split('\n')) {
        const colon = line.indexOf(':');
        if (colon === 0) continue;
        const field = colon < 0 ? line : line.slice(0, colon);
        const fieldValue = colon < 0 ? '' : line.slice(colon + 1).replace(/^ /, '');
        if (field === 'event') type = fieldValue;
        else if (field === 'data') data.push(fieldValue);
      }
      if (data.length) yield { type, data: data.join('\n') };
    }
  }
}

/**
 * Follows a job until it is succeeded, failed or canceled, calling `onUpdate(job)` with every
 * snapshot ({state, progress 0–1, queue_position, error: {code, detail}}). Uses the event stream while it lasts
 * and polls after it ends or fails, so a dropped connection never strands the page. Answers the
 * final job as GET v1/jobs/{id} reports it.
 */
async function followJob(id, onUpdate) {
  const jobPath = `v1/jobs/${encodeURIComponent(id)}`;
  try {
    const stream = await api(`${jobPath}/events`, { headers: { Accept: 'text/event-stream' } });
    for await (const event of serverSentEvents(stream)) {
      const snapshot = JSON.parse(event.data);
      onUpdate(snapshot);
      if (TERMINAL_STATES.has(snapshot.state)) break;
    }
  } catch (error) {
    console.warn('job event stream unavailable, polling instead:', error);
  }
  for (;;) {
    const job = await (await api(jobPath)).json();
    onUpdate(job);
    if (TERMINAL_STATES.has(job.state)) return job;
    await new Promise((resolve) => setTimeout(resolve, POLL_INTERVAL_MS));
  }
}

// ---------------------------------------------------------------------------------------------
// Viewer

/**
 * Shows a GLB result (two skinned bodies, one animation clip; see server/crates/export) posed at
 * any time of the song. Time comes from outside (the audio clock), never from a clock of its own.
 */
class DuetViewer {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio);
    container.appendChild(this.renderer.domElement);

    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xe9ecf2);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8890a0, 2.5));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, 6, 4);
    this.scene.add(sun);
    this.scene.add(new THREE.GridHelper(10, 20, 0x9aa3b5, 0xc9cfdb));

    this.camera = new THREE.PerspectiveCamera(40, 16 / 9, 0.05, 100);
    this.camera.position.set(0, 1.6, 5);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 1, 0);

    this.mixer = null;
    this.duration_s = 0;
    this.content = null;
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const { clientWidth: width, clientHeight: height } = this.container;
    if (width === 0 || height === 0) return;
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
  }

  /** Replaces the shown dance with the GLB in `bytes` (an ArrayBuffer). */
  async show(bytes) {
    const gltf = await new GLTFLoader().parseAsync(bytes, '');
    if (this.content) this.scene.remove(this.content);
    this.content = gltf.scene;
    this.scene.add(gltf.scene);

    this.mixer = new THREE.AnimationMixer(gltf.scene);
    this.duration_s = 0;
    for (const clip of gltf.animations) {
      const action = this.mixer.clipAction(clip);
      // Play once and hold the last pose: the audio clock, not the mixer, decides the time.
      action.setLoop(THREE.LoopOnce, 1);
      action.clampWhenFinished = true;
      action.play();
      this.duration_s = Math.max(this.duration_s, clip.duration);
    }
    let bodies = 0;
    gltf.scene.traverse((node) => {
      if (node.isSkinnedMesh) bodies += 1;
    });
    this.container.dataset.dancers = String(bodies);
    this.seek(0);
    this.frameCamera();
  }

  /** Poses both dancers at `time_s` seconds of the song and draws them. */
  seek(time_s) {
    const clamped = Math.min(Math.max(time_s, 0), this.duration_s);
    if (this.mixer) this.mixer.setTime(clamped);
    this.container.dataset.animTime = clamped.toFixed(3);
    this.controls.update();
    this.renderer.render(this.scene, this.camera);
  }

  /** Points the camera at both dancers as they stand at the current time. */
  frameCamera() {
    const box = new THREE.Box3().setFromObject(this.content, true);
    if (box.isEmpty()) return;
    const centre = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length();
    this.controls.target.copy(centre);
    const distance = Math.max(size * 1.6, 2.5);
    this.camera.position.set(centre.x + distance * 0.5, centre.y + distance * 0.35, centre.z + distance);
    this.controls.update();
  }
}

// ---------------------------------------------------------------------------------------------
// Page

const form = document.getElementById('song-form');
const songInput = document.getElementById('song');
const modelSelect = document.getElementById('model');
const apiKeyInput = document.getElementById('api-key');
const generateButton = document.getElementById('generate');
const cancelButton = document.getElementById('cancel');
const progressBar = document.getElementById('progress');
const statusLine = document.getElementById('status');
const player = document.getElementById('player');
const downloads = document.getElementById('downloads');
const viewer = new DuetViewer(document.getElementById('viewer'));

/** The job whose result is shown (or being made), and the song's name for download file names. */
let current = { jobId: null, songName: 'dance' };

function setPhase(phase, message, { error = false } = {}) {
  document.body.dataset.phase = phase;
  statusLine.textContent = message;
  statusLine.classList.toggle('error', error);
}

function describe(job) {
  const percent = Math.round((job.progress ?? 0) * 100);
  if (job.state === 'queued') {
    const position = job.queue_position;
    return position > 0 ? `Waiting for a worker (${position} ahead).` : 'Waiting for a worker.';
  }
  if (job.state === 'running') return `Dancing… ${percent}%`;
  return job.state;
}

/** Query parameters of POST v1/jobs from the options form; empty fields mean the model default. */
function jobParameters() {
  const fieldIds = { model: 'model', seed: 'seed', steps: 'steps', guidance: 'guidance', duration_s: 'duration' };
  const params = {};
  for (const [name, id] of Object.entries(fieldIds)) {
    const value = document.getElementById(id).value.trim();
    if (value !== '') params[name] = value;
  }
  return params;
}

async function generate(file) {
  generateButton.disabled = true;
  downloads.hidden = true;
  progressBar.value = 0;
  current = { jobId: null, songName: file.name.replace(/\.[^.]+$/, '') || 'dance' };
  URL.revokeObjectURL(player.src);
  player.src = URL.createObjectURL(file);
  try {
    setPhase('uploading', `Uploading ${file.name}…`);
    const showSnapshot = (snapshot) => {
      progressBar.value = snapshot.progress ?? progressBar.value;
      if (!TERMINAL_STATES.has(snapshot.state)) setPhase(snapshot.state, describe(snapshot));
    };
    const job = await submitJob(file, jobParameters());
    current.jobId = job.id;
    cancelButton.hidden = false;
    showSnapshot(job);
    const final = await followJob(job.id, showSnapshot);
    cancelButton.hidden = true;
    if (final.state !== 'succeeded') {
      const reason = final.error?.detail || final.state;
      setPhase('failed', `The dance was not made: ${reason}`, { error: true });
      return;
    }
    setPhase('loading', 'Loading the dance…');
    const glb = await (await api(resultPath(job.id, 'glb'))).arrayBuffer();
    await viewer.show(glb);
    progressBar.value = 1;
    downloads.hidden = false;
    setPhase('ready', 'Ready: press play.');
    // Browsers may refuse to start sound without a recent click; the controls remain.
    await player.play().catch(() => {});
  } catch (error) {
    cancelButton.hidden = true;
    setPhase('failed', `Something went wrong: ${error.message}`, { error: true });
  } finally {
    generateButton.disabled = false;
  }
}

/** Saves one format of the current result through fetch(), so the API key is sent too. */
async function download(format, dancer) {
  try {
    const blob = await (await api(resultPath(current.jobId, format, dancer))).blob();
    const link = document.createElement('a');
    link.href = URL.createObjectURL(blob);
    link.download = dancer ? `${current.songName}-${dancer}.${format}` : `${current.songName}.${format}`;
    link.click();
    setTimeout(() => URL.revokeObjectURL(link.href), 10_000);
  } catch (error) {
    setPhase(document.body.dataset.phase, `Download failed: ${error.message}`, { error: true });
  }
}

async function fillModelPicker() {
  try {
    modelSelect.length = 1; // keep "server default"
    for (const model of await listModels()) {
      const option = new Option(model.description ? `${model.name} — ${model.description}` : model.name, model.name);
      option.selected = Boolean(model.default);
      modelSelect.add(option);
    }
  } catch (error) {
    console.warn('could not list models:', error);
  }
}

form.addEventListener('submit', (event) => {
  event.preventDefault();
  if (songInput.files.length) generate(songInput.files[0]);
});
cancelButton.addEventListener('click', () => {
  if (current.jobId) cancelJob(current.jobId).catch((error) => console.warn('cancel failed:', error));
});
downloads.addEventListener('click', (event) => {
  const { format, dancer } = event.target.dataset ?? {};
  if (format && current.jobId) download(format, dancer);
});
apiKeyInput.value = sessionStorage.getItem('duodance-api-key') || '';
apiKeyInput.addEventListener('change', () => {
  sessionStorage.setItem('duodance-api-key', apiKeyInput.value.trim());
  fillModelPicker();
});
player.addEventListener('playing', () => setPhase('playing', 'Playing.'));
player.addEventListener('pause', () => {
  if (document.body.dataset.phase === 'playing') setPhase('ready', 'Paused.');
});

// The audio element is the clock: every animation frame poses the dancers at its currentTime.
function renderLoop() {
  viewer.seek(player.currentTime);
  requestAnimationFrame(renderLoop);
}
requestAnimationFrame(renderLoop);
fillModelPicker();
