// A stand-in for Flamenco Manager 3.x's job compiler, under Node, behaving as the Manager does
// (internal/manager/job_compilers, read from its sources) rather than as one would like it to:
//   - the script runs in strict mode, in a context with the Manager's globals only: author
//     (Task, Command), print, alert, path (basename, dirname, join, stem), process (platform, cwd),
//     formatTimestampLocal; no console, no require;
//   - job.settings is exactly what was submitted: no defaults filled, `required` not enforced,
//     no type checks (all of that is the job type's own business, see readSettings());
//   - author.Command passes any command name and parameters through (only the Worker knows its
//     commands; tests/core/test_flamenco.py checks them against the Worker's command table);
//   - job.addTask(task) stores a copy of the task: commands or dependencies added after it are lost;
//   - a dependency on a task that is not in the job fails, as storing such a job does.
// The ECMAScript features goja lacks are not refused here: the goja harness
// (farm/flamenco/goja_harness, tools/goja.sh) compiles the script in the Manager's engine.
//
// usage: node flamenco_standin.js JOB_SCRIPT.js SETTINGS.json  ->  JSON of the compiled job on stdout
// (the same shape as the goja harness's).  Exit 2 with a message on stderr for a script error.
"use strict";
const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

function fail(message) {
    process.stderr.write(`flamenco stand-in: ${String(message).replace(/\n/g, " ")}\n`);
    process.exit(2);
}

let nextId = 0;
const author = {
    Task(name, type) {
        name = String(name).trim();
        type = String(type).trim();
        if (name === "") throw new Error("author.Task(name, type): name is required");
        if (type === "") throw new Error("author.Task(name, type): type is required");
        return {
            id: ++nextId, name, type, commands: [], dependencies: [],
            addCommand(cmd) { this.commands.push({ name: cmd.name, parameters: cmd.parameters }); },
            addDependency(task) { this.dependencies.push(task); },
        };
    },
    Command(name, parameters) {
        return { name: String(name), parameters };
    },
};

function printer(prefix) {
    return (...args) => process.stderr.write(prefix + args.map(String).join(" ") + "\n");
}

const globals = {
    author,
    print: printer("print: "),
    alert: printer("alert: "),
    path: {
        basename: (p) => nodePath.posix.basename(p),
        dirname: (p) => nodePath.posix.dirname(p),
        join: (...p) => nodePath.posix.join(...p),
        stem: (p) => nodePath.posix.parse(p).name,
    },
    process: { platform: process.platform, cwd: () => process.cwd() },
    formatTimestampLocal: (t) => new Date(t).toISOString().slice(0, 17).replace("T", "_").replace(/:/g, ""),
};

const [script, settingsFile] = process.argv.slice(2);
if (!script || !settingsFile) fail("usage: node flamenco_standin.js JOB_SCRIPT.js SETTINGS.json");
const context = vm.createContext(globals);
vm.runInContext("delete globalThis.console;", context);  // V8 gives every context one; goja has none
// strict mode whatever the script says, as the Manager compiles it; on the first line, so that
// line numbers stay the script's.  The tail finds `const` declarations too, as goja's Get does.
const source = '"use strict";' + fs.readFileSync(script, "utf8")
    + '\n;globalThis.__jobType = typeof JOB_TYPE === "undefined" ? undefined : JOB_TYPE;'
    + '\nglobalThis.__compileJob = typeof compileJob === "undefined" ? undefined : compileJob;';
try {
    vm.runInContext(source, context, { filename: script });
} catch (e) {
    fail(`${script}: ${e}`);
}
const jobType = context.__jobType;
if (!jobType || typeof jobType.label !== "string" || !Array.isArray(jobType.settings))
    fail(`${script} does not define a proper JOB_TYPE object`);
if (typeof context.__compileJob !== "function") fail(`${script} does not define a compileJob(job) function`);

let settings;
try {
    settings = JSON.parse(fs.readFileSync(settingsFile, "utf8"));
} catch (e) {
    fail(`${settingsFile}: ${e}`);
}
const stored = [];
const job = {
    name: "stand-in job", created: new Date(), settings, metadata: {},
    addTask(t) {
        // a copy, as the Manager's AddTask appends *task by value
        stored.push({ id: t.id, name: t.name, type: t.type, commands: t.commands.slice(),
                      dependencies: t.dependencies.slice() });
    },
};
try {
    context.__compileJob(job);
} catch (e) {
    fail(`compileJob: ${e}`);
}
const ids = new Set(stored.map((t) => t.id));
const tasks = stored.map((t) => {
    for (const d of t.dependencies)
        if (!ids.has(d.id)) fail(`compileJob: task '${t.name}' depends on '${d.name}', which is not in the job`);
    return { name: t.name, type: t.type, commands: t.commands, dependencies: t.dependencies.map((d) => d.name) };
});
process.stdout.write(JSON.stringify({ label: jobType.label, job_type: jobType, settings, tasks }, null, 1) + "\n");
