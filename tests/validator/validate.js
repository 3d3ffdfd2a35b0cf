// Validate glTF files with the Khronos glTF-Validator, in one node process.
// Usage: node validate.js FILE...   Prints one JSON object: {FILE: report summary}.
// External resources are resolved relative to each file; exit 0 unless the
// validator itself could not run.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function validate(file) {
  const dir = path.dirname(file);
  const data = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      fs.promises.readFile(path.join(dir, decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const issues = report.issues;
  return {
    numErrors: issues.numErrors,
    numWarnings: issues.numWarnings,
    numInfos: issues.numInfos,
    numHints: issues.numHints,
    messages: issues.messages
      .filter((m) => m.severity <= 1)
      .map((m) => ({ code: m.code, severity: m.severity, pointer: m.pointer || '', message: m.message })),
  };
}

(async () => {
  const out = {};
  for (const file of process.argv.slice(2)) {
    try {
      out[file] = await validate(file);
    } catch (err) {
      out[file] = { numErrors: 1, numWarnings: 0, messages: [{ code: 'VALIDATOR_FAILED', severity: 0, pointer: '', message: String(err) }] };
    }
  }
  process.stdout.write(JSON.stringify(out));
})();
