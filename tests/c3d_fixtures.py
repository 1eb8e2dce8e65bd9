"""A small C3D writer for the storage-form tests: Intel / DEC / MIPS, float or int16, with a
POINT group (and optional PROCESSING subject measurements), following the C3D user guide."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

PROCESSORS = {"Intel": 84, "DEC": 85, "MIPS": 86}


def _float_bytes(values, processor: str) -> bytes:
    v = np.asarray(values, dtype=np.float64).ravel()
    if processor == "MIPS":
        return v.astype(">f4").tobytes()
    if processor == "DEC":  # VAX F: value x 4 as IEEE, 16-bit words swapped
        b = np.frombuffer((v * 4.0).astype("<f4").tobytes(), dtype=np.uint8).reshape(-1, 4)
        return np.ascontiguousarray(b[:, [2, 3, 0, 1]]).tobytes()
    return v.astype("<f4").tobytes()


def _i16(values, processor: str) -> bytes:
    return np.asarray(values, dtype=np.int64).astype(">i2" if processor == "MIPS" else "<i2").tobytes()


def _param(name: str, gid: int, dtype: int, dims: list[int], data: bytes, processor: str) -> bytes:
    body = bytes([dtype & 0xFF, len(dims)]) + bytes(dims) + data + b"\x00"
    head = bytes([len(name), gid & 0xFF]) + name.encode()
    return head + _i16([len(body) + 2], processor) + body


def _group(name: str, gid: int, processor: str) -> bytes:
    return bytes([len(name), (-gid) & 0xFF]) + name.encode() + _i16([3], processor) + b"\x00"


def write_c3d(
    path,
    labels,
    points,
    rate=100.0,
    processor="Intel",
    storage="float",
    scale=0.1,
    units="mm  ",
    missing=None,
    processing=None,
    header_scale=None,
    header_frames=None,
    truncate=0,
) -> str:
    """Write points (F, N, 3) in `units`; `missing` (F, N) marks samples with a residual of -1."""
    points = np.asarray(points, dtype=float)
    f, n = points.shape[:2]
    missing = np.zeros((f, n), bool) if missing is None else np.asarray(missing, bool)
    p_scale = -abs(scale) if storage == "float" else abs(scale)
    width = max(len(s) for s in labels)
    label_bytes = b"".join(s.ljust(width).encode() for s in labels)
    entries = [_group("POINT", 1, processor)]
    entries.append(_param("USED", 1, 2, [], _i16([n], processor), processor))
    entries.append(_param("SCALE", 1, 4, [], _float_bytes([p_scale], processor), processor))
    entries.append(_param("RATE", 1, 4, [], _float_bytes([rate], processor), processor))
    entries.append(_param("FRAMES", 1, 2, [], _i16([f], processor), processor))
    entries.append(_param("UNITS", 1, -1, [len(units)], units.encode(), processor))
    entries.append(_param("LABELS", 1, -1, [width, n], label_bytes, processor))
    if processing:
        entries.append(_group("PROCESSING", 2, processor))
        for key, value in processing.items():
            entries.append(_param(key, 2, 4, [1], _float_bytes([value], processor), processor))
    # DATA_START is written last, once the parameter blocks are counted
    params = b"".join(entries)
    n_blocks = (4 + len(params) + 40 + 511) // 512
    data_start = 2 + n_blocks
    params += _param("DATA_START", 1, 2, [], _i16([data_start], processor), processor)
    section = bytes([1, 0x50, n_blocks, PROCESSORS[processor]]) + params + b"\x00\x00"
    section = section.ljust(512 * n_blocks, b"\x00")
    hdr_frames = f if header_frames is None else header_frames
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    words = [n, 0, 1, hdr_frames, 10]
    header[2:12] = _i16(words, processor)
    header[12:16] = _float_bytes([p_scale if header_scale is None else header_scale], processor)
    header[16:18] = _i16([data_start], processor)
    header[18:20] = _i16([1], processor)
    header[20:24] = _float_bytes([rate], processor)
    if storage == "float":
        resid = np.where(missing, -1.0, 0.5)
        frame = np.concatenate([np.where(missing[..., None], 0.0, points), resid[..., None]], axis=-1)
        data = _float_bytes(frame, processor)
    else:
        q = np.round(points / scale)
        resid = np.where(missing, -1, 1)
        frame = np.concatenate([np.where(missing[..., None], 0, q), resid[..., None]], axis=-1)
        data = _i16(frame, processor)
    blob = bytes(header) + section + data
    if truncate:
        blob = blob[:-truncate]
    with open(path, "wb") as fh:
        fh.write(blob)
    return str(path)


CLIPS = Path(__file__).resolve().parents[1] / "sample_data" / "clips"


def joint_centre_c3d(folder: Path, clip: str, **kw) -> tuple[Path, str]:
    """An ingress as a joint-centre C3D (what markerless systems export): the sample clip's joints
    in mm, one point per joint, its sidecar beside; returns (path, marker map)."""
    from ingress_addon.core.io.capture import load_capture

    m = load_capture(CLIPS / f"{clip}.bvh", detect=False).motion
    labels = [f"JC_{j}" for j in m.joints]
    path = Path(write_c3d(Path(folder) / f"{clip}.c3d", labels, m.positions * 1000.0, rate=m.fps, **kw))
    shutil.copy(CLIPS / f"{clip}.json", path.with_suffix(".json"))
    return path, ",".join(f"{j}=JC_{j}" for j in m.joints)
