// Validates a .glb with the Khronos glTF validator and prints its report as JSON on stdout.
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const path = process.argv[2];
const bytes = new Uint8Array(await readFile(path));
const report = await validator.validateBytes(bytes, { maxIssues: 1000 });
console.log(JSON.stringify(report));
