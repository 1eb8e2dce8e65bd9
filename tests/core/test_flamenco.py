"""The Flamenco job type (farm/flamenco/ingress-sweep.js), compiled as a Flamenco Manager 3.x does.

Two engines: the goja harness (farm/flamenco/goja_harness, built by tools/goja.sh from Debian's goja:
the Manager's engine, strict mode, its field mapping and AddTask copy) and a Node stand-in
(tests/core/flamenco_standin.js) with the Manager's behaviour: no defaults, no `required`, no type
checks, commands passed through, tasks copied on addTask.  The commands are then checked against the
Worker's command table of the stated minimum Flamenco version, and run locally: the CSV is the same
as `sweep --jobs 2`."""

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from ingress_addon.core.review import sweep as core_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "farm", "flamenco", "ingress-sweep.js")
STANDIN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "flamenco_standin.js")
GOJA_SH = os.path.join(ROOT, "tools", "goja.sh")
ENGINES = ["goja", "node"]

# The Worker's commands (internal/worker/cmd_executor.go and command_*.go of Flamenco 3.x): the
# version that first has each, and its parameters as the Worker reads them: "str!" a non-empty
# string, "str" a string (may be absent when optional), "list" a list of strings, "num!" a non-zero
# number.  A missing required parameter fails the task on the Worker.
WORKER_COMMANDS: dict[str, tuple[tuple[int, int], dict[str, tuple[str, bool]]]] = {
    "echo": ((3, 0), {"message": ("str", True)}),
    "sleep": ((3, 0), {"duration_in_seconds": ("num!", True)}),
    "blender-render": ((3, 0), {"exe": ("str!", True), "exeArgs": ("str", False),
                                "argsBefore": ("list", False), "blendfile": ("str", True),
                                "args": ("list", False)}),
    "frames-to-video": ((3, 0), {"exe": ("str!", True), "exeArgs": ("str", False), "fps": ("num!", True),
                                 "inputGlob": ("str!", True), "outputFile": ("str!", True),
                                 "argsBefore": ("list", False), "args": ("list", False)}),
    "move-directory": ((3, 0), {"src": ("str!", True), "dest": ("str!", True)}),
    "copy-file": ((3, 3), {"src": ("str!", True), "dest": ("str!", True)}),
    "exec": ((3, 3), {"exe": ("str!", True), "args": ("list", False)}),
    "make-directory": ((3, 9), {"path": ("str!", True)}),
}
BLENDFILE_MAY_BE_EMPTY = (3, 5)  # blender-render: an empty `blendfile` is left out from 3.5 on
WORKER_DEFAULT_TASK_TYPES = {"blender", "ffmpeg", "file-management", "misc"}  # flamenco-worker.yaml


@pytest.fixture(scope="session")
def goja_harness() -> str:
    res = subprocess.run(["bash", GOJA_SH], capture_output=True, text=True, timeout=1200)
    if res.returncode != 0:
        pytest.fail("tools/goja.sh could not build the goja harness -- this test is not skipped:\n"
                    + res.stderr)
    return res.stdout.strip().splitlines()[-1]


def _node() -> str:
    node = shutil.which("node") or ("/usr/bin/node" if os.path.exists("/usr/bin/node") else None)
    if node is None:
        pytest.fail("node (Node.js >= 18) is needed for the Flamenco stand-in: install it "
                    "(apt-get install nodejs) -- this test is not skipped")
    return node


@pytest.fixture(params=ENGINES)
def compile_job(request, tmp_path):
    """compile_job(settings, script=SCRIPT) -> CompletedProcess, in the goja harness or the stand-in."""
    engine = [request.getfixturevalue("goja_harness")] if request.param == "goja" else [_node(), STANDIN]

    def run(settings: dict, script: str = SCRIPT) -> subprocess.CompletedProcess:
        path = tmp_path / "settings.json"
        path.write_text(json.dumps(settings))
        return subprocess.run([*engine, script, str(path)], capture_output=True, text=True, timeout=60)

    return run


def _settings(out: str, **extra) -> dict:
    return {
        "addon_root": ROOT,
        "out_dir": out,
        "grid": "d=0.85:1.0:3 s=-0.03,0.06",
        "strategies": "A_head_first,B_hips_first",
        "statures": "1.6,1.8",
        "chunk_size": 5,
        **extra,
    }


def _job(res: subprocess.CompletedProcess) -> dict:
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _min_version() -> tuple[int, int]:
    m = re.search(r'^var FLAMENCO_MIN_VERSION = "(\d+)\.(\d+)";$', Path(SCRIPT).read_text(), re.M)
    assert m, "the job type states no FLAMENCO_MIN_VERSION"
    return int(m.group(1)), int(m.group(2))


def _readme_farm_section() -> str:
    text = Path(ROOT, "README.md").read_text()
    start = text.index("**On a Flamenco farm**")
    return text[start:text.index("\n**", start + 10)]


def test_job_tasks_commands_and_arguments(compile_job):
    job = _job(compile_job(_settings("/farm/out", review_designs="3,20", heatmap="d,s")))
    tasks = {t["name"]: t for t in job["tasks"]}
    # 3 x 2 layouts x 2 strategies x 2 statures = 24 designs in chunks of 5 -> 5 chunks
    chunks = [n for n in tasks if n.startswith("chunk-")]
    assert chunks == [f"chunk-{k:05d}" for k in range(5)]
    reviews = {f"{kind}-{n:05d}" for kind in ("review", "clip") for n in (3, 20)}
    assert set(tasks) == {"plan", "merge", *reviews, *chunks}
    plan = tasks["plan"]["commands"][0]
    assert plan["name"] == "exec" and plan["parameters"]["exe"] == "python3"
    args = plan["parameters"]["args"]
    assert args[:5] == [f"{ROOT}/farm/ingress_cli.py", "sweep", "--out", "/farm/out", "--plan-only"]
    assert args[args.index("--chunk-size") + 1] == "5"
    assert [args[i + 1] for i, a in enumerate(args) if a == "--grid"] == ["d=0.85:1.0:3", "s=-0.03,0.06"]
    assert [args[i + 1] for i, a in enumerate(args) if a == "--strategy"] == ["A_head_first", "B_hips_first"]
    for k, name in enumerate(chunks):
        t = tasks[name]
        assert t["dependencies"] == ["plan"] and t["type"] == "ingress"
        assert t["commands"][0]["parameters"]["args"][1:] == [
            "sweep", "--out", "/farm/out", "--chunk", str(k), "--quiet"]
    assert tasks["merge"]["dependencies"] == chunks
    assert tasks["merge"]["commands"][0]["parameters"]["args"][1:] == ["sweep", "--merge", "/farm/out",
                                                                        "--heatmap", "d,s"]
    review = tasks["review-00020"]
    assert review["type"] == "ingress" and review["dependencies"] == ["plan"]
    assert review["commands"][0]["parameters"]["args"][1:] == [
        "sweep", "--out", "/farm/out", "--review", "20", "--quiet"]
    clip = tasks["clip-00020"]
    assert clip["type"] == "blender" and clip["dependencies"] == ["review-00020"]
    args = clip["commands"][0]["parameters"]["args"]
    # the render command on the paths core.review.sweep gives the review of that design
    assert args[args.index("--") + 1:] == core_sweep.render_args("/farm/out", 20)


def test_goja_and_the_standin_author_the_same_job(goja_harness, tmp_path):
    path = tmp_path / "settings.json"
    path.write_text(json.dumps(_settings("/farm/out", review_designs="7", heatmap="s,d")))
    jobs = [json.loads(subprocess.run(engine + [SCRIPT, str(path)], capture_output=True, text=True,
                                      timeout=60, check=True).stdout)
            for engine in ([goja_harness], [_node(), STANDIN])]
    assert jobs[0]["tasks"] == jobs[1]["tasks"] and len(jobs[0]["tasks"]) == 9
    assert jobs[0]["settings"] == jobs[1]["settings"]


# -- point 1: `exec` is a 3.3 Worker command; the stated minimum version has every command used --


def _check_against_workers(job: dict, version: tuple[int, int]) -> list[str]:
    problems = []
    for task in job["tasks"]:
        for cmd in task["commands"]:
            name, params = cmd["name"], cmd["parameters"]
            if name not in WORKER_COMMANDS:
                problems.append(f"{task['name']}: unknown command: {name!r}")
                continue
            since, spec = WORKER_COMMANDS[name]
            if since > version:
                problems.append(f"{task['name']}: {name!r} needs Flamenco {since[0]}.{since[1]}")
            for key, (kind, required) in spec.items():
                v = params.get(key)
                if v is None:
                    if required:
                        problems.append(f"{task['name']}: {name} without {key!r}")
                    continue
                ok = {"str": isinstance(v, str), "str!": isinstance(v, str) and v != "",
                      "list": isinstance(v, list) and all(isinstance(x, str) for x in v),
                      "num!": isinstance(v, (int, float)) and v != 0}[kind]
                if not ok:
                    problems.append(f"{task['name']}: {name} {key}={v!r} is not a {kind}")
            empty_blendfile = name == "blender-render" and params.get("blendfile") == ""
            if empty_blendfile and version < BLENDFILE_MAY_BE_EMPTY:
                problems.append(f"{task['name']}: an empty blendfile needs Flamenco 3.5")
    return problems


def test_every_command_runs_on_workers_of_the_stated_minimum_version(compile_job):
    version = _min_version()
    job = _job(compile_job(_settings("/farm/out", review_designs="0,23", heatmap="d,s")))
    assert {c["name"] for t in job["tasks"] for c in t["commands"]} == {"exec", "blender-render"}
    assert _check_against_workers(job, version) == []
    # ... and not on older ones: the version stated is the one needed, no lower
    older = (version[0], version[1] - 1)
    assert any("'exec' needs Flamenco 3.3" in p for p in _check_against_workers(job, older))
    assert f"Needs Flamenco {version[0]}.{version[1]}+" in job["job_type"]["description"]
    section = _readme_farm_section()
    assert f"Flamenco {version[0]}.{version[1]}" in section and "3.x" not in section


# -- point 2: dir_path settings made absolute as the built-in job types do -----------------------


def _fake_blender_abspath(blend_dir: str):
    """bpy.path.abspath + bpathlib.make_absolute, as Flamenco's add-on evaluates `abspath(...)`."""
    def abspath(p) -> Path:
        p = str(p)
        return Path(os.path.normpath(os.path.join(blend_dir, p[2:]) if p.startswith("//") else p))
    return abspath


def test_blend_relative_folders_are_made_absolute_on_submission(compile_job):
    job_type = _job(compile_job(_settings("/o")))["job_type"]
    by_key = {s["key"]: s for s in job_type["settings"]}
    typed = {"addon_root": "//../ingress_addon", "out_dir": "//sweep/"}
    # what Blender's Flamenco add-on does at submission: hidden settings get their `eval`
    local = {"abspath": _fake_blender_abspath("/shared/project/cars"), "Path": Path,
             "settings": SimpleNamespace(**typed)}
    sent = dict(typed)
    for key, spec in by_key.items():
        if spec.get("visible") == "hidden" and spec.get("eval"):
            sent[key] = eval(spec["eval"], {}, local)  # noqa: S307 -- the add-on's own evaluation
    assert sent["addon_root_abs"] == "/shared/project/ingress_addon"
    assert sent["out_dir_abs"] == "/shared/project/cars/sweep"
    job = _job(compile_job(_settings("/o", **sent)))
    plan = job["tasks"][0]["commands"][0]["parameters"]["args"]
    assert plan[0] == "/shared/project/ingress_addon/farm/ingress_cli.py"
    assert plan[plan.index("--out") + 1] == "/shared/project/cars/sweep"
    assert all("//" not in a for t in job["tasks"] for c in t["commands"] for a in c["parameters"]["args"])


@pytest.mark.parametrize("key, value", [("addon_root", "//../ingress_addon"), ("out_dir", "//sweep/"),
                                        ("out_dir", "sweep"), ("motions", "clips")])
def test_relative_folders_are_refused(compile_job, key, value):
    res = compile_job(_settings("/o", **{key: value}))
    assert res.returncode == 2
    assert f"setting '{key}': '{value}' is not an absolute path" in res.stderr


@pytest.mark.parametrize("out", ["/farm/sweep", "C:\\farm\\sweep", "{storage}/sweep", "\\\\nas\\farm\\sweep"])
def test_farm_paths_of_any_platform_are_taken(compile_job, out):
    job = _job(compile_job(_settings(out + "/")))
    assert job["tasks"][0]["commands"][0]["parameters"]["args"][3] == out


# -- points 3 and 4: the Manager enforces nothing, so compileJob checks every setting ------------


@pytest.mark.parametrize(
    "change, message",
    [
        ({"addon_root": ""}, "setting 'addon_root': is required"),
        ({"out_dir": "  "}, "setting 'out_dir': is required"),
        ({"out_dir": None}, "setting 'out_dir': is required"),
        ({"grid": ""}, "setting 'grid': is required"),
        ({"chunk_size": 2.5}, "setting 'chunk_size': 2.5 is not an int32"),
        ({"chunk_size": "5"}, "setting 'chunk_size': \"5\" is not an int32"),
        ({"chunk_size": 0}, "setting 'chunk_size': 0 is below its minimum 1"),
        ({"chunk_size": 2**31}, "is not an int32"),
        ({"margin": "0.02"}, "setting 'margin': \"0.02\" is not a float"),
        ({"grid": 3}, "setting 'grid': 3 is not a string"),
        ({"python": ""}, "setting 'python': is empty"),
        ({"grid": "d:0.8"}, "expected PARAM=VALUES"),
        ({"grid": "d=0.8:x:3"}, "START and STOP must be numbers"),
        ({"grid": "d=0.8:1:2.5"}, "COUNT must be a whole number"),
        ({"statures": "tall"}, "setting 'statures': 'tall' is not a stature"),
        ({"heatmap": "d,x"}, "setting 'heatmap': 'd,x': give two of the grid's parameters"),
        ({"review_designs": "24"}, "design 24 is not in 0..23"),
        ({"review_designs": "3a"}, "design 3a is not in 0..23"),
    ],
)
def test_bad_settings_are_refused_naming_the_setting(compile_job, change, message):
    settings = {**_settings("/o"), **change}
    res = compile_job({k: v for k, v in settings.items() if v is not None})
    assert res.returncode == 2 and res.stdout == ""
    assert message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_a_submission_with_only_the_required_settings_gets_the_defaults(compile_job):
    required = {"addon_root": ROOT, "out_dir": "/farm/out", "grid": "d=0.85,0.9",
                "strategies": "A_head_first"}
    job = _job(compile_job(required))
    args = job["tasks"][0]["commands"][0]["parameters"]
    assert args["exe"] == "python3"
    a = args["args"]
    assert (a[a.index("--chunk-size") + 1], a[a.index("--stature") + 1], a[a.index("--margin") + 1],
            a[a.index("--base") + 1]) == ("100", "1.75", "0.02", "car1_small_wagon")
    assert "--motions" not in a
    # the stored job shows the values used
    assert job["settings"]["chunk_size"] == 100 and job["settings"]["statures"] == "1.75"
    assert [t["name"] for t in job["tasks"]] == ["plan", "chunk-00000", "merge"]


# -- point 5: a task type of its own -------------------------------------------------------------


def test_sweep_tasks_have_their_own_task_type(compile_job):
    job = _job(compile_job(_settings("/o", review_designs="1")))
    types = {t["name"]: t["type"] for t in job["tasks"]}
    assert {ty for name, ty in types.items() if not name.startswith("clip-")} == {"ingress"}
    assert "ingress" not in WORKER_DEFAULT_TASK_TYPES and types["clip-00001"] == "blender"
    section = _readme_farm_section()
    assert "task_types" in section and "ingress" in section


# -- point 6: the clip through blender-render, with the Manager's {blenderArgs} ------------------


def test_clip_task_is_blender_render_with_the_managers_blender_args(compile_job):
    job = _job(compile_job(_settings("/farm/out", review_designs="5")))
    clip = next(t for t in job["tasks"] if t["name"] == "clip-00005")
    cmd = clip["commands"][0]
    assert cmd["name"] == "blender-render"
    p = cmd["parameters"]
    assert p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}"
    # the command line the Worker builds: exe, exeArgs split, argsBefore, blendfile (if any), args;
    # with the Manager's default variable values {blender}=blender, {blenderArgs}="-b -y"
    argv = ["blender", *shlex.split("-b -y"), *p["argsBefore"], *([p["blendfile"]] if p["blendfile"] else []),
            *p["args"]]
    assert argv[argv.index("--python") + 1] == f"{ROOT}/tools/blender_batch.py"
    assert "-b" in argv[:argv.index("--python")] and "--factory-startup" in argv[:argv.index("--python")]
    assert argv[argv.index("--") + 1:] == core_sweep.render_args("/farm/out", 5)


# -- point 8: the stand-in and the harness behave like the Manager -------------------------------


def _probe(tmp_path, body: str, settings_keys: str = "") -> str:
    path = tmp_path / "probe.js"
    path.write_text('var JOB_TYPE = { label: "Probe", settings: [{ key: "n", type: "int32", default: 7, '
                    'required: true }' + settings_keys + "] };\n" + body + "\n")
    return str(path)


def test_manager_fills_no_defaults_and_enforces_nothing(compile_job, tmp_path):
    script = _probe(tmp_path, 'function compileJob(job) { var t = author.Task("t", "misc");'
                              ' t.addCommand(author.Command("echo", { message: String(job.settings.n) }));'
                              ' job.addTask(t); }')
    job = _job(compile_job({"other": "kept"}, script=script))
    assert job["settings"] == {"other": "kept"}
    assert job["tasks"][0]["commands"][0]["parameters"]["message"] == "undefined"


def test_commands_are_passed_through_unchecked(compile_job, tmp_path):
    script = _probe(tmp_path, 'function compileJob(job) { var t = author.Task("t", "misc");'
                              ' t.addCommand(author.Command("no-such-command", { x: 1 })); job.addTask(t); }')
    job = _job(compile_job({}, script=script))
    cmd = job["tasks"][0]["commands"][0]
    assert cmd == {"name": "no-such-command", "parameters": {"x": 1}}
    assert _check_against_workers(job, (9, 9)) == ["t: unknown command: 'no-such-command'"]


def test_add_task_stores_a_copy(compile_job, tmp_path):
    script = _probe(tmp_path, 'function compileJob(job) { var a = author.Task("a", "misc"); job.addTask(a);'
                              ' var b = author.Task("b", "misc"); job.addTask(b);'
                              ' a.addCommand(author.Command("echo", { message: "late" }));'
                              ' a.addDependency(b); }')
    job = _job(compile_job({}, script=script))
    assert job["tasks"] == [{"name": "a", "type": "misc", "commands": [], "dependencies": []},
                            {"name": "b", "type": "misc", "commands": [], "dependencies": []}]


def test_a_dependency_outside_the_job_fails(compile_job, tmp_path):
    script = _probe(tmp_path, 'function compileJob(job) { var a = author.Task("a", "misc");'
                              ' var b = author.Task("b", "misc"); b.addDependency(a); job.addTask(b); }')
    res = compile_job({}, script=script)
    assert res.returncode == 2 and "task 'b' depends on 'a', which is not in the job" in res.stderr


def test_the_managers_globals_are_there(compile_job, tmp_path):
    script = _probe(tmp_path, 'function compileJob(job) { print("p"); alert("a"); var t = author.Task('
                              'path.join("x", path.basename("/a/b.blend"), path.stem("c.txt")) + ":" + '
                              'path.dirname("/a/b") + ":" + typeof process.platform, "misc");'
                              ' job.addTask(t); }')
    job = _job(compile_job({}, script=script))
    assert job["tasks"][0]["name"] == "x/b.blend/c:/a:string"


@pytest.mark.parametrize("code", ['undeclared = 1;', 'var o = {}; with (o) {}', 'console.log("x");',
                                  'var f = function (a, a) { return a; };', 'delete Object.prototype;'])
def test_strict_mode_is_enforced(compile_job, tmp_path, code):
    script = _probe(tmp_path, f"function compileJob(job) {{ {code} job.addTask(author.Task('t', 'misc')); }}")
    res = compile_job({}, script=script)
    assert res.returncode == 2 and res.stdout == ""


# refused by the Manager's goja too (checked once against goja 81d76064690d, the one Flamenco 3.3-3.9
# build with); Debian's older goja refuses more (all of ES2015+), which the script avoids.
@pytest.mark.parametrize("code", ["var b = 10n;", "var x; x ??= 1;", "var y = 0; y ||= 1;", "var n = 1_000;"])
def test_goja_refuses_what_node_accepts(goja_harness, tmp_path, code):
    script = _probe(tmp_path, f"function compileJob(job) {{ {code} job.addTask(author.Task('t', 'misc')); }}")
    (tmp_path / "s.json").write_text("{}")
    node = subprocess.run([_node(), STANDIN, script, str(tmp_path / "s.json")], capture_output=True,
                          text=True, timeout=60)
    goja = subprocess.run([goja_harness, script, str(tmp_path / "s.json")], capture_output=True, text=True,
                          timeout=60)
    assert node.returncode == 0, node.stderr
    assert goja.returncode == 2 and goja.stdout == "" and goja.stderr.startswith("goja-harness: ")


def test_goja_compiles_the_job_type_in_strict_mode(goja_harness, tmp_path):
    # the harness compiles in strict mode whether the script asks for it or not
    text = Path(SCRIPT).read_text().replace('"use strict";', "", 1)
    assert '"use strict"' not in text
    sloppy = tmp_path / "ingress-sweep.js"
    sloppy.write_text(text.replace("var TASK_TYPE", "TASK_TYPE", 1))
    (tmp_path / "s.json").write_text(json.dumps(_settings("/o")))
    res = subprocess.run([goja_harness, str(sloppy), str(tmp_path / "s.json")], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and "ReferenceError" in res.stderr and "TASK_TYPE" in res.stderr


# -- the farm run gives the local run's CSV ------------------------------------------------------


def _run_exec(command: dict) -> None:
    params = command["parameters"]
    assert command["name"] == "exec"
    # the job's python is "python3" on the farm; here the test's own interpreter (numpy, scipy)
    res = subprocess.run([sys.executable, *params["args"]], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr


def test_farm_commands_give_the_same_csv_as_local_jobs(goja_harness, tmp_path):
    farm_out = str(tmp_path / "farm")
    path = tmp_path / "settings.json"
    path.write_text(json.dumps(_settings(farm_out, heatmap="d,s", review_designs="3")))
    res = subprocess.run([goja_harness, SCRIPT, str(path)], capture_output=True, text=True, timeout=60)
    tasks = _job(res)["tasks"]
    done: set[str] = set()
    pending = [t for t in tasks if t["type"] == "ingress"]
    order = []
    while pending:  # a topological order, as the manager would schedule
        ready = [t for t in pending if set(t["dependencies"]) <= done]
        assert ready, "dependency cycle"
        # run the chunk tasks in reverse, to show that the order across workers does not matter
        for t in sorted(ready, key=lambda t: t["name"], reverse=True):
            _run_exec(t["commands"][0])
            done.add(t["name"])
            order.append(t["name"])
            pending.remove(t)
    assert order[0] == "plan" and "merge" in order and "review-00003" in order
    # the review task wrote what the clip task renders from, and the report
    paths = core_sweep.review_paths(farm_out, 3)
    assert os.path.exists(paths["bvh"]) and os.path.exists(os.path.join(paths["report"], "index.html"))
    local_out = str(tmp_path / "local")
    res = subprocess.run(
        [sys.executable, os.path.join(ROOT, "farm", "ingress_cli.py"), "sweep", "--out", local_out,
         "--grid", "d=0.85:1.0:3", "--grid", "s=-0.03,0.06", "--strategy", "A_head_first",
         "--strategy", "B_hips_first", "--stature", "1.6,1.8", "--chunk-size", "5", "--jobs", "2", "--quiet"],
        capture_output=True, text=True, timeout=600,
    )
    assert res.returncode == 0, res.stderr
    farm_csv = open(os.path.join(farm_out, "sweep.csv"), "rb").read()
    local_csv = open(os.path.join(local_out, "sweep.csv"), "rb").read()
    assert farm_csv == local_csv
    assert farm_csv.count(b"\n") == 1 + 24
    assert os.path.exists(os.path.join(farm_out, "heatmap_head_clearance_m_d_s.png"))


# -- point 7: submission without a .blend (farm/flamenco/submit.py, through the Manager's API) ----

SUBMIT = os.path.join(ROOT, "farm", "flamenco", "submit.py")


class _FakeManager:
    """The Manager's API endpoints submit.py uses, on 127.0.0.1, compiling jobs in the goja harness."""

    def __init__(self, harness: str, tmp_path, version: str = "3.8.5", workers=()):
        import http.server
        import threading

        self.harness, self.tmp_path, self.version, self.workers = harness, tmp_path, version, list(workers)
        self.posted: list[tuple[str, dict]] = []
        (tmp_path / "empty.json").write_text(json.dumps(_settings("/o")))
        out = subprocess.run([harness, SCRIPT, str(tmp_path / "empty.json")], capture_output=True, text=True,
                             timeout=60, check=True)
        self.job_type = {**json.loads(out.stdout)["job_type"], "name": "ingress-sweep", "etag": "e1"}
        manager = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def _send(self, code: int, body: object) -> None:
                data = json.dumps(body).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):
                routes = {"/api/v3/version": {"version": manager.version, "shortversion": manager.version,
                                              "name": "fake", "git": "v0"},
                          "/api/v3/jobs/type/ingress-sweep": manager.job_type,
                          "/api/v3/worker-mgt/workers": {"workers": manager.workers}}
                if self.path in routes:
                    self._send(200, routes[self.path])
                else:
                    self._send(404, {"code": 404, "message": "not found"})

            def do_POST(self):
                job = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                manager.posted.append((self.path, job))
                path = manager.tmp_path / f"posted{len(manager.posted)}.json"
                path.write_text(json.dumps(job["settings"]))
                res = subprocess.run([manager.harness, SCRIPT, str(path)], capture_output=True, text=True,
                                     timeout=60)
                if res.returncode != 0:
                    self._send(400, {"code": 400, "message": res.stderr.strip()})
                elif self.path == "/api/v3/jobs/check":
                    self._send(204, None)
                else:
                    self._send(200, {"id": "job-1", "status": "queued",
                                     "tasks": len(json.loads(res.stdout)["tasks"])})

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


def _submit(manager: _FakeManager, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SUBMIT, "--manager", manager.url, "--name", "roof sweep", *args],
                          capture_output=True, text=True, timeout=120)


_SETS = ["--set", f"addon_root={ROOT}", "--set", "out_dir=/farm/sweep",
         "--set", "grid=d=0.85:1.0:3 s=-0.03,0.06", "--set", "strategies=A_head_first,B_hips_first",
         "--set", "chunk_size=5"]


def test_submit_without_blender_through_the_api(goja_harness, tmp_path):
    with _FakeManager(goja_harness, tmp_path) as manager:
        res = _submit(manager, *_SETS)
    assert res.returncode == 0, res.stderr
    assert "submitted job 'roof sweep': job-1 (queued)" in res.stdout
    (path, job), = manager.posted
    assert path == "/api/v3/jobs" and job["type"] == "ingress-sweep" and job["type_etag"] == "e1"
    assert job["settings"]["chunk_size"] == 5 and job["settings"]["grid"] == "d=0.85:1.0:3 s=-0.03,0.06"
    assert job["submitter_platform"] and job["priority"] == 50 and job["name"] == "roof sweep"


def test_submit_check_compiles_only(goja_harness, tmp_path):
    with _FakeManager(goja_harness, tmp_path) as manager:
        res = _submit(manager, *_SETS, "--check")
    assert res.returncode == 0, res.stderr
    assert [p for p, _ in manager.posted] == ["/api/v3/jobs/check"]


def test_submit_refuses_an_old_manager_and_warns_of_old_workers(goja_harness, tmp_path):
    with _FakeManager(goja_harness, tmp_path, version="3.2") as manager:
        res = _submit(manager, *_SETS)
    assert res.returncode == 2 and manager.posted == []
    assert "Flamenco Manager 3.2" in res.stderr and "needs Flamenco 3.3 or newer" in res.stderr
    workers = [{"id": "w1", "name": "old-box", "status": "awake", "version": "3.2", "can_restart": False},
               {"id": "w2", "name": "new-box", "status": "awake", "version": "3.8.5", "can_restart": False}]
    with _FakeManager(goja_harness, tmp_path, workers=workers) as manager:
        res = _submit(manager, *_SETS)
    assert res.returncode == 0, res.stderr
    assert "Worker 'old-box' runs Flamenco '3.2'" in res.stderr and "new-box" not in res.stderr


@pytest.mark.parametrize("extra, message", [
    (["--set", "out_dir=sweep"],
     "the Manager refused the job (400): goja-harness: compileJob: setting 'out_dir': 'sweep' is not"),
    (["--set", "colour=red"], "--set colour: the job type has no such setting"),
    (["--set", "chunk_size=many"], "setting 'chunk_size': 'many' is not an int32"),
])
def test_submit_refuses_bad_settings_with_one_line(goja_harness, tmp_path, extra, message):
    with _FakeManager(goja_harness, tmp_path) as manager:
        res = _submit(manager, *_SETS, *extra)
    assert res.returncode == 2 and res.stdout == ""
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
