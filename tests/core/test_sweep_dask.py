"""`sweep --scheduler`: the chunks on a real Dask cluster (separate worker processes on 127.0.0.1).

dask.distributed is an optional dependency of the CLI but a required one of this test: when it is
missing the import below fails the test (it is not skipped).  The reference is the same sweep run
with --jobs 1 (one process, no Dask); the cluster's CSV must be byte-identical to it, also when a
worker process is killed while it computes a chunk.
"""

import logging
import os
import signal
import subprocess
import sys

import pytest
from distributed import Client, LocalCluster

from ingress_addon.cli import _dask_sweep
from ingress_addon.core.car import layout as core_layout
from ingress_addon.core.review import sweep as core_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GRID = {"d": [0.85, 0.95, 1.05], "s": [-0.03, 0.05]}
STRATEGIES = ["A_head_first", "B_hips_first"]
STATURES = [1.6, 1.8]


def _spec(chunk_size: int) -> core_sweep.SweepSpec:
    return core_sweep.SweepSpec(base=core_layout.preset("car1_small_wagon"), grid=GRID, strategies=STRATEGIES,
                                statures=STATURES, chunk_size=chunk_size)


def _sweep(out: str, chunk_size: int, *more: str) -> None:
    """The CLI's `sweep` over the test grid (the sample motions), run as a user would."""
    args = ["--out", out, "--chunk-size", str(chunk_size), "--quiet"]
    args += ["--stature", ",".join(map(str, STATURES))]
    for name, values in GRID.items():
        args += ["--grid", f"{name}=" + ",".join(map(str, values))]
    for s in STRATEGIES:
        args += ["--strategy", s]
    res = subprocess.run([sys.executable, "-m", "ingress_addon", "sweep", *args, *more], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.CRITICAL) as c:
        yield c


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> bytes:
    """sweep.csv of the plain one-process run (`sweep --jobs 1`)."""
    out = str(tmp_path_factory.mktemp("jobs1") / "sw")
    _sweep(out, 5, "--jobs", "1")
    return open(os.path.join(out, "sweep.csv"), "rb").read()


def test_cli_scheduler_gives_the_jobs_1_csv_and_resumes(tmp_path, cluster, reference):
    out = str(tmp_path / "sw")
    _sweep(out, 5, "--scheduler", cluster.scheduler_address)
    assert open(os.path.join(out, "sweep.csv"), "rb").read() == reference
    # resumable like the local run: a lost chunk file is the only one computed again
    kept = core_sweep.chunk_path(out, 0)
    stamp = os.path.getmtime(kept)
    os.unlink(core_sweep.chunk_path(out, 3))
    with Client(cluster.scheduler_address, set_as_default=False) as client:
        assert _dask_sweep.run_dask(out, client) == len(_spec(5).chunk_range(3))
    assert os.path.getmtime(kept) == stamp
    assert open(core_sweep.merge(out)[0], "rb").read() == reference


def test_a_worker_killed_mid_chunk_loses_nothing_and_doubles_nothing(tmp_path, cluster, reference,
                                                                     monkeypatch):
    spec = _spec(2)  # 12 chunks of 2 designs
    out = str(tmp_path / "sw")
    _sweep(out, 2, "--plan-only")
    assert core_sweep.load_spec(out).to_dict() == spec.to_dict()
    written: list[int] = []
    real_write = core_sweep.write_chunk

    def record(out_dir: str, chunk: int, data: bytes) -> None:
        written.append(chunk)
        real_write(out_dir, chunk, data)

    monkeypatch.setattr(core_sweep, "write_chunk", record)
    killed: dict[str, object] = {}
    with Client(cluster.scheduler_address, set_as_default=False) as client:
        pids = client.run(os.getpid)

        def kill_one_busy_worker(chunks_done: int, *_: int) -> None:
            if killed or chunks_done < 1:
                return
            busy = {w: keys for w, keys in client.processing().items() if keys}
            worker, keys = sorted(busy.items())[0]
            killed.update(worker=worker, keys=list(keys))
            os.kill(pids[worker], signal.SIGKILL)

        assert _dask_sweep.run_dask(out, client, progress=kill_one_busy_worker) == spec.count
        story = client.story(*killed["keys"])
        client.wait_for_workers(2, timeout=120)  # the nanny started a new worker process
    assert killed, "no worker was busy after the first chunk"
    assert pids[killed["worker"]] not in client_pids_after(cluster)
    # the chunk the dead worker was computing went back to the scheduler and was computed again
    # (story entries: where, key, from state, to state, ...): processing -> back without a result,
    # and later processing -> memory (its result)
    moves = [(e[1], e[2], e[3]) for e in story if e[0] == "scheduler"]
    back = ("released", "waiting", "no-worker")
    lost = [i for i, (_, a, b) in enumerate(moves) if a == "processing" and b in back]
    assert lost, moves
    assert any(a == "processing" and b == "memory" and key == moves[lost[0]][0]
               for key, a, b in moves[lost[0]:]), moves
    assert sorted(written) == list(range(spec.chunks))  # every chunk written exactly once
    assert open(core_sweep.merge(out)[0], "rb").read() == reference


def client_pids_after(cluster: LocalCluster) -> set[int]:
    with Client(cluster.scheduler_address, set_as_default=False) as client:
        return set(client.run(os.getpid).values())


def test_unreachable_scheduler_is_one_line(tmp_path):
    res = subprocess.run([sys.executable, "-m", "ingress_addon", "sweep", "--out", str(tmp_path / "x"),
                          "--grid", "d=0.9,1.0", "--scheduler", "tcp://127.0.0.1:9", "--quiet"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 1
    assert "cannot reach the Dask scheduler" in res.stderr and len(res.stderr.strip().splitlines()) == 1
