// Loads a Flamenco job type and runs its compileJob with the job settings given as JSON (argv[3]),
// with the author API a job type calls (author.Task, author.Command, task.addCommand/addDependency,
// job.addTask, print) recorded into plain objects; prints {"job_type": ..., "tasks": [...]} as JSON.
// This is a stand-in for Flamenco Manager's JavaScript runtime (goja), not Flamenco itself.
"use strict";
const fs = require("fs");
const vm = require("vm");

const [file, settingsJson] = process.argv.slice(2);
const tasks = [];
const author = {
  Task(name, type) {
    const t = {name, type, commands: [], dependencies: []};
    return {
      _t: t,
      addCommand(cmd) { t.commands.push(cmd); },
      addDependency(other) { t.dependencies.push(other._t.name); },
    };
  },
  Command(type, parameters) {
    if (typeof type !== "string" || typeof parameters !== "object") throw "bad author.Command call";
    return {type, parameters};
  },
};
const job = {settings: JSON.parse(settingsJson), addTask(task) { tasks.push(task._t); }};
const context = vm.createContext({author, print: (...a) => process.stderr.write(a.join(" ") + "\n")});
vm.runInContext(fs.readFileSync(file, "utf8") + "\n;this.JOB_TYPE = JOB_TYPE; this.compileJob = compileJob;", context,
                {filename: file});
let error = null;
try {
  context.compileJob(job);
} catch (e) {
  error = String(e);
}
process.stdout.write(JSON.stringify({job_type: context.JOB_TYPE, tasks, error}));
