// Runs Khronos glTF-Validator (npm gltf-validator, a library) over the files given and
// prints a JSON array of its reports, one per file, in order. External resources are read
// relative to each file, as its command line does. Used by Lacquer's parity test and
// benchmark; installed by scripts/setup.
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const validator = require('./node_modules/gltf-validator');

const reports = [];
for (const file of process.argv.slice(2)) {
  const dir = path.dirname(file);
  const externalResourceFunction = (uri) =>
    new Promise((resolve, reject) => {
      try {
        resolve(new Uint8Array(readFileSync(path.resolve(dir, decodeURIComponent(uri)))));
      } catch (e) {
        reject(e.toString());
      }
    });
  try {
    const bytes = new Uint8Array(readFileSync(file));
    reports.push(await validator.validateBytes(bytes, { uri: file, maxIssues: 0, externalResourceFunction }));
  } catch (e) {
    reports.push({ uri: file, error: String(e) });
  }
}
process.stdout.write(JSON.stringify(reports) + '\n');
