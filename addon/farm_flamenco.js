// SPDX-License-Identifier: GPL-3.0-or-later
// Lucent bake: a Flamenco 3 job type (docs/farm.md, "Flamenco"). Written by `farm.py flamenco`,
// which fills in ADDON and PYTHON; put it in the Manager's scripts/ folder.
//
// The same plan as farm.py submit: N tasks, task K running the CLI with --chunk K/N (the CLI's
// near-equal contiguous parts), and a finalize task, after all of them, that verifies every frame
// and writes DIR/farm/manifest.json. Checked with node against farm.py's plan
// (tests/farm/test_flamenco.py); not run on a Flamenco Manager.

const ADDON = "@ADDON@";   // the add-on folder on the Workers (holds cli.py and farm.py)
const PYTHON = "@PYTHON@"; // Python with numpy on the Workers, for the finalize task

const JOB_TYPE = {
  label: "Lucent Bake",
  description: "Bake Lucent radiance caches for a frame range in chunks, then verify them",
  settings: [
    {key: "frames", type: "string", required: true, eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
     evalInfo: {showLinkButton: true, description: "Scene frame range"},
     description: "Frames to bake: '1-24', '7', '1-10,20-24'"},
    {key: "chunks", type: "int32", default: 8, propargs: {min: 1}, description: "Number of tasks (N)"},
    {key: "out", type: "string", subtype: "dir_path", required: true,
     description: "Shared output folder of the cache (the CLI's --out)"},
    {key: "resolution", type: "int32", default: 0, propargs: {min: 0, max: 2048},
     description: "Voxels along each object's longest side (0: the scene's quality)"},
    {key: "blendfile", type: "string", required: true, visible: "web",
     description: "Path of the file to bake"},
  ],
};

// '1-24', '5', '1-10,20-24' -> sorted unique frames (sequence.parse_frames, farm.parse_frames).
function parseFrames(text) {
  const frames = new Set();
  for (let part of String(text).split(",")) {
    part = part.trim();
    const i = part.indexOf("-", 1);
    let a, b;
    if (i > 0) {
      a = Number(part.slice(0, i));
      b = Number(part.slice(i + 1));
    } else {
      a = b = Number(part);
    }
    if (part === "" || !Number.isInteger(a) || !Number.isInteger(b) || b < a) {
      throw `bad frame range '${part}' (use A-B, A or A-B,C-D)`;
    }
    for (let f = a; f <= b; f++) frames.add(f);
  }
  return Array.from(frames).sort((x, y) => x - y);
}

// The K-th of N parts is frames[(K-1)m/N : Km/N] (sequence.chunk_frames, farm.chunk_plan).
function chunkPlan(frames, n) {
  const m = frames.length;
  if (!(n >= 1 && n <= m)) throw `chunks must be in [1, ${m}] for ${m} frames, got ${n}`;
  const plan = [];
  for (let k = 1; k <= n; k++) {
    plan.push(frames.slice(Math.floor((k - 1) * m / n), Math.floor(k * m / n)));
  }
  return plan;
}

function compileJob(job) {
  const s = job.settings;
  const frames = parseFrames(s.frames);
  const n = Number(s.chunks);
  const plan = chunkPlan(frames, n);
  const cliArgs = ["--frames", String(s.frames), "--out", s.out];
  if (s.resolution > 0) cliArgs.push("--resolution", String(s.resolution));

  const bakeTasks = [];
  plan.forEach((part, i) => {
    const k = i + 1;
    const task = author.Task(`bake-${k}of${n}-frames-${part[0]}-${part[part.length - 1]}`, "blender");
    task.addCommand(author.Command("blender-render", {
      exe: "{blender}",
      exeArgs: "-b",
      argsBefore: [],
      blendfile: s.blendfile,
      args: ["--factory-startup", "-noaudio", "--python-exit-code", "1", "-P", `${ADDON}/cli.py`, "--"]
        .concat(cliArgs, ["--chunk", `${k}/${n}`]),
    }));
    job.addTask(task);
    bakeTasks.push(task);
  });

  // finalize reads DIR/farm/job.json, which `farm.py submit --dry-run` writes: the plan task.
  const planTask = author.Task("plan", "misc");
  const planArgs = [`${ADDON}/farm.py`, "submit", s.blendfile, "--frames", String(s.frames), "--chunks", String(n),
                    "--out", s.out, "--dry-run", "--force"];
  if (s.resolution > 0) planArgs.push("--resolution", String(s.resolution));
  planTask.addCommand(author.Command("exec", {exe: PYTHON, args: planArgs}));
  job.addTask(planTask);
  for (const t of bakeTasks) t.addDependency(planTask);

  const finalize = author.Task("finalize", "misc");
  finalize.addCommand(author.Command("exec", {exe: PYTHON, args: [`${ADDON}/farm.py`, "finalize", s.out]}));
  for (const t of bakeTasks) finalize.addDependency(t);
  job.addTask(finalize);
}
