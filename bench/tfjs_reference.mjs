// Runs a TF.js graph model with TensorFlow.js itself (pure-JS CPU backend, node) on a raw float32
// input and writes its outputs, so perception.tfjs can be compared with the reference
// implementation (bench/bench_tfjs_reader.py drives it). Not part of the product: node and
// @tensorflow/tfjs are needed only for this check (npm install @tensorflow/tfjs@4).
//   node bench/tfjs_reference.mjs MODEL.json INPUT.f32 H,W,C OUTDIR OUTPUT...
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";

const require = createRequire(path.join(process.cwd(), "noop.js"));
const tf = require("@tensorflow/tfjs");

const [modelPath, inputPath, shapeText, outDir, ...outputs] = process.argv.slice(2);
const doc = JSON.parse(fs.readFileSync(modelPath, "utf8"));
const dir = path.dirname(modelPath);
const specs = doc.weightsManifest.flatMap((g) => g.weights);
const data = Buffer.concat(doc.weightsManifest.flatMap((g) => g.paths.map((p) => fs.readFileSync(path.join(dir, p)))));
const weights = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
await tf.setBackend("cpu");
const model = await tf.loadGraphModel(tf.io.fromMemory({ modelTopology: doc.modelTopology, weightSpecs: specs,
  weightData: weights, format: doc.format, generatedBy: doc.generatedBy, convertedBy: doc.convertedBy,
  signature: doc.signature }));
const raw = fs.readFileSync(inputPath);
const input = tf.tensor(new Float32Array(raw.buffer, raw.byteOffset, raw.byteLength / 4),
  shapeText.split(",").map(Number).length === 3 ? [1, ...shapeText.split(",").map(Number)] : shapeText.split(",").map(Number));
const result = await model.executeAsync(input, outputs);
const list = Array.isArray(result) ? result : [result];
fs.mkdirSync(outDir, { recursive: true });
list.forEach((t, i) => {
  fs.writeFileSync(path.join(outDir, `${i}.f32`), Buffer.from(t.dataSync().buffer));
  fs.writeFileSync(path.join(outDir, `${i}.shape`), JSON.stringify(t.shape));
});
console.log(`tfjs ${tf.version.tfjs}, backend ${tf.getBackend()}: wrote ${list.length} outputs to ${outDir}`);
