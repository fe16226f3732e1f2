// Browser test of the page at `/` (server/web/), as a person would use it: choose a short song,
// generate, watch the progress bar, see both dancers move with the music, download the results.
// Runs Debian's chromium through playwright-core against a live `duodance serve` on 127.0.0.1:0.
//
//   DUODANCE_URL         test a server that is already running instead of starting one
//   DUODANCE_BIN         server binary (default target/release/duodance)
//   DUODANCE_MODELS_DIR  models to serve (default tests/fixtures/models, the tiny test model)
//   CHROMIUM             browser executable (default /usr/bin/chromium)
// A screenshot of the playing page goes to target/ci-artifacts/web-page.png.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const fromRepo = (p) => path.resolve(repo, p);
const serverBin = fromRepo(process.env.DUODANCE_BIN ?? 'target/release/duodance');
const modelsDir = fromRepo(process.env.DUODANCE_MODELS_DIR ?? 'tests/fixtures/models');
const chromiumPath = process.env.CHROMIUM ?? '/usr/bin/chromium';
const song = fromRepo('../shared/music/tracks/short_6s_22k_mono_chromium-bsu_music-game.wav');
const notAudio = fromRepo('../shared/music/edge/edge_not-audio_text.mp3');
const artifacts = fromRepo('target/ci-artifacts');
/**
 * Diffusion steps: enough for the tiny test model to take a few seconds on a 6 s song, so the
 * page has progress to show between queued and done (its default of 10 finishes first).
 */
const STEPS_TO_WATCH = '60';
/** Where only the outcome matters. */
const FEW_STEPS = '2';
/**
 * Long enough to press Cancel while it runs: the most steps a request may ask for, on a 30-s
 * song (about a minute for the tiny model).
 */
const STEPS_TO_CANCEL = '200';
const longSong = fromRepo('../shared/music/tracks/swing_openmsx_moo-moo-boogie_48k_30s.wav');
/** How far the animation clock may trail the audio clock, seconds (one rendered frame at ~10 fps). */
const SYNC_TOLERANCE_S = 0.15;

let server;
let baseUrl;
let browser;
let dataDir;

/** Servers started by this file, stopped after the tests. */
const servers = [];

/**
 * Starts `duodance serve` on a free port with `extraArgs` and resolves with its URL, read from
 * its JSON log.
 */
function startServer(extraArgs = []) {
  const dataDir = mkdtempSync(path.join(tmpdir(), 'duodance-web-test-'));
  const args = ['serve', '--listen', '127.0.0.1:0', '--models-dir', modelsDir, '--data-dir', dataDir, ...extraArgs];
  const server = spawn(serverBin, args, {
    // From the repository root, where the server finds .ort/libonnxruntime.so by default.
    cwd: repo,
    env: { ...process.env, DUODANCE_LOG_FORMAT: 'json', DUODANCE_WORKERS: '1' },
    stdio: ['ignore', 'inherit', 'pipe'],
  });
  servers.push({ server, dataDir });
  return new Promise((resolve, reject) => {
    let log = '';
    const timer = setTimeout(() => reject(new Error(`server did not start in 60 s:\n${log}`)), 60_000);
    server.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`server exited with ${code}:\n${log}`));
    });
    server.stderr.setEncoding('utf8');
    server.stderr.on('data', (chunk) => {
      log += chunk;
      for (const line of log.split('\n')) {
        let entry;
        try {
          entry = JSON.parse(line);
        } catch {
          continue;
        }
        const address = entry.fields?.address;
        if (entry.fields?.message === 'listening' && address) {
          clearTimeout(timer);
          resolve(`http://${address}/`);
        }
      }
    });
  });
}

/** Chooses `file`, sets the options, presses Generate and waits until the page settles. */
async function generateOnPage(page, file, { steps = FEW_STEPS, apiKey } = {}) {
  await page.setInputFiles('#song', file);
  await page.$eval('details', (options) => {
    options.open = true;
  });
  await page.fill('#steps', steps);
  if (apiKey) {
    await page.fill('#api-key', apiKey);
    await page.dispatchEvent('#api-key', 'change');
  }
  await page.click('#generate');
  await page.waitForFunction(() => ['playing', 'ready', 'failed'].includes(document.body.dataset.phase), null, {
    timeout: 180_000,
  });
  return page.getAttribute('body', 'data-phase');
}

before(async () => {
  baseUrl = process.env.DUODANCE_URL ?? (await startServer());
  browser = await chromium.launch({
    executablePath: chromiumPath,
    // Root in CI needs --no-sandbox; SwiftShader gives WebGL without a GPU; audio may start
    // without a click, as it would after the user's click on "Generate".
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--autoplay-policy=no-user-gesture-required'],
  });
});

after(async () => {
  await browser?.close();
  for (const { server, dataDir } of servers) {
    server.kill('SIGTERM');
    rmSync(dataDir, { recursive: true, force: true });
  }
});

test('a song becomes a dance that plays with the music and downloads', { timeout: 240_000 }, async () => {
  const context = await browser.newContext({ acceptDownloads: true, viewport: { width: 1100, height: 1000 } });
  const page = await context.newPage();
  const pageErrors = [];
  page.on('pageerror', (error) => pageErrors.push(error.message));
  // Record every phase and progress value the page shows, however briefly.
  await page.addInitScript(() => {
    window.__seen = { phases: [], progress: [] };
    document.addEventListener('DOMContentLoaded', () => {
      const bar = document.getElementById('progress');
      const observer = new MutationObserver(() => {
        const phase = document.body.dataset.phase;
        if (window.__seen.phases.at(-1) !== phase) window.__seen.phases.push(phase);
        window.__seen.progress.push(Number(bar.value));
      });
      observer.observe(document.body, { attributes: true, attributeFilter: ['data-phase'] });
      observer.observe(bar, { attributes: true, attributeFilter: ['value'] });
    });
  });

  await page.goto(baseUrl);
  assert.equal(await page.title(), 'DuoDance');
  const phase = await generateOnPage(page, song, { steps: STEPS_TO_WATCH });
  assert.notEqual(phase, 'failed', `the page reports: ${await page.textContent('#status')}`);

  const seen = await page.evaluate(() => window.__seen);
  assert.deepEqual(seen.phases.slice(0, 2), ['uploading', 'queued'], `phases: ${seen.phases}`);
  assert.ok(seen.phases.includes('running'), `phases: ${seen.phases}`);
  assert.ok(seen.progress.some((value) => value > 0 && value < 1), `progress shown: ${seen.progress}`);
  assert.equal(await page.$eval('#progress', (bar) => bar.value), 1);
  assert.equal(await page.getAttribute('#viewer', 'data-dancers'), '2');

  // Playback: the audio clock runs and the dance follows it.
  await page.waitForFunction(() => document.getElementById('player').currentTime > 1.0, null, { timeout: 20_000 });
  const clocks = await page.evaluate(
    () =>
      new Promise((resolve) =>
        requestAnimationFrame(() =>
          requestAnimationFrame(() => {
            const audio = document.getElementById('player');
            resolve({ audio: audio.currentTime, anim: Number(document.getElementById('viewer').dataset.animTime) });
          }),
        ),
      ),
  );
  assert.ok(clocks.anim > 0.5, `the animation clock is at ${clocks.anim} s`);
  assert.ok(Math.abs(clocks.audio - clocks.anim) < SYNC_TOLERANCE_S, `audio ${clocks.audio} s, dance ${clocks.anim} s`);

  mkdirSync(artifacts, { recursive: true });
  await page.screenshot({ path: path.join(artifacts, 'web-page.png'), fullPage: true });

  // Downloads, each recognisable by its format's own signature.
  const download = async (selector, extension) => {
    const [file] = await Promise.all([page.waitForEvent('download'), page.click(`#downloads ${selector}`)]);
    assert.equal(path.extname(file.suggestedFilename()), extension);
    return readFileSync(await file.path());
  };
  const glb = await download('[data-format=glb]', '.glb');
  assert.equal(glb.subarray(0, 4).toString('latin1'), 'glTF');
  assert.equal(glb.readUInt32LE(8), glb.length, 'GLB header length = file length');
  for (const dancer of ['lead', 'follow']) {
    const bvh = await download(`[data-format=bvh][data-dancer=${dancer}]`, '.bvh');
    assert.match(bvh.toString('utf8'), /^HIERARCHY\s+ROOT /);
  }
  const json = JSON.parse((await download('[data-format=json]', '.json')).toString('utf8'));
  assert.deepEqual(Object.keys(json.dancers), ['lead', 'follow']);
  assert.equal(json.fps, 30);

  assert.deepEqual(pageErrors, []);
  await context.close();
});

test('an upload that is not audio shows the server\'s reason', { timeout: 60_000 }, async () => {
  const page = await browser.newPage();
  await page.goto(baseUrl);
  assert.equal(await generateOnPage(page, notAudio), 'failed');
  // The same upload straight to the API: the page must show the reason the API gives, whether
  // the submission itself is refused (problem+json) or the job fails (its `error`).
  const submitted = await page.request.post(`${baseUrl}v1/jobs`, {
    headers: { 'Content-Type': 'audio/mpeg' },
    data: readFileSync(notAudio),
  });
  let reason = submitted.ok() ? null : await submitted.json();
  if (submitted.ok()) {
    const { id } = await submitted.json();
    for (let tries = 0; !reason && tries < 100; tries += 1) {
      const job = await (await page.request.get(`${baseUrl}v1/jobs/${id}`)).json();
      if (job.state === 'failed') reason = job.error;
      else await new Promise((resolve) => setTimeout(resolve, 100));
    }
  }
  assert.equal(reason?.code, 'not_audio');
  const status = await page.textContent('#status');
  assert.ok(status.includes(reason.detail), `page: "${status}", API: "${reason.detail}"`);
  assert.equal(await page.getAttribute('#status', 'class'), 'error');
  assert.equal(await page.isDisabled('#generate'), false, 'the form is usable again');
  await page.close();
});

test('with API keys the page works once the key is entered', { skip: Boolean(process.env.DUODANCE_URL) && 'needs a server of its own' }, async () => {
  const key = 'web-test-key';
  const url = await startServer(['--api-keys', key]);
  const page = await browser.newPage();
  await page.goto(url);
  assert.equal(await generateOnPage(page, song), 'failed', 'no key: refused');
  // The problem's detail for `unauthorized` (server/src/http/problem.rs).
  assert.match(await page.textContent('#status'), /bearer token/);
  assert.equal(await generateOnPage(page, song, { apiKey: key }), 'playing', await page.textContent('#status'));
  await page.close();
});

test('Cancel stops a running job and says so', async () => {
  const page = await browser.newPage();
  await page.goto(baseUrl);
  await page.setInputFiles('#song', longSong);
  await page.$eval('details', (options) => {
    options.open = true;
  });
  await page.fill('#steps', STEPS_TO_CANCEL);
  await page.click('#generate');
  await page.waitForFunction(() => document.body.dataset.phase === 'running', null, { timeout: 30_000 });
  await page.click('#cancel');
  await page.waitForFunction(() => document.body.dataset.phase === 'failed', null, { timeout: 30_000 });
  assert.match(await page.textContent('#status'), /cancel/);
  assert.equal(await page.isHidden('#cancel'), true);
  await page.close();
});
