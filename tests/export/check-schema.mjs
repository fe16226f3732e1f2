// Validates JSON dance documents against the `Dance` schema of openapi.yaml (JSON Schema
// 2020-12, as OpenAPI 3.1 uses), so the documented schema and the encoder cannot drift apart.
//   node check-schema.mjs openapi.yaml DOC.json ...
import { readFile } from "node:fs/promises";
import Ajv2020 from "ajv/dist/2020.js";
import { parse } from "yaml";

const [openapiPath, ...documents] = process.argv.slice(2);
if (!openapiPath || documents.length === 0) {
  console.error("usage: node check-schema.mjs openapi.yaml DOC.json...");
  process.exit(2);
}
const openapi = parse(await readFile(openapiPath, "utf8"));
// The schemas refer to each other as "#/components/schemas/…": keep that tree around the root.
const schema = { $id: "openapi", $ref: "#/components/schemas/Dance", components: openapi.components };
// strict: false because `components` and OpenAPI's `example`-style keys are not JSON Schema keywords.
const validate = new Ajv2020({ strict: false, allErrors: true }).compile(schema);

let failed = 0;
for (const file of documents) {
  const document = JSON.parse(await readFile(file, "utf8"));
  if (validate(document)) {
    console.log(`ok   ${file} matches openapi.yaml#/components/schemas/Dance`);
  } else {
    failed += 1;
    console.log(`FAIL ${file}:`);
    for (const e of validate.errors.slice(0, 20)) console.log(`     ${e.instancePath || "/"} ${e.message}`);
  }
}
process.exit(failed === 0 ? 0 : 1);
