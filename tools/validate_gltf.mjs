// Validate a glTF 2.0 file (.glb or .gltf) with the Khronos glTF validator and print its JSON
// report on stdout. Exit status: 0 when the report has no errors, 1 when it has, 2 when the
// file could not be read or validated at all. External resources are not loaded.
//
//   node tools/validate_gltf.mjs model.glb
import { readFile } from "node:fs/promises";
import { basename } from "node:path";
import { validateBytes } from "gltf-validator";

const [file] = process.argv.slice(2);
if (!file) {
    console.error("usage: node tools/validate_gltf.mjs FILE.glb");
    process.exit(2);
}
try {
    const bytes = new Uint8Array(await readFile(file));
    const report = await validateBytes(bytes, {
        uri: basename(file),
        maxIssues: 0,  // report every issue
        externalResourceFunction: (uri) => Promise.reject(new Error(`external resource not allowed: ${uri}`)),
    });
    console.log(JSON.stringify(report, null, 2));
    process.exit(report.issues.numErrors > 0 ? 1 : 0);
} catch (error) {
    console.error(`cannot validate ${file}: ${error?.message ?? error}`);
    process.exit(2);
}
