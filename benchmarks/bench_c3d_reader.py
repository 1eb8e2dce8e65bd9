"""The add-on's C3D reader (core/io/c3d.py) against the `c3d` package (py-c3d, MIT), file by file.

    VENV/bin/pip install c3d==0.6.0 numpy==1.26.4        # a scratch venv: not a project dependency
    VENV/bin/python benchmarks/bench_c3d_reader.py [MORE.c3d ...] [--out benchmarks/results/c3d_reader.md]

For every file: frames, labels, missing samples (residual < 0) and the largest coordinate
difference over the samples both call valid; a file one reader refuses is reported with the
reason.  Then the six storage forms (Intel / DEC / MIPS x float / int16) written by the tests'
writer (tests/c3d_fixtures.py) are read by both: the package is an independent check of the DEC
(VAX F) and MIPS (big-endian) encodings the tests use.
"""

from __future__ import annotations

import argparse
import datetime
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import c3d  # noqa: E402
import c3d_fixtures as cf  # noqa: E402

from ingress_addon.core.io.c3d import C3dError, read_c3d  # noqa: E402


def theirs(path: Path):
    with open(path, "rb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(fh)
        frames = [p for _, p, _ in reader.read_frames()]
        return np.stack(frames), [lab.strip() for lab in reader.point_labels]


def compare(path: Path) -> str:
    try:
        ours = read_c3d(path)
    except C3dError as exc:
        ours, ours_err = None, exc.problem
    try:
        pts, labels = theirs(path)
    except Exception as exc:  # the package's own refusals
        pts, their_err = None, f"{type(exc).__name__}: {exc}"[:100]
    if ours is None or pts is None:
        a = "reads" if ours is not None else f"refuses ({ours_err})"
        b = f"reads {pts.shape[0]} frames" if pts is not None else f"refuses ({their_err})"
        return f"| {path.name} | add-on {a}; c3d {b} | | | |"
    valid = pts[..., 3] >= 0
    a = ours.points[: pts.shape[0]]
    both = valid & ~np.isnan(a[..., 0])
    diff = float(np.abs(a[both] - pts[..., :3][both]).max()) if both.any() else 0.0
    return (f"| {path.name} | {ours.frames} / {pts.shape[0]} | {list(ours.labels) == labels} | "
            f"{int(np.isnan(a[..., 0]).sum())} / {int((~valid).sum())} | {diff:.1e} {ours.units} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("extra", nargs="*")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "c3d_reader.md"))
    args = parser.parse_args()
    files = sorted((ROOT / "tests" / "data" / "c3d").glob("*.c3d")) + [Path(p) for p in args.extra]
    lines = ["# C3D reader vs the c3d package (py-c3d " + getattr(c3d, "__version__", "?") + ")", "",
             f"- Date: {datetime.date.today()}; files: tests/data/c3d and "
             + (", ".join(Path(p).name for p in args.extra) or "no others"), "",
             "| file | frames (add-on / c3d) | labels equal | missing samples (add-on / c3d) "
             "| max coordinate diff |",
             "|---|---|---|---|---|"]
    lines += [compare(p) for p in files]
    lines += ["", "## Storage forms written by tests/c3d_fixtures.py, read by both", "",
              "| processor | storage | max diff add-on vs c3d | max diff c3d vs written |",
              "|---|---|---:|---:|"]
    rng = np.random.default_rng(1)
    pts = rng.uniform(-900, 900, size=(6, 4, 3))
    with tempfile.TemporaryDirectory() as tmp:
        for proc in ("Intel", "DEC", "MIPS"):
            for storage in ("float", "int"):
                p = Path(cf.write_c3d(Path(tmp) / f"{proc}_{storage}.c3d", list("ABCD"), pts, rate=150.0,
                                      processor=proc, storage=storage, scale=0.05))
                t, _ = theirs(p)
                d1 = float(np.abs(read_c3d(p).points - t[..., :3]).max())
                d2 = float(np.abs(t[..., :3] - pts).max())
                lines.append(f"| {proc} | {storage} | {d1:.1e} | {d2:.1e} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
