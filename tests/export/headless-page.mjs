// The harness of the browser checks (three-playback.mjs, three-vrm.mjs): serves one page, the
// files it may fetch and the page-side helpers of browser/ (at /harness/) from 127.0.0.1, opens it
// in headless Debian Chromium (playwright-core, WebGL on SwiftShader), waits until the page sets
// `window.result`, saves a screenshot and returns the result with the page's errors.
import { createServer } from "node:http";
import { readFile, mkdir } from "node:fs/promises";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

// The page-side helpers every check may import from `/harness/` (browser/render.js).
const HARNESS = path.join(path.dirname(fileURLToPath(import.meta.url)), "browser");

const MIME = {
  ".html": "text/html", ".js": "text/javascript", ".json": "application/json",
  ".glb": "model/gltf-binary", ".vrm": "model/gltf-binary", ".vrma": "model/gltf-binary",
};

// page: the HTML served at `/`; files: exact paths → files; folders: path prefixes → folders
// (nothing outside them is served); onConsole(message, failures): optional, sees every console
// message. Returns { result, failures }: `result` is the page's `window.result`, `failures` the
// page errors (and what onConsole added).
export async function runPage({ page: html, files = {}, folders = {}, screenshotPath, onConsole }) {
  const server = createServer(async (req, res) => {
    try {
      const url = new URL(req.url, "http://localhost");
      if (url.pathname === "/") {
        res.writeHead(200, { "content-type": MIME[".html"] });
        return res.end(html);
      }
      if (url.pathname === "/favicon.ico") {
        res.writeHead(204);
        return res.end();
      }
      let file = files[url.pathname];
      const served = { "/harness/": HARNESS, ...folders };
      const prefix = file ? undefined : Object.keys(served).find((p) => url.pathname.startsWith(p));
      if (prefix) {
        const base = served[prefix];
        file = path.join(base, path.normalize(decodeURIComponent(url.pathname.slice(prefix.length))));
        if (!file.startsWith(base + path.sep)) throw new Error("outside the served folder");
      }
      if (!file) throw new Error("not found");
      const body = await readFile(file);
      res.writeHead(200, { "content-type": MIME[path.extname(file)] ?? "application/octet-stream" });
      res.end(body);
    } catch {
      res.writeHead(404);
      res.end();
    }
  });
  await new Promise((resolve) => server.listen(0, "127.0.0.1", resolve));
  const port = server.address().port;

  const failures = [];
  const browser = await chromium.launch({
    executablePath: "/usr/bin/chromium",
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--no-first-run", "--disable-sync",
           // WebGL without a GPU runs on SwiftShader, which Chromium only enables when asked.
           "--enable-unsafe-swiftshader"],
  });
  try {
    const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
    page.on("pageerror", (e) => failures.push(`page error: ${e.message}`));
    if (onConsole) page.on("console", (m) => onConsole(m, failures));
    await page.goto(`http://127.0.0.1:${port}/`);
    await page.waitForFunction(() => window.result !== undefined, null, { timeout: 120_000 });
    const result = await page.evaluate(() => window.result);
    await mkdir(path.dirname(screenshotPath), { recursive: true });
    await page.screenshot({ path: screenshotPath });
    return { result, failures };
  } finally {
    await browser.close();
    server.close();
  }
}
