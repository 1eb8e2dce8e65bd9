// SPDX-License-Identifier: GPL-3.0-or-later
// Flamenco job type: an ingress_addon design sweep (predicted ingress over layouts x strategies x statures).
//
// Tasks (each runs the same CLI as a local `sweep --jobs N`, on shared storage):
//   plan          sweep --plan-only ...          writes OUT/sweep.json and OUT/predictor.npz
//   chunk-K       sweep --out OUT --chunk K      one per chunk of `chunk_size` designs (after plan)
//   review-ID     sweep --out OUT --review ID    the design's predicted motion (BVH) and report (after plan)
//   clip-ID       Blender: render OUT/review/design_ID/design.bvh --out .../clip.mp4 (after review-ID)
//   merge         sweep --merge OUT              OUT/sweep.csv and the heat maps (after every chunk)
// The design count (and so the chunk count) is computed here exactly as core/review/sweep.py does:
// product of the grid's value counts x strategies x statures.

const JOB_TYPE = {
    label: "Ingress Design Sweep",
    description: "Predicted car-ingress motion over a grid of door/seat layouts (ingress_addon sweep)",
    settings: [
        { key: "addon_root", type: "string", subtype: "dir_path", required: true,
          description: "Checkout of ingress_addon on shared storage (holds farm/ingress_cli.py)" },
        { key: "python", type: "string", default: "python3",
          description: "Python 3.11+ with numpy and scipy on the workers" },
        { key: "out_dir", type: "string", subtype: "dir_path", required: true,
          description: "Sweep folder on shared storage (plan, chunks, CSV, heat maps)" },
        { key: "motions", type: "string", default: "",
          description: "Folder of captured motions (empty: the checkout's sample_data/clips)" },
        { key: "base", type: "string", default: "car1_small_wagon",
          description: "Layout preset (or JSON layout file) the grid varies" },
        { key: "grid", type: "string", required: true,
          description: "Space-separated PARAM=START:STOP:COUNT or PARAM=a,b,c, e.g. 'd=0.78:1.10:9 s=-0.06:0.09:6'" },
        { key: "strategies", type: "string", required: true,
          description: "Comma-separated strategy labels, e.g. 'A_head_first,B_hips_first'" },
        { key: "statures", type: "string", default: "1.75", description: "Comma-separated statures (m)" },
        { key: "chunk_size", type: "int32", default: 100, description: "Designs per task" },
        { key: "margin", type: "float", default: 0.02, description: "Clearance margin (m) for the heat-map line" },
        { key: "heatmap", type: "string", default: "", description: "Two grid parameters, e.g. 'd,s'" },
        { key: "review_designs", type: "string", default: "",
          description: "Comma-separated design numbers to render as review clips (Blender tasks)" },
    ],
};

function valueCount(text) {
    if (text.indexOf(":") >= 0) {
        const parts = text.split(":");
        if (parts.length !== 3) throw `grid values '${text}': expected START:STOP:COUNT`;
        const n = parseInt(parts[2], 10);
        if (!(n >= 1)) throw `grid values '${text}': COUNT must be at least 1`;
        return n;
    }
    return text.split(",").filter((v) => v.trim() !== "").length;
}

function gridArgs(grid) {
    const items = grid.split(/\s+/).filter((g) => g !== "");
    if (items.length === 0) throw "grid: give at least one PARAM=VALUES";
    let layouts = 1;
    const args = [];
    for (const item of items) {
        const eq = item.indexOf("=");
        if (eq <= 0) throw `grid item '${item}': expected PARAM=VALUES`;
        layouts *= valueCount(item.slice(eq + 1));
        args.push("--grid", item);
    }
    return { args: args, layouts: layouts };
}

function listOf(text) {
    return text.split(",").map((v) => v.trim()).filter((v) => v !== "");
}

function compileJob(job) {
    const s = job.settings;
    const cli = `${s.addon_root}/farm/ingress_cli.py`;
    const grid = gridArgs(s.grid);
    const strategies = listOf(s.strategies);
    const statures = listOf(s.statures);
    if (strategies.length === 0) throw "strategies: give at least one strategy label";
    if (statures.length === 0) throw "statures: give at least one stature";
    if (!(s.chunk_size >= 1)) throw "chunk_size must be at least 1";
    const designs = grid.layouts * strategies.length * statures.length;
    const chunks = Math.ceil(designs / s.chunk_size);

    const planArgs = [cli, "sweep", "--out", s.out_dir, "--plan-only", "--base", s.base]
        .concat(grid.args, ["--stature", statures.join(","), "--chunk-size", String(s.chunk_size),
                            "--margin", String(s.margin)]);
    for (const strategy of strategies) planArgs.push("--strategy", strategy);
    if (s.motions) planArgs.push("--motions", s.motions);
    const plan = author.Task("plan", "misc");
    plan.addCommand(author.Command("exec", { exe: s.python, args: planArgs }));
    job.addTask(plan);

    const merge = author.Task("merge", "misc");
    const mergeArgs = [cli, "sweep", "--merge", s.out_dir];
    if (s.heatmap) mergeArgs.push("--heatmap", s.heatmap);
    merge.addCommand(author.Command("exec", { exe: s.python, args: mergeArgs }));

    for (let k = 0; k < chunks; k++) {
        const task = author.Task(`chunk-${String(k).padStart(5, "0")}`, "misc");
        task.addCommand(author.Command("exec", {
            exe: s.python,
            args: [cli, "sweep", "--out", s.out_dir, "--chunk", String(k), "--quiet"],
        }));
        task.addDependency(plan);
        job.addTask(task);
        merge.addDependency(task);
    }
    job.addTask(merge);

    for (const id of listOf(s.review_designs)) {
        const n = parseInt(id, 10);
        if (!(n >= 0 && n < designs)) throw `review_designs: design ${id} is not in 0..${designs - 1}`;
        const pad = String(n).padStart(5, "0");
        const review = author.Task(`review-${pad}`, "misc");
        review.addCommand(author.Command("exec", {
            exe: s.python,
            args: [cli, "sweep", "--out", s.out_dir, "--review", String(n), "--quiet"],
        }));
        review.addDependency(plan);
        job.addTask(review);
        // the same paths as core/review/sweep.py review_paths() / render_args()
        const folder = `${s.out_dir}/review/design_${pad}`;
        const clip = author.Task(`clip-${pad}`, "blender");
        clip.addCommand(author.Command("exec", {
            exe: "{blender}",
            args: ["-b", "--factory-startup", "--python", `${s.addon_root}/tools/blender_batch.py`, "--",
                   "render", `${folder}/design.bvh`, "--out", `${folder}/clip.mp4`, "--quiet"],
        }));
        clip.addDependency(review);
        job.addTask(clip);
    }
}
