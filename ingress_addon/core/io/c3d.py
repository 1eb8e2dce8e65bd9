"""C3D reader, numpy only: marker trajectories of a motion-lab trial (analog channels skipped).

`read_c3d(path)` gives a `C3dTrial`: point labels, (frames, points, 3) positions in the file's
POINT:UNITS with NaN where a sample is missing, the frame rate and the parameter groups (for the
subject measurements a Plug-in Gait trial stores in PROCESSING).  Anything wrong raises `C3dError`
whose message is "<file name>: <problem>" (one line), as BvhError.

The format (c3d.org, "The C3D File Format User Guide"): 512-byte blocks; block 1 is the header,
the parameter section starts at the block named by the header's first byte and its fourth byte is
the processor type (84 Intel: little-endian IEEE; 85 DEC: little-endian integers and VAX F
floats; 86 MIPS / SGI: big-endian IEEE).  The 3D data start at POINT:DATA_START; each frame is
POINT:USED x (X, Y, Z, residual word), then the frame's analog samples.  A negative header scale
(POINT:SCALE) means the samples are floats, otherwise int16 values times the scale.  The residual
word's low byte is the residual (times |scale|), and a negative word marks a sample the capture
system could not reconstruct; such samples are NaN here, never 0.

Why a reader of our own rather than a dependency: the format is small and fixed since 1987, and
the add-on must read it inside Blender without installing anything; the checks it makes (header
against parameters, truncation, NaN on valid samples) are the ones the importer reports.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

BLOCK = 512
PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}
UNIT_NAMES = {"mm": "mm", "cm": "cm", "m": "m", "in": "inch", "inch": "inch", "dm": "dm"}
"""POINT:UNITS values (lower-cased, stripped) and the add-on's unit name for each."""
MIN_RATE, MAX_RATE = 1.0, 10000.0


class C3dError(ValueError):
    """A C3D file cannot be read; str(error) is "<file name>: <problem>"."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{os.path.basename(self.path) or self.path}: {problem}")


@dataclass
class C3dTrial:
    """One C3D file's marker data."""

    path: str
    labels: tuple[str, ...]
    """Point labels as in POINT:LABELS (padding stripped; a "Subject:" prefix is kept)."""
    points: np.ndarray
    """(frames, len(labels), 3) positions in `units`; NaN where the sample is missing."""
    rate: float
    units: str
    """POINT:UNITS as written (stripped), e.g. "mm"."""
    processor: str
    storage: str
    """"float" or "int"."""
    scale: float
    """|POINT:SCALE| (the int16 step in `units`)."""
    first_frame: int = 1
    parameters: dict[str, dict[str, object]] = field(default_factory=dict)
    """{GROUP: {PARAMETER: value}}, upper-case names; strings stripped, numbers as arrays/scalars."""

    @property
    def name(self) -> str:
        return os.path.splitext(os.path.basename(self.path))[0]

    @property
    def file_name(self) -> str:
        return os.path.basename(self.path)

    @property
    def frames(self) -> int:
        return int(self.points.shape[0])

    def parameter(self, group: str, name: str, default: object = None) -> object:
        return self.parameters.get(group.upper(), {}).get(name.upper(), default)

    def unit_scale(self) -> float:
        """Metres per file unit, from POINT:UNITS (mm when the file does not say)."""
        key = self.units.strip().lower() or "mm"
        table = {"mm": 0.001, "cm": 0.01, "dm": 0.1, "m": 1.0, "in": 0.0254, "inch": 0.0254}
        if key not in table:
            raise C3dError(self.path, f"POINT:UNITS {self.units!r} is not a length unit (mm, cm, m, in)")
        return table[key]


def _s8(byte: int) -> int:
    """A byte as a signed 8-bit number."""
    return byte - 256 if byte > 127 else byte


def _dtypes(processor: int) -> tuple[str, str]:
    """(int16, uint16) numpy dtype strings for the processor's byte order."""
    return (">i2", ">u2") if processor == 86 else ("<i2", "<u2")


def _floats(raw: bytes | np.ndarray, processor: int) -> np.ndarray:
    """Float32 values in the processor's format as IEEE numpy floats."""
    b = np.frombuffer(raw, dtype=np.uint8) if not isinstance(raw, np.ndarray) else raw.view(np.uint8)
    b = b.reshape(-1, 4)
    if processor == 86:
        return b.copy().view(">f4").ravel().astype(np.float64)
    if processor == 85:  # VAX F: 16-bit words swapped, exponent bias 128 with 0.1f mantissa -> / 4
        swapped = np.ascontiguousarray(b[:, [2, 3, 0, 1]])
        return swapped.view("<f4").ravel().astype(np.float64) / 4.0
    return b.copy().view("<f4").ravel().astype(np.float64)


def _parse_parameters(path: str, data: bytes, start: int, processor: int) -> dict[str, dict[str, object]]:
    i16, _ = _dtypes(processor)
    groups: dict[int, str] = {}
    pending: list[tuple[int, str, object]] = []
    pos = start + 4
    end = len(data)
    while pos + 2 <= end:
        nchar = abs(_s8(data[pos]))
        gid = _s8(data[pos + 1])
        if nchar == 0:
            break
        name_end = pos + 2 + nchar
        if name_end + 2 > end:
            raise C3dError(path, "the parameter section is cut short")
        name = data[pos + 2 : name_end].decode("latin-1").strip().upper()
        offset = int(np.frombuffer(data[name_end : name_end + 2], dtype=i16)[0])
        body = name_end + 2
        if gid < 0:
            groups[-gid] = name
        elif gid > 0:
            if body + 2 > end:
                raise C3dError(path, f"parameter {name} is cut short")
            dtype = _s8(data[body])
            ndim = data[body + 1]
            dims = list(data[body + 2 : body + 2 + ndim])
            start_data = body + 2 + ndim
            size = abs(dtype) * int(np.prod(dims)) if ndim else abs(dtype)
            raw = data[start_data : start_data + size]
            if len(raw) < size or dtype not in (-1, 1, 2, 4):
                raise C3dError(path, f"parameter {name} is corrupt")
            pending.append((gid, name, _parameter_value(raw, dtype, dims, processor)))
        if offset == 0:
            break
        pos = name_end + offset
    out: dict[str, dict[str, object]] = {g: {} for g in groups.values()}
    for gid, name, value in pending:
        out.setdefault(groups.get(gid, f"GROUP{gid}"), {})[name] = value
    return out


def _parameter_value(raw: bytes, dtype: int, dims: list[int], processor: int) -> object:
    i16, _ = _dtypes(processor)
    if dtype == -1:
        if len(dims) <= 1:
            return raw.decode("latin-1").strip()
        width = dims[0]
        count = int(np.prod(dims[1:]))
        return [raw[k * width : (k + 1) * width].decode("latin-1").strip() for k in range(count)]
    if dtype == 1:
        values = np.frombuffer(raw, dtype=np.uint8).astype(np.int64)
    elif dtype == 2:
        values = np.frombuffer(raw, dtype=i16).astype(np.int64)
    else:
        values = _floats(raw, processor)
    if not dims:
        return values[0].item()
    return values.reshape(tuple(reversed(dims))) if len(dims) > 1 else values


def _scalar(value: object) -> float | None:
    if value is None or isinstance(value, (str, list)):
        return None
    arr = np.asarray(value, dtype=float).ravel()
    return float(arr[0]) if arr.size else None


def read_c3d(path: str | os.PathLike) -> C3dTrial:
    """Read a C3D file's 3D points; C3dError names the file and the problem."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise C3dError(path, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) < 2 * BLOCK:
        raise C3dError(path, f"not a C3D file (only {len(data)} bytes)")
    if data[1] != 0x50:
        raise C3dError(path, "not a C3D file (no 0x50 key in the header)")
    param_block = data[0]
    pstart = (param_block - 1) * BLOCK
    if param_block < 2 or pstart + 4 > len(data):
        raise C3dError(path, "the header's parameter block is outside the file")
    processor = data[pstart + 3]
    if processor not in PROCESSORS:
        raise C3dError(path, f"unknown processor type {processor} (expected 84 Intel, 85 DEC or 86 MIPS)")
    i16, u16 = _dtypes(processor)
    words = np.frombuffer(data[:BLOCK], dtype=u16)
    n_points_h, n_analog = int(words[1]), int(words[2])
    first, last = int(words[3]), int(words[4])
    scale_h = float(_floats(data[12:16], processor)[0])
    data_block_h = int(words[8])
    rate_h = float(_floats(data[20:24], processor)[0])
    params = _parse_parameters(path, data, pstart, processor)
    point = params.get("POINT", {})

    used = _scalar(point.get("USED"))
    n_points = int(used) % 65536 if used is not None else n_points_h
    if n_points != n_points_h:
        raise C3dError(path, f"the header says {n_points_h} points, POINT:USED says {n_points}")
    scale_p = _scalar(point.get("SCALE"))
    scale = scale_h
    if scale_p is not None:
        if not (math.isfinite(scale_p) and math.isfinite(scale_h)) or (
            (scale_p < 0) != (scale_h < 0) or abs(scale_p - scale_h) > 1e-4 * max(abs(scale_p), 1e-9)
        ):
            raise C3dError(path, f"scale mismatch: header {scale_h:g}, POINT:SCALE {scale_p:g}")
        scale = scale_p
    if scale == 0 or not math.isfinite(scale):
        raise C3dError(path, f"POINT:SCALE {scale:g} is not usable")
    rate_p = _scalar(point.get("RATE"))
    rate = rate_p if rate_p else rate_h
    if not (math.isfinite(rate) and MIN_RATE <= rate <= MAX_RATE):
        raise C3dError(path, f"frame rate {rate:g} Hz is outside {MIN_RATE:g}-{MAX_RATE:g} Hz")
    data_block = int(_scalar(point.get("DATA_START")) or data_block_h) % 65536
    frames = last - first + 1
    p_frames = _scalar(point.get("FRAMES"))
    if p_frames is not None:
        p_frames = int(p_frames) % 65536 if float(p_frames).is_integer() else int(p_frames)
        if p_frames > frames:  # the header's 16-bit frame numbers overflow on long trials
            frames = p_frames
    if frames <= 0 or n_points == 0:
        raise C3dError(path, f"no 3D data ({max(frames, 0)} frames of {n_points} points)")

    labels_raw = point.get("LABELS", [])
    labels = [labels_raw] if isinstance(labels_raw, str) else list(labels_raw or [])
    for extra in ("LABELS2", "LABELS3", "LABELS4"):  # more than 255 labels continue here
        more = point.get(extra)
        if more:
            labels += [more] if isinstance(more, str) else list(more)
    labels = labels[:n_points] + [f"POINT{k + 1}" for k in range(len(labels), n_points)]

    is_float = scale < 0
    word = 4 if is_float else 2
    stride = (4 * n_points + n_analog) * word
    start = (data_block - 1) * BLOCK
    need = start + frames * stride
    if data_block < 2 or start > len(data):
        raise C3dError(path, f"POINT:DATA_START block {data_block} is outside the file")
    if need > len(data):
        have = max(0, (len(data) - start) // stride)
        raise C3dError(path, f"truncated: {frames} frames announced, the file holds {have}")
    block = np.frombuffer(data, dtype=np.uint8, count=frames * stride, offset=start).reshape(frames, stride)
    pts_bytes = np.ascontiguousarray(block[:, : 4 * n_points * word])
    if is_float:
        values = _floats(pts_bytes.ravel(), processor).reshape(frames, n_points, 4)
        xyz = values[..., :3]
        resid_word = values[..., 3]
        with np.errstate(invalid="ignore"):
            invalid = ~(resid_word >= 0)
        residual = np.where(invalid, np.nan, np.mod(np.nan_to_num(resid_word), 256.0) * abs(scale))
    else:
        values = pts_bytes.view(i16).reshape(frames, n_points, 4).astype(np.float64)
        xyz = values[..., :3] * scale
        resid_word = values[..., 3]
        invalid = resid_word < 0
        residual = np.mod(resid_word, 256.0) * abs(scale)
    bad = ~invalid & ~np.all(np.isfinite(xyz), axis=-1)
    if bad.any():
        f, p = np.argwhere(bad)[0]
        raise C3dError(
            path,
            f"marker {labels[p]} frame {first + f}: NaN or infinite coordinates on a "
            f"sample marked valid ({int(bad.sum())} such samples)",
        )
    # exact zeros with a zero residual is how several systems write a gap (a real marker is never at 0,0,0)
    zero = ~invalid & np.all(xyz == 0.0, axis=-1) & (residual == 0.0)
    missing = invalid | zero
    points = np.where(missing[..., None], np.nan, xyz)
    units = point.get("UNITS", "mm")
    units = units if isinstance(units, str) else (units[0] if units else "mm")
    trial = C3dTrial(
        path=path,
        labels=tuple(labels),
        points=points,
        rate=float(rate),
        units=units.strip(),
        processor=PROCESSORS[processor],
        storage="float" if is_float else "int",
        scale=abs(scale),
        first_frame=first,
        parameters=params,
    )
    trial.unit_scale()  # refuse a non-length unit here, with the file's name
    return trial
