// Validates glTF/GLB files with the Khronos glTF validator (npm `gltf-validator`).
// Usage: NODE_PATH=<node_modules> node gltf_validate.js FILE...
// Prints one JSON line per file (errors, warnings, infos, the first messages);
// exits 1 when any file has an error.
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

(async () => {
  let bad = 0;
  for (const file of process.argv.slice(2)) {
    const data = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(data, {
      uri: path.basename(file),
      externalResourceFunction: (uri) =>
        new Promise((resolve, reject) => {
          fs.readFile(path.join(path.dirname(file), decodeURIComponent(uri)), (err, d) =>
            err ? reject(err.toString()) : resolve(new Uint8Array(d)));
        }),
    });
    const i = report.issues;
    console.log(JSON.stringify({
      file,
      errors: i.numErrors,
      warnings: i.numWarnings,
      infos: i.numInfos,
      messages: i.messages.filter((m) => m.severity <= 1).slice(0, 10)
        .map((m) => `${m.code} ${m.pointer || ""}: ${m.message}`),
    }));
    if (i.numErrors > 0) bad += 1;
  }
  process.exit(bad ? 1 : 0);
})().catch((e) => { console.error(e); process.exit(2); });
