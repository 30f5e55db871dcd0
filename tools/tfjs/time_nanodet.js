// Times the original NanoDet graph in TF.js 4.22 (wasm backend, XNNPACK) on a preprocessed input:
// node time_nanodet.js DIR INPUT.f32 ITERS  ->  {"backend": ..., "threads": ..., "ms": [...]}
// DIR holds model/nanodet.json + nanodet.bin (tools/tfjs/setup.sh); INPUT is 1x3x416x416 float32 LE.
const fs = require('fs');
const path = require('path');
const tf = require('@tensorflow/tfjs');
const wasm = require('@tensorflow/tfjs-backend-wasm');

async function main() {
  const [dir, inputPath, itersArg] = process.argv.slice(2);
  const iters = parseInt(itersArg || '20', 10);
  const topology = JSON.parse(fs.readFileSync(path.join(dir, 'model/nanodet.json'), 'utf8'));
  const bin = fs.readFileSync(path.join(dir, 'model/nanodet.bin'));
  const handler = {
    load: async () => ({
      modelTopology: topology.modelTopology,
      weightSpecs: topology.weightsManifest[0].weights,
      weightData: bin.buffer.slice(bin.byteOffset, bin.byteOffset + bin.byteLength),
      format: topology.format,
      generatedBy: topology.generatedBy,
      convertedBy: topology.convertedBy,
      signature: topology.signature,
    }),
  };
  wasm.setWasmPaths(path.join(path.dirname(require.resolve('@tensorflow/tfjs-backend-wasm')), '/'));
  await tf.setBackend('wasm');
  await tf.ready();
  const model = await tf.loadGraphModel(handler);
  const raw = fs.readFileSync(inputPath);
  const data = new Float32Array(raw.buffer, raw.byteOffset, raw.byteLength / 4);
  const input = tf.tensor(data, [1, 3, 416, 416], 'float32');
  const run = async () => {
    const outs = model.execute(input);
    await Promise.all(outs.map((t) => t.data()));
    outs.forEach((t) => t.dispose());
  };
  for (let i = 0; i < 3; i++) await run();
  const ms = [];
  for (let i = 0; i < iters; i++) {
    const t = process.hrtime.bigint();
    await run();
    ms.push(Number(process.hrtime.bigint() - t) / 1e6);
  }
  const threads = wasm.getThreadsCount ? wasm.getThreadsCount() : 1;
  process.stdout.write(JSON.stringify({ backend: tf.getBackend(), threads, ms }));
}

main().catch((e) => {
  console.error(e && e.stack ? e.stack : String(e));
  process.exit(1);
});
