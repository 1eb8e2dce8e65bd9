"""The Flamenco job type, compiled under Node against a stand-in of Flamenco's job-author API; its
commands run locally give the same CSV as `sweep --jobs 2`."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from ingress_addon.core.review import sweep as core_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "farm", "flamenco", "ingress-sweep.js")
STANDIN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "flamenco_standin.js")


def _node() -> str:
    node = shutil.which("node") or ("/usr/bin/node" if os.path.exists("/usr/bin/node") else None)
    if node is None:
        pytest.fail(
            "node (Node.js >= 18) is needed to compile the Flamenco job type: install it "
            "(apt-get install nodejs) -- this test is not skipped"
        )
    return node


def compile_job(tmp_path, settings: dict) -> subprocess.CompletedProcess:
    path = tmp_path / "settings.json"
    path.write_text(json.dumps(settings))
    return subprocess.run([_node(), STANDIN, SCRIPT, str(path)], capture_output=True, text=True, timeout=60)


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


def test_job_tasks_commands_and_arguments(tmp_path):
    res = compile_job(tmp_path, _settings("/farm/out", review_designs="3,20", heatmap="d,s"))
    assert res.returncode == 0, res.stderr
    job = json.loads(res.stdout)
    tasks = {t["name"]: t for t in job["tasks"]}
    # 3 x 2 layouts x 2 strategies x 2 statures = 24 designs in chunks of 5 -> 5 chunks
    chunks = [n for n in tasks if n.startswith("chunk-")]
    assert chunks == [f"chunk-{k:05d}" for k in range(5)]
    reviews = {f"{kind}-{n:05d}" for kind in ("review", "clip") for n in (3, 20)}
    assert set(tasks) == {"plan", "merge", *reviews, *chunks}
    plan = tasks["plan"]["commands"][0]
    assert plan["name"] == "exec" and plan["parameters"]["exe"] == "python3"
    args = plan["parameters"]["args"]
    assert args[:5] == [
        os.path.join(ROOT, "farm/ingress_cli.py"),
        "sweep",
        "--out",
        "/farm/out",
        "--plan-only",
    ]
    assert args[args.index("--chunk-size") + 1] == "5"
    assert [args[i + 1] for i, a in enumerate(args) if a == "--grid"] == ["d=0.85:1.0:3", "s=-0.03,0.06"]
    assert [args[i + 1] for i, a in enumerate(args) if a == "--strategy"] == ["A_head_first", "B_hips_first"]
    for k, name in enumerate(chunks):
        t = tasks[name]
        assert t["dependencies"] == ["plan"] and t["type"] == "misc"
        assert t["commands"][0]["parameters"]["args"][1:] == [
            "sweep",
            "--out",
            "/farm/out",
            "--chunk",
            str(k),
            "--quiet",
        ]
    assert tasks["merge"]["dependencies"] == chunks
    assert tasks["merge"]["commands"][0]["parameters"]["args"][1:] == [
        "sweep",
        "--merge",
        "/farm/out",
        "--heatmap",
        "d,s",
    ]
    review = tasks["review-00020"]
    assert review["type"] == "misc" and review["dependencies"] == ["plan"]
    assert review["commands"][0]["parameters"]["args"][1:] == [
        "sweep", "--out", "/farm/out", "--review", "20", "--quiet"]
    clip = tasks["clip-00020"]
    assert clip["type"] == "blender" and clip["dependencies"] == ["review-00020"]
    assert clip["commands"][0]["parameters"]["exe"] == "{blender}"
    # the render command on the paths core.review.sweep gives the review of that design
    args = clip["commands"][0]["parameters"]["args"]
    assert args[args.index("--") + 1:] == core_sweep.render_args("/farm/out", 20)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"grid": ""}, "setting 'grid' is required"),
        ({"chunk_size": 2.5}, "'chunk_size': 2.5 is not a int32"),
        ({"grid": "d:0.8"}, "expected PARAM=VALUES"),
        ({"review_designs": "24"}, "design 24 is not in 0..23"),
        ({"colour": "red"}, "unknown setting 'colour'"),
    ],
)
def test_bad_settings_are_refused(tmp_path, change, message):
    res = compile_job(tmp_path, {**_settings("/o"), **change})
    assert res.returncode == 2
    assert message in res.stderr


def _run_exec(command: dict) -> None:
    params = command["parameters"]
    assert command["name"] == "exec"
    # the job's python is "python3" on the farm; here the test's own interpreter (numpy, scipy)
    res = subprocess.run([sys.executable, *params["args"]], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr


def test_farm_commands_give_the_same_csv_as_local_jobs(tmp_path):
    farm_out = str(tmp_path / "farm")
    res = compile_job(tmp_path, _settings(farm_out, heatmap="d,s", review_designs="3"))
    assert res.returncode == 0, res.stderr
    tasks = json.loads(res.stdout)["tasks"]
    done: set[str] = set()
    pending = [t for t in tasks if t["type"] == "misc"]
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
        [
            sys.executable,
            os.path.join(ROOT, "farm", "ingress_cli.py"),
            "sweep",
            "--out",
            local_out,
            "--grid",
            "d=0.85:1.0:3",
            "--grid",
            "s=-0.03,0.06",
            "--strategy",
            "A_head_first",
            "--strategy",
            "B_hips_first",
            "--stature",
            "1.6,1.8",
            "--chunk-size",
            "5",
            "--jobs",
            "2",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    farm_csv = open(os.path.join(farm_out, "sweep.csv"), "rb").read()
    local_csv = open(os.path.join(local_out, "sweep.csv"), "rb").read()
    assert farm_csv == local_csv
    assert farm_csv.count(b"\n") == 1 + 24
    assert os.path.exists(os.path.join(farm_out, "heatmap_head_clearance_m_d_s.png"))
