// Runs the Khronos glTF-Validator on each file given and fails unless every report has
// 0 errors and 0 warnings (infos and hints are printed, not counted as failures).
//   node validate.mjs FILE.gltf FILE.glb ...
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node validate.mjs FILE...");
  process.exit(2);
}

let failed = 0;
for (const file of files) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 100,
    // Our assets embed their buffer; any external reference is itself a defect.
    externalResourceFunction: (uri) => Promise.reject(new Error(`unexpected external resource ${uri}`)),
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  const ok = numErrors === 0 && numWarnings === 0;
  console.log(`${ok ? "ok  " : "FAIL"} ${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos, ${numHints} hints`);
  for (const m of messages) {
    console.log(`     [${["error", "warning", "info", "hint"][m.severity]}] ${m.code} ${m.pointer ?? ""}: ${m.message}`);
  }
  if (!ok) failed += 1;
}
process.exit(failed === 0 ? 0 : 1);
