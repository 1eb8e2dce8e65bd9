// SPDX-License-Identifier: GPL-3.0-or-later
// Flamenco job type: an ingress_addon design sweep (predicted ingress over layouts x strategies x statures).
//
// Needs Flamenco 3.3 or newer, Manager and Workers: the Worker command `exec` first shipped in 3.3
// (before it every task fails with `unknown command: "exec"`).  Written in ECMAScript 5.1, strict
// mode: the Manager compiles it with goja in strict mode, and ES5.1 is what every goja runs (the
// test command compiles it in Debian's goja).
//
// Tasks (each runs the same CLI as a local `sweep --jobs N`, on shared storage), all of task type
// "ingress" (add it to `task_types` in flamenco-worker.yaml on the workers whose `python` has numpy
// and scipy) except the clips:
//   plan          sweep --plan-only ...          writes OUT/sweep.json and OUT/predictor.npz
//   chunk-K       sweep --out OUT --chunk K      one per chunk of `chunk_size` designs (after plan)
//   review-ID     sweep --out OUT --review ID    the design's predicted motion (BVH) and report (after plan)
//   clip-ID       "blender" task: blender-render of OUT/review/design_ID/design.bvh -> .../clip.mp4
//   merge         sweep --merge OUT              OUT/sweep.csv and the heat maps (after every chunk)
// The design count (and so the chunk count) is computed here exactly as core/review/sweep.py does:
// product of the grid's value counts x strategies x statures.
//
// The Manager fills no defaults, enforces no `required` and checks no types: the Blender add-on
// and the web form do some of that, a submission through the API none.  So compileJob reads every
// setting through readSettings(), which does all three and names the setting it refuses.
"use strict";

var FLAMENCO_MIN_VERSION = "3.3";
var TASK_TYPE = "ingress";

var JOB_TYPE = {
    label: "Ingress Design Sweep",
    description: "Predicted car-ingress motion over a grid of door/seat layouts (ingress_addon sweep). "
        + "Needs Flamenco " + FLAMENCO_MIN_VERSION + "+ and workers with task type '" + TASK_TYPE + "'.",
    settings: [
        { key: "addon_root", type: "string", subtype: "dir_path", required: true,
          description: "Checkout of ingress_addon on shared storage (holds farm/ingress_cli.py)" },
        { key: "out_dir", type: "string", subtype: "dir_path", required: true,
          description: "Sweep folder on shared storage (plan, chunks, CSV, heat maps)" },
        // Blender's add-on evaluates these on submission (as the built-in job types make their
        // output path absolute): a blend-relative '//...' folder becomes an absolute one.
        { key: "addon_root_abs", type: "string", subtype: "dir_path", visible: "hidden",
          eval: "str(abspath(settings.addon_root))", description: "addon_root made absolute" },
        { key: "out_dir_abs", type: "string", subtype: "dir_path", visible: "hidden",
          eval: "str(abspath(settings.out_dir))", description: "out_dir made absolute" },
        { key: "python", type: "string", default: "python3",
          description: "Python 3.11+ with numpy and scipy on the workers" },
        { key: "motions", type: "string", subtype: "dir_path", default: "",
          description: "Folder of captured motions, absolute (empty: the checkout's sample_data/clips)" },
        { key: "base", type: "string", default: "car1_small_wagon",
          description: "Layout preset (or JSON layout file) the grid varies" },
        { key: "grid", type: "string", required: true,
          description: "Space-separated PARAM=START:STOP:COUNT or PARAM=a,b,c, e.g. 'd=0.78:1.10:9 s=-0.06:0.09:6'" },
        { key: "strategies", type: "string", required: true,
          description: "Comma-separated strategy labels, e.g. 'A_head_first,B_hips_first'" },
        { key: "statures", type: "string", default: "1.75", description: "Comma-separated statures (m)" },
        { key: "chunk_size", type: "int32", default: 100, propargs: { min: 1 }, description: "Designs per task" },
        { key: "margin", type: "float", default: 0.02, propargs: { min: 0 },
          description: "Clearance margin (m) for the heat-map line" },
        { key: "heatmap", type: "string", default: "", description: "Two grid parameters, e.g. 'd,s'" },
        { key: "review_designs", type: "string", default: "",
          description: "Comma-separated design numbers to render as review clips (Blender tasks)" },
    ],
};

var INT32_MAX = 2147483647;

function fail(key, problem) {
    throw "setting '" + key + "': " + problem;
}

function isAbsolutePath(p) {
    // POSIX, Windows drive or UNC, or a Flamenco variable such as {storage}/...; '//' is Blender's
    // blend-relative prefix, not a path any worker can open.
    if (p.slice(0, 2) === "//") return false;
    return /^(\/|[A-Za-z]:[\\\/]|\\\\|\{[A-Za-z0-9_]+\})/.test(p);
}

function checkType(spec, v) {
    if (spec.type === "string") {
        if (typeof v !== "string") fail(spec.key, JSON.stringify(v) + " is not a string");
    } else if (spec.type === "int32") {
        if (typeof v !== "number" || Math.floor(v) !== v || v < -INT32_MAX - 1 || v > INT32_MAX)
            fail(spec.key, JSON.stringify(v) + " is not an int32");
    } else if (spec.type === "float") {
        if (typeof v !== "number" || !isFinite(v)) fail(spec.key, JSON.stringify(v) + " is not a float");
    } else if (spec.type === "bool") {
        if (typeof v !== "boolean") fail(spec.key, JSON.stringify(v) + " is not a bool");
    }
    if (spec.propargs && typeof spec.propargs.min === "number" && v < spec.propargs.min)
        fail(spec.key, v + " is below its minimum " + spec.propargs.min);
}

// Every setting of JOB_TYPE, present (or its default), of its type and range; required strings
// non-empty; dir paths absolute.  The defaults used are written back into the job's settings so
// that the stored job shows what ran.
function readSettings(job) {
    var given = job.settings;
    var s = {};
    for (var i = 0; i < JOB_TYPE.settings.length; i++) {
        var spec = JOB_TYPE.settings[i];
        var v = given[spec.key];
        if (v === undefined || v === null) {
            if (spec.default !== undefined) {
                v = spec.default;
                given[spec.key] = v;
            } else if (spec.required) {
                fail(spec.key, "is required");
            } else {
                continue;
            }
        }
        checkType(spec, v);
        if (spec.type === "string") {
            v = v.trim();
            if (spec.required && v === "") fail(spec.key, "is required (it is empty)");
        }
        s[spec.key] = v;
    }
    for (i = 0; i < JOB_TYPE.settings.length; i++) {
        spec = JOB_TYPE.settings[i];
        v = s[spec.key];
        // a folder typed in Blender may be blend-relative: its evaluated `_abs` twin is used instead
        if (spec.subtype !== "dir_path" || !v || s[spec.key + "_abs"]) continue;
        if (!isAbsolutePath(v)) fail(spec.key, "'" + v + "' is not an absolute path on the farm");
    }
    if (s.python === "") fail("python", "is empty");
    if (s.base === "") fail("base", "is empty");
    // the evaluated absolute folders win; through the API addon_root and out_dir are given absolute
    s.root = trimSlash(s.addon_root_abs || s.addon_root);
    s.out = trimSlash(s.out_dir_abs || s.out_dir);
    return s;
}

function trimSlash(p) {
    while (p.length > 1 && /[\\\/]$/.test(p) && !/^[A-Za-z]:[\\\/]$/.test(p)) p = p.slice(0, -1);
    return p;
}

function isNumber(text) {
    return /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(text);
}

function valueCount(item, text) {
    if (text.indexOf(":") >= 0) {
        var parts = text.split(":");
        if (parts.length !== 3) fail("grid", "'" + item + "': expected START:STOP:COUNT");
        if (!isNumber(parts[0]) || !isNumber(parts[1]))
            fail("grid", "'" + item + "': START and STOP must be numbers");
        if (!/^\d+$/.test(parts[2]) || parseInt(parts[2], 10) < 1)
            fail("grid", "'" + item + "': COUNT must be a whole number, at least 1");
        return parseInt(parts[2], 10);
    }
    var values = listOf(text);
    if (values.length === 0) fail("grid", "'" + item + "': give at least one value");
    for (var i = 0; i < values.length; i++)
        if (!isNumber(values[i])) fail("grid", "'" + item + "': '" + values[i] + "' is not a number");
    return values.length;
}

function gridArgs(grid) {
    var items = grid.split(/\s+/).filter(function (g) { return g !== ""; });
    var layouts = 1;
    var args = [];
    var params = [];
    for (var i = 0; i < items.length; i++) {
        var eq = items[i].indexOf("=");
        if (eq <= 0) fail("grid", "'" + items[i] + "': expected PARAM=VALUES");
        layouts *= valueCount(items[i], items[i].slice(eq + 1));
        params.push(items[i].slice(0, eq));
        args.push("--grid", items[i]);
    }
    return { args: args, layouts: layouts, params: params };
}

function listOf(text) {
    return text.split(",").map(function (v) { return v.trim(); }).filter(function (v) { return v !== ""; });
}

function pad5(n) {
    var text = String(n);
    while (text.length < 5) text = "0" + text;
    return text;
}

function execCommand(s, args) {
    return author.Command("exec", { exe: s.python, args: [s.root + "/farm/ingress_cli.py"].concat(args) });
}

function compileJob(job) {
    var s = readSettings(job);
    var grid = gridArgs(s.grid);
    var strategies = listOf(s.strategies);
    var statures = listOf(s.statures);
    if (strategies.length === 0) fail("strategies", "give at least one strategy label");
    if (statures.length === 0) fail("statures", "give at least one stature");
    for (var i = 0; i < statures.length; i++)
        if (!isNumber(statures[i]) || !(parseFloat(statures[i]) > 0.5 && parseFloat(statures[i]) < 2.5))
            fail("statures", "'" + statures[i] + "' is not a stature in metres (0.5 .. 2.5)");
    var heatmap = listOf(s.heatmap);
    if (s.heatmap !== "" && (heatmap.length !== 2 || grid.params.indexOf(heatmap[0]) < 0
                             || grid.params.indexOf(heatmap[1]) < 0))
        fail("heatmap", "'" + s.heatmap + "': give two of the grid's parameters (" + grid.params.join(", ") + ")");
    var designs = grid.layouts * strategies.length * statures.length;
    var chunks = Math.ceil(designs / s.chunk_size);
    var reviews = listOf(s.review_designs).map(function (id) {
        if (!/^\d+$/.test(id) || parseInt(id, 10) >= designs)
            fail("review_designs", "design " + id + " is not in 0.." + (designs - 1));
        return parseInt(id, 10);
    });

    var planArgs = ["sweep", "--out", s.out, "--plan-only", "--base", s.base]
        .concat(grid.args, ["--stature", statures.join(","), "--chunk-size", String(s.chunk_size),
                            "--margin", String(s.margin)]);
    for (i = 0; i < strategies.length; i++) planArgs.push("--strategy", strategies[i]);
    if (s.motions) planArgs.push("--motions", s.motions);

    // The Manager's job.addTask() stores a copy of the task: commands and dependencies go on first.
    var plan = author.Task("plan", TASK_TYPE);
    plan.addCommand(execCommand(s, planArgs));
    job.addTask(plan);

    var merge = author.Task("merge", TASK_TYPE);
    var mergeArgs = ["sweep", "--merge", s.out];
    if (s.heatmap) mergeArgs.push("--heatmap", heatmap.join(","));
    merge.addCommand(execCommand(s, mergeArgs));

    for (var k = 0; k < chunks; k++) {
        var task = author.Task("chunk-" + pad5(k), TASK_TYPE);
        task.addCommand(execCommand(s, ["sweep", "--out", s.out, "--chunk", String(k), "--quiet"]));
        task.addDependency(plan);
        job.addTask(task);
        merge.addDependency(task);
    }
    job.addTask(merge);

    for (i = 0; i < reviews.length; i++) {
        var n = reviews[i];
        var review = author.Task("review-" + pad5(n), TASK_TYPE);
        review.addCommand(execCommand(s, ["sweep", "--out", s.out, "--review", String(n), "--quiet"]));
        review.addDependency(plan);
        job.addTask(review);
        // the same paths as core/review/sweep.py review_paths() / render_args()
        var folder = s.out + "/review/design_" + pad5(n);
        var clip = author.Task("clip-" + pad5(n), "blender");
        // blender-render, so that the worker finds Blender through {blender} or the file
        // association, with the Manager's {blenderArgs}.  There is no .blend: the batch script
        // goes where the blend file would (the worker puts `blendfile` right after `argsBefore`),
        // which every 3.x worker accepts (an empty blendfile only from 3.5 on).
        clip.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: ["-b", "--factory-startup", "--python"],
            blendfile: s.root + "/tools/blender_batch.py",
            args: ["--", "render", folder + "/design.bvh", "--out", folder + "/clip.mp4", "--quiet"],
        }));
        clip.addDependency(review);
        job.addTask(clip);
    }
}
