// Validates .glb/.gltf files with the Khronos glTF Validator (npm package `gltf-validator`) and
// fails on any error. Usage:
//   GLTF_VALIDATOR_PREFIX=DIR node scripts/validate-gltf.mjs FILE...
// where DIR is the `npm install --prefix DIR gltf-validator` folder (default: resolve normally).
// Prints one line per file (errors, warnings, infos, hints) and its first error and warning messages.
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import path from 'node:path';

const prefix = process.env.GLTF_VALIDATOR_PREFIX;
const require = createRequire(prefix ? path.join(path.resolve(prefix), 'node_modules', 'x.js') : import.meta.url);
const validator = require('gltf-validator');

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error('usage: node validate-gltf.mjs FILE...');
  process.exit(2);
}
let failed = 0;
for (const file of files) {
  let report;
  try {
    report = await validator.validateBytes(new Uint8Array(readFileSync(file)), { uri: path.basename(file), maxIssues: 0 });
  } catch (e) {
    console.error(`${file}: the validator could not read it: ${e}`);
    failed += 1;
    continue;
  }
  const i = report.issues;
  console.log(
    `${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints` +
      ` (validator ${report.validatorVersion})`,
  );
  // Severity 0 is an error, 1 a warning: the first 10 of them, then how many more.
  const shown = i.messages.filter((m) => m.severity <= 1);
  for (const m of shown.slice(0, 10)) {
    console.log(`  ${m.severity === 0 ? 'error' : 'warning'} ${m.code} at ${m.pointer ?? '-'}: ${m.message}`);
  }
  if (shown.length > 10) console.log(`  ... and ${shown.length - 10} more`);
  if (i.numErrors > 0) failed += 1;
}
if (failed > 0) {
  console.error(`${failed} of ${files.length} file(s) failed glTF validation`);
  process.exit(1);
}
