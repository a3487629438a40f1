// Runs ruff (the npm package @astral-sh/ruff-wasm-nodejs) over files: node ruff_wasm.mjs MODULE_DIR
// CONFIG_JSON FILE... Prints one line per finding (path:row:col: CODE message) and exits 1 if any.
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import path from 'node:path';

const [moduleDir, configJson, ...files] = process.argv.slice(2);
const require = createRequire(path.join(moduleDir, 'noop.js'));
const { Workspace } = require('@astral-sh/ruff-wasm-nodejs');
const config = JSON.parse(configJson);
const ignores = config['lucent-per-file-ignores'] || [];
delete config['lucent-per-file-ignores'];
const ws = new Workspace(config, 0);
let count = 0;
for (const file of files) {
  const skip = new Set(ignores.filter(([re]) => new RegExp(re).test(file)).flatMap(([, codes]) => codes));
  for (const d of ws.check(readFileSync(file, 'utf8'))) {
    const code = d.code || 'E999';
    if ([...skip].some((c) => code.startsWith(c))) continue;
    console.log(`${file}:${d.start_location.row}:${d.start_location.column}: ${code} ${d.message}`);
    count += 1;
  }
}
process.exit(count ? 1 : 0);
