// GLB files through the Khronos glTF validator and three.js's GLTFLoader, for tests/build.rs.
//
//   node glb_check.mjs validate FILE...   one JSON line per file: {file, errors, warnings, messages}
//   node glb_check.mjs three FILE...      one JSON line per file: {file, names, frames: [[x, y, z] per joint]}
//
// `three` plays the file's first animation with an AnimationMixer at each key time of its
// first channel and reads every skin joint's world position (Object3D.getWorldPosition).
// Run with NODE_PATH unset: the modules come from the folder given in UVU_NPM (npm install
// --prefix there).
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { pathToFileURL } from "node:url";

const prefix = process.env.UVU_NPM;
const require = createRequire(`${prefix}/node_modules/`);
const [mode, ...files] = process.argv.slice(2);

if (mode === "validate") {
  const validator = require("gltf-validator");
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(readFileSync(file)));
    const issues = report.issues;
    const messages = issues.messages.filter((m) => m.severity <= 1).map((m) => `${m.code}: ${m.message}`);
    console.log(JSON.stringify({ file, errors: issues.numErrors, warnings: issues.numWarnings, messages }));
  }
} else if (mode === "three") {
  const url = (p) => pathToFileURL(`${prefix}/node_modules/three/${p}`).href;
  const THREE = await import(url("build/three.module.js"));
  const { GLTFLoader } = await import(url("examples/jsm/loaders/GLTFLoader.js"));
  for (const file of files) {
    const bytes = readFileSync(file);
    const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
    const gltf = await new GLTFLoader().parseAsync(data, "");
    const joints = await gltf.parser.getDependency("skin", 0).then((s) => s.bones ?? s.joints);
    const clip = gltf.animations[0];
    const mixer = new THREE.AnimationMixer(gltf.scene);
    const action = mixer.clipAction(clip);
    action.setLoop(THREE.LoopOnce); // a looping action wraps its last key back to the first
    action.clampWhenFinished = true;
    action.play();
    const out = [];
    const v = new THREE.Vector3();
    for (const t of clip.tracks[0].times) {
      mixer.setTime(t);
      gltf.scene.updateMatrixWorld(true);
      out.push(joints.map((j) => j.getWorldPosition(v).toArray()));
    }
    console.log(JSON.stringify({ file, names: joints.map((j) => j.name), frames: out }));
  }
} else {
  console.error("usage: node glb_check.mjs validate|three FILE...");
  process.exit(2);
}
