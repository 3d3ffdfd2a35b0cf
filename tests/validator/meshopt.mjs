// The test oracle for tweenkit's meshopt decoder: meshoptimizer's own decoder and encoder (npm).
// Reads one JSON array of jobs on stdin and prints one JSON array of results, in order:
//   {"op": "decode", "data": base64, "count", "stride", "mode", "filter"} -> {"data": base64} or {"error": text}
//   {"op": "encode", "data": base64 (raw bytes), "count", "stride", "mode", "version", "level"?} -> {"data": base64}
//        (with "level", ATTRIBUTES at that compression level 0-3, by encodeVertexBufferLevel)
//   {"op": "filter", "kind": "oct"|"quat"|"exp"|"color", "floats": [...], "count", "stride", "bits", "mode"?}
//        -> {"data": base64 (filtered bytes, to be encoded as ATTRIBUTES)}
'use strict';
import { MeshoptDecoder } from 'meshoptimizer/decoder';
import { MeshoptEncoder } from 'meshoptimizer/encoder';

const b64 = (u8) => Buffer.from(u8.buffer, u8.byteOffset, u8.byteLength).toString('base64');
const bytes = (s) => new Uint8Array(Buffer.from(s, 'base64'));

async function main() {
  const chunks = [];
  for await (const c of process.stdin) chunks.push(c);
  const jobs = JSON.parse(Buffer.concat(chunks).toString('utf8'));
  await MeshoptDecoder.ready;
  await MeshoptEncoder.ready;
  const out = jobs.map((job) => {
    try {
      if (job.op === 'decode') {
        const target = new Uint8Array(job.count * job.stride);
        MeshoptDecoder.decodeGltfBuffer(target, job.count, job.stride, bytes(job.data), job.mode, job.filter || 'NONE');
        return { data: b64(target) };
      }
      if (job.op === 'encode' && job.level !== undefined) {
        return { data: b64(MeshoptEncoder.encodeVertexBufferLevel(bytes(job.data), job.count, job.stride, job.level, job.version)) };
      }
      if (job.op === 'encode') {
        return { data: b64(MeshoptEncoder.encodeGltfBuffer(bytes(job.data), job.count, job.stride, job.mode, job.version)) };
      }
      if (job.op === 'filter') {
        const f = { oct: 'encodeFilterOct', quat: 'encodeFilterQuat', exp: 'encodeFilterExp', color: 'encodeFilterColor' }[job.kind];
        const args = job.mode === undefined ? [] : [job.mode];  // exp: 'Separate', 'SharedVector', ...
        return { data: b64(MeshoptEncoder[f](new Float32Array(job.floats), job.count, job.stride, job.bits, ...args)) };
      }
      return { error: `unknown op ${job.op}` };
    } catch (err) {
      return { error: String(err) };
    }
  });
  process.stdout.write(JSON.stringify(out));
}

main();
