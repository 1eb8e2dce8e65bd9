"""Design sweeps: layouts x strategies x statures -> one CSV row per design (pure numpy).

Designs are numbered in a fixed mixed-radix order (grid parameters outermost, in the order given,
then strategies, then statures), so design i and chunk k are known without listing the others:
a farm task, a local worker and the merge all agree on them.

Output folder layout (the same locally and on a farm)::

    DIR/sweep.json           the spec (written once; a different spec in the same folder is refused)
    DIR/predictor.npz        the captured motions and the fitted GP kernel every worker loads
    DIR/chunks/chunk_00000.csv   one file per chunk, written to a temporary name and renamed when
                                 complete, so an interrupted sweep redoes only unfinished chunks;
                                 its first line is the plan's stamp (plan_stamp), its rows CSV
    DIR/sweep.csv            the merge: all chunks in design order
    DIR/heatmap_<metric>_<p>_<q>.png

Per design the prediction (core.synthesis.predict, through synthesis' constraint step) is made at SWEEP_FPS;
clearance (core.car.clearance: every body volume x every obstacle of the mock-up x every frame, one
batched call) and flexion (core.body.angles) are read from it.  A chunk evaluates its designs grouped by
(strategy, stature, seat), so the prepared synthesiser is reused across roofs and doors, and writes
the rows in design order.  Memory is flat in the grid
size: rows are streamed chunk by chunk, the merge streams lines, heat maps accumulate per grid cell.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import limits
from ..atomic import replacing, write_bytes
from ..body.angles import joint_angles
from ..body.skeleton import JOINTS
from ..car.clearance import clearance_table, measured_parts, min_clearance
from ..car.layout import LENGTH_FIELDS, Layout, LayoutError, from_dict, validate
from ..synthesis.predict import Library, Prediction, Predictor, seat_key

SPEC_FORMAT = "ingress_addon.sweep"
SPEC_VERSION = 1
SWEEP_FPS = 12.0
"""Frame rate of the predicted motions a sweep evaluates (the clip is ~4-5 s: ~55 frames, every
frame through the constraint step and the clearance; the review of a design renders at full rate)."""
HEAD_PARTS = ("roof_rail", "roof_side", "roof")

DESIGN_COLUMNS = ("design", "strategy", "stature") + tuple(LENGTH_FIELDS)
RESULT_COLUMNS = (
    "min_clearance_m",
    "min_clearance_body",
    "min_clearance_part",
    "min_clearance_t",
    "head_clearance_m",
    "peak_trunk_flexion_deg",
    "peak_neck_flexion_deg",
    "ingress_s",
    "duration_s",
    "uncertainty_m",
    "outside",
    "feasible",
    "infeasible_reason",
)
COLUMNS = DESIGN_COLUMNS + RESULT_COLUMNS
HEATMAP_METRICS = (
    "head_clearance_m",
    "min_clearance_m",
    "peak_trunk_flexion_deg",
    "peak_neck_flexion_deg",
    "ingress_s",
)

_J = {j: i for i, j in enumerate(JOINTS)}


class SweepError(ValueError):
    """A sweep that cannot run (bad spec, a folder holding another sweep, missing chunks)."""


# --------------------------------------------------------------------------------------------
# the spec and its designs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Design:
    index: int
    layout: Layout
    strategy: str
    stature: float


@dataclass
class SweepSpec:
    """What to sweep: a base layout with a grid of parameter values, or a list of layouts."""

    base: Layout
    grid: dict[str, list[float]] = field(default_factory=dict)
    layouts: list[Layout] = field(default_factory=list)
    strategies: list[str] = field(default_factory=list)
    statures: list[float] = field(default_factory=lambda: [1.75])
    chunk_size: int = 100
    margin: float = 0.02
    fps: float = SWEEP_FPS

    def __post_init__(self) -> None:
        for name, values in self.grid.items():
            if name not in LENGTH_FIELDS:
                raise SweepError(
                    f"grid parameter {name!r} is not a layout length " f"({', '.join(LENGTH_FIELDS)})"
                )
            if not values:
                raise SweepError(f"grid parameter {name!r} has no values")
            if any(not math.isfinite(v) for v in values):
                raise SweepError(f"grid parameter {name!r}: values must be finite numbers")
            if len(values) > limits.GRID_VALUES.hi:
                raise SweepError(f"grid parameter {name!r}: {len(values)} values, expected "
                                 f"{limits.GRID_VALUES.describe()}")
            if len(set(values)) != len(values):
                raise SweepError(f"grid parameter {name!r}: a value is given twice ({values})")
            field_limit = limits.layout_field(name)
            for v in values:
                if not field_limit.contains(v):
                    raise SweepError(f"grid parameter {name}={v:g}: expected {field_limit.describe()}")
        if self.grid and self.layouts:
            raise SweepError("give a grid or a list of layouts, not both")
        if not self.strategies:
            raise SweepError("no strategy to sweep")
        if not self.statures:
            raise SweepError("no stature to sweep")
        for s in self.statures:
            if not limits.STATURE.contains(s):
                raise SweepError(f"stature {s:g}: expected {limits.STATURE.what} of "
                                 f"{limits.STATURE.describe()}")
        if not limits.CHUNK_SIZE.contains(self.chunk_size):
            raise SweepError(f"chunk size {self.chunk_size}: expected {limits.CHUNK_SIZE.describe()}")
        if not limits.MARGIN.contains(self.margin):
            raise SweepError(f"margin {self.margin:g}: expected {limits.MARGIN.what} of "
                             f"{limits.MARGIN.describe()} (metres: 0.02 is 20 mm)")
        if not (math.isfinite(self.fps) and self.fps >= 2.0):
            raise SweepError(f"frame rate must be at least 2 fps, got {self.fps}")
        if self.count > limits.SWEEP_DESIGNS.hi:
            raise SweepError(f"{self.count} designs: expected {limits.SWEEP_DESIGNS.what} of "
                             f"{limits.SWEEP_DESIGNS.describe()} (split the grid into several sweeps)")
        self._check_layouts()

    def _check_layouts(self) -> None:
        """Every design's layout must be buildable, checked before anything runs or is written.

        core.car.layout.validate's conditions are linear in the lengths, so over a grid (a box of
        lengths) each holds everywhere when it holds at every corner: 2**parameters layouts."""
        for lay in self.layouts:
            try:
                validate(lay)
            except LayoutError as exc:
                raise SweepError(f"layout {lay.name!r}: {exc}") from None
        try:
            validate(self.base)
        except LayoutError as exc:
            raise SweepError(f"base layout: {exc}") from None
        if not self.grid:
            return
        names = list(self.grid)
        extremes = [sorted({min(self.grid[n]), max(self.grid[n])}) for n in names]
        for corner in itertools.product(*extremes):
            values = dict(zip(names, corner))
            try:
                validate(replace(self.base, **values))
            except LayoutError as exc:
                shown = ", ".join(f"{n}={v:g}" for n, v in values.items())
                raise SweepError(f"grid corner {shown}: {exc}") from None

    @property
    def layout_count(self) -> int:
        if self.layouts:
            return len(self.layouts)
        return int(np.prod([len(v) for v in self.grid.values()])) if self.grid else 1

    @property
    def count(self) -> int:
        return self.layout_count * len(self.strategies) * len(self.statures)

    @property
    def chunks(self) -> int:
        return -(-self.count // self.chunk_size)

    def design(self, index: int) -> Design:
        """Design ``index`` (mixed radix: grid parameters, then strategy, then stature)."""
        if not 0 <= index < self.count:
            raise IndexError(f"design {index} outside 0..{self.count - 1}")
        rest, k_stat = divmod(index, len(self.statures))
        k_lay, k_strat = divmod(rest, len(self.strategies))
        if self.layouts:
            layout = self.layouts[k_lay]
        else:
            values = {}
            for name, vals in reversed(list(self.grid.items())):
                k_lay, k = divmod(k_lay, len(vals))
                values[name] = float(vals[k])
            layout = replace(self.base, **values)
        return Design(index, layout, self.strategies[k_strat], float(self.statures[k_stat]))

    def chunk_range(self, chunk: int) -> range:
        if not 0 <= chunk < self.chunks:
            raise SweepError(f"chunk {chunk} outside 0..{self.chunks - 1}")
        return range(chunk * self.chunk_size, min(self.count, (chunk + 1) * self.chunk_size))

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": SPEC_FORMAT,
            "version": SPEC_VERSION,
            "base": self.base.to_dict(),
            "grid": {k: [float(v) for v in vals] for k, vals in self.grid.items()},
            "layouts": [lay.to_dict() for lay in self.layouts],
            "strategies": list(self.strategies),
            "statures": [float(s) for s in self.statures],
            "chunk_size": int(self.chunk_size),
            "margin": float(self.margin),
            "fps": float(self.fps),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "sweep spec") -> SweepSpec:
        if not isinstance(data, Mapping) or data.get("format") != SPEC_FORMAT:
            raise SweepError(f"{source}: not a sweep spec")
        if data.get("version") != SPEC_VERSION:
            raise SweepError(f"{source}: sweep spec version {data.get('version')!r}, this add-on reads "
                             f"version {SPEC_VERSION}")
        try:
            return cls(
                base=from_dict(data["base"], source=source),
                grid={str(k): [float(v) for v in vals] for k, vals in data.get("grid", {}).items()},
                layouts=[from_dict(d, source=source) for d in data.get("layouts", [])],
                strategies=[str(s) for s in data["strategies"]],
                statures=[float(s) for s in data["statures"]],
                chunk_size=int(data["chunk_size"]),
                margin=float(data["margin"]),
                fps=float(data.get("fps", SWEEP_FPS)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, (SweepError, LayoutError)):
                text = str(exc)
                raise type(exc)(text if text.startswith(source) else f"{source}: {text}") from None
            raise SweepError(f"{source}: incomplete or broken sweep spec ({exc})") from None


def parse_values(text: str, name: str = "value") -> list[float]:
    """'0.8:1.1:7' (start:stop:count, both ends included) or '0.8,0.9,1.0' -> floats."""
    try:
        if ":" in text:
            a, b, n = text.split(":")
            count = int(n)
            if count < 1:
                raise ValueError
            if count > limits.GRID_VALUES.hi:  # refused before numpy is asked for the values
                raise SweepError(f"{name}: {count} values, expected {limits.GRID_VALUES.describe()}")
            return [float(v) for v in np.linspace(float(a), float(b), count)]
        return [float(v) for v in text.split(",") if v.strip()]
    except SweepError:
        raise
    except ValueError:
        raise SweepError(
            f"{name}: {text!r} is neither START:STOP:COUNT nor a comma list of numbers"
        ) from None


# --------------------------------------------------------------------------------------------
# evaluating one design
# --------------------------------------------------------------------------------------------


def head_clearance(positions: np.ndarray, stature: float, layout: Layout) -> float:
    """Smallest clearance of the head sphere alone to the roof rail, cant rail and roof (m)."""
    parts = [p for p in HEAD_PARTS if p in measured_parts(layout)]
    if not parts:
        return math.inf
    head = positions[:, [_J["head"], _J["head_top"]]]
    table = clearance_table(head, stature, layout, joints=("head", "head_top"), parts=parts)
    return float(np.nanmin(table.distance))


def summarise(pred: Prediction) -> dict[str, Any]:
    """The per-design numbers of the CSV from one prediction (review issue's clearance and angles)."""
    dist, body, part, frame = min_clearance(pred.positions, pred.stature, pred.layout)
    angles = joint_angles(pred.positions)
    return {
        "min_clearance_m": dist,
        "min_clearance_body": body,
        "min_clearance_part": part,
        "min_clearance_t": frame / max(pred.frames - 1, 1),
        "head_clearance_m": head_clearance(pred.positions, pred.stature, pred.layout),
        "peak_trunk_flexion_deg": float(np.nanmax(angles["trunk_flexion"])),
        "peak_neck_flexion_deg": float(np.nanmax(angles["neck_flexion"])),
        "ingress_s": pred.ingress_s,
        "duration_s": pred.duration_s,
        "uncertainty_m": pred.uncertainty_m if pred.uncertainty_m is not None else float("nan"),
        "outside": pred.summary_outside(),
        # 1 / 0: whether the body can pass and sit at all; when 0 the clearances above are penetrations
        "feasible": int(pred.feasible),
        "infeasible_reason": pred.infeasible_reason,
    }


def predict_design(predictor: Predictor, design: Design, fps: float = SWEEP_FPS) -> Prediction:
    return predictor.predict(validate(design.layout), strategy=design.strategy, stature=design.stature,
                             fps=fps, name=f"design {design.index}")


def design_row(design: Design) -> dict[str, Any]:
    """The design's own columns of its CSV row (what the merge checks against the plan)."""
    row = {"design": design.index, "strategy": design.strategy, "stature": design.stature}
    row.update({f: getattr(design.layout, f) for f in DESIGN_COLUMNS if f not in row})
    return row


def evaluate(predictor: Predictor, design: Design, fps: float = SWEEP_FPS) -> dict[str, Any]:
    """One CSV row: the design's values and its predicted-motion summary."""
    row = design_row(design)
    row.update(summarise(predict_design(predictor, design, fps)))
    return row


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6f}"
    return str(v)


def format_row(row: Mapping[str, Any], columns: Sequence[str] = COLUMNS) -> list[str]:
    """Fixed formatting, so a farm run and a local run give byte-identical CSVs."""
    return [_cell(row[col]) for col in columns]


def _number(lo: float, hi: float, *, nan: bool = False, inf: bool = False) -> Callable[[str], str | None]:
    def check(text: str) -> str | None:
        try:
            v = float(text)
        except ValueError:
            return "not a number"
        if math.isnan(v):
            return None if nan else "nan where a number belongs"
        if math.isinf(v):
            return None if inf and v > 0 else "an infinite value"
        return None if lo <= v <= hi else f"outside {lo:g} .. {hi:g}"
    return check


def _word(text: str) -> str | None:
    return None if text and text.strip() == text else "empty"


RESULT_CHECKS: dict[str, Callable[[str], str | None]] = {
    "min_clearance_m": _number(-limits.MAX_LENGTH, limits.MAX_LENGTH),
    "min_clearance_body": _word,
    "min_clearance_part": _word,
    "min_clearance_t": _number(0.0, 1.0),
    "head_clearance_m": _number(-limits.MAX_LENGTH, limits.MAX_LENGTH, inf=True),
    "peak_trunk_flexion_deg": _number(-180.0, 180.0),
    "peak_neck_flexion_deg": _number(-180.0, 180.0),
    "ingress_s": _number(0.0, 600.0),
    "duration_s": _number(0.0, 600.0),
    "uncertainty_m": _number(0.0, limits.MAX_LENGTH, nan=True),
}
"""What a merged value may be, per result column (a column without a check is taken as written)."""


def check_row(spec: SweepSpec, index: int, rec: Sequence[str], where: str) -> None:
    """Refuse a chunk row that is not design ``index`` of this plan or holds an impossible value.

    The design columns must equal the plan's design exactly (as written by format_row), which
    catches a duplicated, missing or renumbered row and a chunk from another plan."""
    if len(rec) != len(COLUMNS):
        raise SweepError(f"{where}: {len(rec)} fields, expected {len(COLUMNS)}")
    if rec[0] != str(index):
        raise SweepError(f"{where}: design {rec[0]!r} where the plan has design {index} "
                         "(a row duplicated, missing or renumbered)")
    expected = format_row(design_row(spec.design(index)), DESIGN_COLUMNS)
    for col, got, want in zip(DESIGN_COLUMNS, rec, expected):
        if got != want:
            raise SweepError(f"{where}: {col} is {got!r}, the plan's design {index} has {want} "
                             "(a chunk of another sweep, or edited)")
    for col, got in zip(COLUMNS, rec):
        problem = RESULT_CHECKS[col](got) if col in RESULT_CHECKS else None
        if problem:
            raise SweepError(f"{where}: {col} {got!r}: {problem}")


# --------------------------------------------------------------------------------------------
# the output folder: plan, chunks, merge
# --------------------------------------------------------------------------------------------


def spec_path(out_dir: str) -> str:
    return os.path.join(out_dir, "sweep.json")


def predictor_path(out_dir: str) -> str:
    return os.path.join(out_dir, "predictor.npz")


def chunk_path(out_dir: str, chunk: int) -> str:
    return os.path.join(out_dir, "chunks", f"chunk_{chunk:05d}.csv")


def has_results(out_dir: str) -> bool:
    """Whether a sweep folder holds finished work (a chunk or the merged CSV) a new plan would orphan."""
    chunks = os.path.join(out_dir, "chunks")
    done = os.path.isdir(chunks) and any(n.endswith(".csv") for n in os.listdir(chunks))
    return done or os.path.exists(os.path.join(out_dir, "sweep.csv"))


def plan(spec: SweepSpec, library: Library, out_dir: str) -> None:
    """Write the spec and the predictor into ``out_dir`` (once; a different spec there is refused).

    Everything is checked before the folder is touched (the spec on construction, the strategies
    here), so a refused plan leaves no folder behind; a folder whose plan has no results yet (a
    plan-only run, or a failed one) is re-planned by the corrected command."""
    known = sorted({lab for lab in library.labels if lab})
    missing = sorted(set(spec.strategies) - set(known))
    if missing:
        raise SweepError(f"--strategy {', '.join(missing)}: no captured motion of this strategy "
                         f"(known: {', '.join(known) or 'none'})")
    text = json.dumps(spec.to_dict(), indent=1, sort_keys=True) + "\n"
    if os.path.exists(spec_path(out_dir)):
        try:
            same = load_spec(out_dir).to_dict() == spec.to_dict()
        except SweepError as exc:  # not a plan this add-on wrote: a user's file, never removed
            raise SweepError(f"{spec_path(out_dir)}: is not a sweep plan this add-on can replace ({exc}); "
                             "use a new folder") from None
        if not same:
            if has_results(out_dir):
                raise SweepError(f"{out_dir}: holds another sweep with results (sweep.json differs); "
                                 "use a new folder or remove it")
            os.unlink(spec_path(out_dir))  # a plan without results: the corrected one replaces it
            if os.path.exists(predictor_path(out_dir)):
                os.unlink(predictor_path(out_dir))
    chunks = os.path.join(out_dir, "chunks")
    made = [f for f in (out_dir, chunks) if not os.path.isdir(f)]  # folders this call makes
    wrote: list[str] = []  # files this call writes
    try:
        os.makedirs(chunks, exist_ok=True)
        if not os.path.exists(predictor_path(out_dir)):
            predictor = Predictor(library)
            predictor.kernel(True)  # fitted once here, so every worker uses the same one
            buf = io.BytesIO()
            save_predictor(predictor, buf)
            write_bytes(predictor_path(out_dir), buf.getvalue())
            wrote.append(predictor_path(out_dir))
        if not os.path.exists(spec_path(out_dir)):
            write_bytes(spec_path(out_dir), text.encode())  # last: a folder with sweep.json is planned
    except BaseException:  # take back only what this call made
        for path in wrote:
            if os.path.exists(path):
                os.unlink(path)
        for folder in reversed(made):
            if os.path.isdir(folder) and not os.listdir(folder):
                os.rmdir(folder)
        raise


def save_predictor(predictor: Predictor, fh) -> None:
    buf = io.BytesIO()
    predictor.lib.save(buf)
    kernels = {k: [v.linear, v.rbf, v.lengthscale] for k, v in predictor._kernels.items()}
    np.savez(fh, library=np.frombuffer(buf.getvalue(), np.uint8), kernels=np.array(json.dumps(kernels)))


def load_predictor(path) -> Predictor:
    """The predictor a sweep folder holds (a path, or a binary file object of predictor.npz)."""
    from ..synthesis.predict import LayoutKernel

    try:
        with np.load(path, allow_pickle=False) as z:
            lib_bytes = z["library"].tobytes()
            kernels = json.loads(str(z["kernels"]))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SweepError(f"{path}: not a saved sweep predictor ({' '.join(str(exc).split())[:80]}); "
                         "plan the sweep again in a new folder") from None
    try:
        lib = Library.load(io.BytesIO(lib_bytes))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SweepError(f"{path}: not a saved sweep predictor ({exc})") from None
    return Predictor(lib, {k: LayoutKernel(*v) for k, v in kernels.items()})


def load_spec(out_dir: str) -> SweepSpec:
    path = spec_path(out_dir)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise SweepError(f"{out_dir}: no sweep.json (plan the sweep first)") from None
    except json.JSONDecodeError as exc:
        raise SweepError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    return SweepSpec.from_dict(data, source=path)


PLAN_LINE = "# plan "
"""First line of a chunk file: the stamp of the plan (sweep.json + predictor.npz) it was run under."""


def plan_stamp(out_dir: str) -> str:
    """A hash of the folder's plan and predictor: a chunk run under another plan (another folder's
    motions, an edited sweep.json) does not carry it, and the merge refuses it."""
    digest = hashlib.sha256()
    for path in (spec_path(out_dir), predictor_path(out_dir)):
        try:
            with open(path, "rb") as fh:
                digest.update(fh.read())
        except OSError as exc:
            raise SweepError(f"{path}: cannot read the plan ({exc.strerror or exc})") from None
    return digest.hexdigest()[:16]


def run_chunk(spec: SweepSpec, predictor: Predictor, out_dir: str, chunk: int,
              stamp: str | None = None) -> int:
    """Evaluate one chunk into its CSV (atomically, after a first line with the plan's stamp);
    returns its number of designs."""
    write_chunk(out_dir, chunk, chunk_csv(spec, predictor, chunk, stamp or plan_stamp(out_dir)))
    return len(spec.chunk_range(chunk))


def chunk_csv(spec: SweepSpec, predictor: Predictor, chunk: int, stamp: str) -> bytes:
    """One chunk's file, byte for byte: the plan's stamp line, then its CSV rows in design order.

    Separate from writing it, so a remote worker (``sweep --scheduler``) can compute a chunk and
    hand it back to the one process that writes the folder."""
    buf = io.StringIO()
    buf.write(f"{PLAN_LINE}{stamp}\n")
    writer = csv.writer(buf, lineterminator="\n")
    rng = spec.chunk_range(chunk)
    designs = [spec.design(i) for i in rng]
    rows: dict[int, list[str]] = {}
    for d in sorted(designs, key=lambda d: (d.strategy, d.stature, seat_key(d.layout), d.index)):
        rows[d.index] = format_row(evaluate(predictor, d, spec.fps))
    for i in rng:
        writer.writerow(rows[i])
    return buf.getvalue().encode()


def write_chunk(out_dir: str, chunk: int, data: bytes) -> None:
    """Store a finished chunk's file (atomically: a chunk file exists only when complete)."""
    write_bytes(chunk_path(out_dir, chunk), data)


def pending_chunks(spec: SweepSpec, out_dir: str) -> list[int]:
    """Chunks without a finished file (what a resumed sweep still has to do)."""
    return [k for k in range(spec.chunks) if not os.path.exists(chunk_path(out_dir, k))]


_worker: dict[str, Any] = {}


def _init_worker(out_dir: str) -> None:
    from ..map.motion_map import limit_blas_threads

    limit_blas_threads(1)
    _worker["spec"] = load_spec(out_dir)
    _worker["predictor"] = load_predictor(predictor_path(out_dir))
    _worker["out"] = out_dir
    _worker["stamp"] = plan_stamp(out_dir)


def _work(chunk: int) -> tuple[int, int]:
    return chunk, run_chunk(_worker["spec"], _worker["predictor"], _worker["out"], chunk, _worker["stamp"])


def run_local(
    out_dir: str,
    jobs: int = 1,
    progress: Callable[[int, int, int, int], None] | None = None,
    chunks: Sequence[int] | None = None,
) -> int:
    """Run the pending chunks of a planned sweep with ``jobs`` processes; returns designs done.

    progress(chunks done, chunks total, designs done, designs total) after every chunk.
    """
    spec = load_spec(out_dir)
    todo = [
        k
        for k in (chunks if chunks is not None else range(spec.chunks))
        if not os.path.exists(chunk_path(out_dir, k))
    ]
    total_chunks = spec.chunks
    done_chunks = total_chunks - len(pending_chunks(spec, out_dir))
    done_designs = sum(
        len(spec.chunk_range(k)) for k in range(total_chunks) if os.path.exists(chunk_path(out_dir, k))
    )
    if progress:
        progress(done_chunks, total_chunks, done_designs, spec.count)
    new = 0
    if jobs <= 1 or len(todo) <= 1:
        _init_worker(out_dir)
        results: Iterator[tuple[int, int]] = map(_work, todo)
        for _, n in results:
            new += n
            done_chunks += 1
            done_designs += n
            if progress:
                progress(done_chunks, total_chunks, done_designs, spec.count)
        return new
    import multiprocessing as mp

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx.Pool(jobs, initializer=_init_worker, initargs=(out_dir,)) as pool:
        for _, n in pool.imap_unordered(_work, todo):
            new += n
            done_chunks += 1
            done_designs += n
            if progress:
                progress(done_chunks, total_chunks, done_designs, spec.count)
    return new


def merge(
    out_dir: str, metrics: Sequence[str] = ("head_clearance_m",), heatmaps: Sequence[tuple[str, str]] = ()
) -> tuple[str, list[str]]:
    """Concatenate the chunks into DIR/sweep.csv (streamed) and draw the heat maps.

    Refuses (naming them) when chunks are missing.  Heat map over grid parameters (p, q): per
    grid cell the minimum over the other parameters, strategies and statures (the worst case).
    """
    from ..plot.heatmap import HeatGrid

    spec = load_spec(out_dir)
    missing = pending_chunks(spec, out_dir)
    if missing:
        shown = ", ".join(str(k) for k in missing[:10]) + (" ..." if len(missing) > 10 else "")
        raise SweepError(f"{out_dir}: {len(missing)} of {spec.chunks} chunks not done yet ({shown})")
    grids = []
    for p, q in heatmaps:
        if p == q:
            raise SweepError(f"heat map over {p} x {q}: expected two different grid parameters")
        for name in (p, q):
            if name not in spec.grid:
                raise SweepError(
                    f"heat map over {p} x {q}: {name!r} is not a grid parameter of this sweep "
                    f"({', '.join(spec.grid) or 'no grid'})"
                )
        for metric in metrics:
            if metric not in HEATMAP_METRICS:
                raise SweepError(f"heat map metric {metric!r}: expected one of {', '.join(HEATMAP_METRICS)}")
            grids.append(HeatGrid(metric, p, q, spec.grid[p], spec.grid[q]))
    out = os.path.join(out_dir, "sweep.csv")
    stamp = plan_stamp(out_dir)
    with replacing(out) as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(COLUMNS)
        for k in range(spec.chunks):
            path, expected = chunk_path(out_dir, k), spec.chunk_range(k)
            try:
                with open(path, encoding="utf-8", newline="") as chunk:
                    first = chunk.readline().rstrip("\n")
                    recs = list(csv.reader(chunk))
            except (UnicodeDecodeError, csv.Error) as exc:
                raise SweepError(f"{path}: not a chunk CSV ({exc})") from None
            if first != PLAN_LINE + stamp:
                raise SweepError(f"{path}: not run under this folder's plan (its first line is "
                                 f"{first[:40]!r}, the plan's stamp is {stamp}); delete it and run the "
                                 "chunk again")
            if len(recs) != len(expected):
                raise SweepError(f"{path}: {len(recs)} rows, the plan has {len(expected)} designs in "
                                 f"chunk {k}")
            for row_no, (index, rec) in enumerate(zip(expected, recs), 1):
                check_row(spec, index, rec, f"{path} row {row_no}")
                writer.writerow(rec)
                if grids:
                    values = dict(zip(COLUMNS, rec))
                    for g in grids:
                        g.add(float(values[g.p]), float(values[g.q]), float(values[g.metric]),
                              values["feasible"] != "0")
    pngs = []
    for g in grids:
        path = os.path.join(out_dir, f"heatmap_{g.metric}_{g.p}_{g.q}.png")
        g.write_png(path, margin=spec.margin)
        pngs.append(path)
    return out, pngs


# --------------------------------------------------------------------------------------------
# the per-design review (issue 11's report; the clip is the `render` command's, a Blender task)
# --------------------------------------------------------------------------------------------

REVIEW_FPS = 30.0


def review_dir(out_dir: str, index: int) -> str:
    return os.path.join(out_dir, "review", f"design_{index:05d}")


def review_paths(out_dir: str, index: int) -> dict[str, str]:
    """Where a design's review goes: its motion (BVH + sidecar), report folder and clip."""
    folder = review_dir(out_dir, index)
    return {"bvh": os.path.join(folder, "design.bvh"), "report": os.path.join(folder, "report"),
            "clip": os.path.join(folder, "clip.mp4")}


def render_args(out_dir: str, index: int) -> list[str]:
    """The `render` command line (after the program) that makes the design's review clip."""
    paths = review_paths(out_dir, index)
    return ["render", paths["bvh"], "--out", paths["clip"], "--quiet"]


def review(spec: SweepSpec, predictor: Predictor, out_dir: str, index: int,
           fps: float = REVIEW_FPS) -> dict[str, str]:
    """Predict design ``index`` at ``fps`` and write its BVH (with sidecar) and its report.

    The report (core.review.report: clearance and angle tables and plots, summary, index.html) links the
    clip at ``review_paths()["clip"]``, which the `render` command (a Blender task) makes from the
    BVH.  Returns the paths.
    """
    from ..io.bvh_export import write_bvh
    from .clip import ReviewMotion
    from .report import write_report

    if not 0 <= index < spec.count:
        raise SweepError(f"design {index}: the sweep has designs 0..{spec.count - 1}")
    design = spec.design(index)
    pred = predict_design(predictor, design, fps)
    paths = review_paths(out_dir, index)
    os.makedirs(review_dir(out_dir, index), exist_ok=True)
    what = f"design {index}: {design.strategy}, {design.stature:.2f} m"
    side = {"synthetic": True, "generator": "ingress_addon sweep prediction",
            "layout": design.layout.to_dict(),
            "strategy": design.strategy, "subject": {"id": pred.target.name, "stature": pred.stature},
            "fps": pred.fps, "frames": pred.frames, "events": dict(pred.event_frames),
            "design": index, "uncertainty_m": pred.uncertainty_m, "outside": pred.summary_outside(),
            "warnings": list(pred.warnings), "feasible": pred.feasible,
            "infeasible_reason": pred.infeasible_reason}
    write_bvh(paths["bvh"], pred.positions, pred.fps, pred.target, side)
    motion = ReviewMotion(positions=pred.positions, joints=tuple(JOINTS), fps=pred.fps, stature=pred.stature,
                          layout=design.layout, events=dict(pred.event_frames), what=what,
                          name=f"design_{index:05d}", label=design.strategy)
    unc = 1000 * (pred.uncertainty_m or 0.0)
    where = f"; outside the captured range: {pred.summary_outside()}" if pred.extrapolating else ""
    notes = [f"Predicted for a layout nobody captured (uncertainty {unc:.0f} mm{where})."]
    if not pred.feasible:
        notes.insert(0, f"INFEASIBLE: {pred.infeasible_reason}; the clearances below are penetrations, "
                        "not margins.")
    if not os.path.exists(paths["clip"]):
        notes.append("The review clip is made by: python -m ingress_addon "
                     + " ".join(render_args(out_dir, index)) + " (needs Blender).")
    write_report(paths["report"], [motion], margin=spec.margin, title=f"Sweep {what}",
                 clips={motion.name: paths["clip"]}, notes=notes)
    return paths
