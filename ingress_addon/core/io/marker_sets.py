"""Marker set -> joint centres of the canonical skeleton, for a C3D trial (core/io/c3d.py).

Recognised sets (labels compared without a "Subject:" prefix, case, "_", "-" or spaces):

* Vicon Plug-in Gait full body (LASI/RASI, LPSI/RPSI or SACR, LTHI, LKNE, LTIB, LANK, LHEE,
  LTOE, C7, T10, CLAV, STRN, LSHO, LELB, LWRA/LWRB, LFHD/RFHD/LBHD/RBHD).  Its lower-body variant
  is recognised and refused: the method needs the trunk and head (docs/method.md §4: the trunk
  inclination and neck angle are pose features).
* The CMU 41-marker set (the same names with LFWT/RFWT/LBWT/RBWT on the waist, LSHN on the shin).
* An anatomical ISB-style set: ASIS/PSIS, femoral epicondyles, malleoli, 1st/5th metatarsal
  heads, acromion, humeral epicondyles, styloids, C7, jugular notch and xiphoid, head markers
  (names as in the CAST / Qualisys "IOR" sets: L_IAS, L_FLE, L_FME, L_FAL, L_TAM, L_SAE, ...).
* Anything else through a user marker map (`parse_marker_map`): ``ROLE=LABEL`` pairs where ROLE
  is a marker role of the anatomical set (``asis_l``, ``knee_lat_l``, ...) or a canonical joint
  (``knee_l=LKNE+LKNM``: the mean of the labels is that joint's centre).

Joint centres (every length in millimetres while computing, metres out):

* hip: Davis et al. (1991) as Plug-in Gait implements it, when the file stores the subject's leg
  length (PROCESSING:LLegLength / RLegLength, InterAsisDistance, AsisTrocanterDistance,
  MarkerDiameter); otherwise Harrington et al. (2007, J Biomech 40:595), which needs only the
  pelvis width and depth the markers give;
* knee / ankle: the mid-point of the epicondyles / malleoli when both are marked, else the Plug-in
  Gait chord: the point in the plane of (proximal joint centre, lateral marker, wand) whose
  distance from the lateral marker is half the knee / ankle width plus the marker radius and
  which sees the proximal joint centre and the lateral marker at a right angle;
* toe: the toe marker (2nd metatarsal head) or the mid-point of the 1st and 5th;
* shoulder: the acromion marker moved down the thorax axis by the shoulder offset plus the marker
  radius (PROCESSING:LShoulderOffset, else 50 mm); elbow: mid-epicondyles, else the lateral
  marker moved medially along the elbow axis by half the elbow width plus the marker radius;
  wrist: mid-styloids; for Plug-in Gait / CMU's wrist bar (LWRA/LWRB on the back of the wrist),
  its mid-point moved towards the palm by half the wrist thickness plus the marker radius;
* neck: mid-point of C7 and the jugular notch (CLAV); chest: mid-point of T10 and the sternum
  marker (or T8 / xiphoid); spine: fixed in the pelvis frame where anthropometry.py puts the
  lumbar joint (0.75 hip spacings up, 0.2 back); head and head_top: on the line from the neck
  through the head markers' centre, at 0.8 and 1.46 of that distance (the head joint and the
  vertex of anthropometry.py's proportions, the markers being at forehead level).  The trunk and
  head placements are choices of this add-on, stated in the result's `methods`.

Gaps: a used marker's missing run of up to MAX_GAP_S is filled (cubic spline through the samples
around it, or the nearest sample at the ends of the trial) and reported; a longer run refuses the
trial with the marker's name and frames.  Never a silent zero.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..body.skeleton import JOINTS
from .c3d import C3dTrial

MAX_GAP_S = 0.2
"""Longest missing run of a used marker that is filled (s)."""
DEFAULT_MARKER_DIAMETER = 14.0
DEFAULTS_MM = {"knee_width": 100.0, "ankle_width": 70.0, "elbow_width": 80.0, "shoulder_offset": 50.0,
               "wrist_width": 50.0}
"""Subject measurements assumed when the file stores none (typical adult values, mm)."""


class MarkerSetError(ValueError):
    """The trial's markers cannot give the joint centres; the message names file and problem."""


def _norm(label: str) -> str:
    return re.sub(r"[\s_\-.]", "", label.rsplit(":", 1)[-1]).upper()


# role -> aliases; "{S}" is the side letter (L / R) for the sided roles (role name ends in _{s})
_PIG = {
    "asis_{s}": ["{S}ASI"],
    "psis_{s}": ["{S}PSI"],
    "sacrum": ["SACR"],
    "thigh_{s}": ["{S}THI"],
    "knee_lat_{s}": ["{S}KNE"],
    "knee_med_{s}": ["{S}KNM", "{S}MKNE"],
    "tibia_{s}": ["{S}TIB"],
    "ankle_lat_{s}": ["{S}ANK"],
    "ankle_med_{s}": ["{S}MMA", "{S}MED"],
    "heel_{s}": ["{S}HEE"],
    "toe_{s}": ["{S}TOE"],
    "c7": ["C7"],
    "t10": ["T10"],
    "clav": ["CLAV"],
    "strn": ["STRN"],
    "acromion_{s}": ["{S}SHO"],
    "elbow_lat_{s}": ["{S}ELB"],
    "wrist_a_{s}": ["{S}WRA"],
    "wrist_b_{s}": ["{S}WRB"],
    "head_front_{s}": ["{S}FHD"],
    "head_back_{s}": ["{S}BHD"],
}
_CMU = dict(
    _PIG,
    **{
        "asis_{s}": ["{S}FWT"],
        "psis_{s}": ["{S}BWT"],
        "sacrum": [],
        "tibia_{s}": ["{S}SHN"],
        "mt5_{s}": ["{S}MT5"],
    },
)
_ISB = {
    "asis_{s}": ["{S}IAS", "{S}ASIS", "{S}ASI"],
    "psis_{s}": ["{S}IPS", "{S}PSIS", "{S}PSI"],
    "sacrum": ["SACR", "SACRUM", "SAC"],
    "knee_lat_{s}": ["{S}FLE", "{S}LFE", "{S}LEPI", "{S}KNEL", "{S}LKNE"],
    "knee_med_{s}": ["{S}FME", "{S}MFE", "{S}MEPI", "{S}KNEM", "{S}MKNE"],
    "ankle_lat_{s}": ["{S}FAL", "{S}LMAL", "{S}LM", "{S}ANKL", "{S}LANK"],
    "ankle_med_{s}": ["{S}TAM", "{S}MMAL", "{S}MM", "{S}ANKM", "{S}MANK"],
    "heel_{s}": ["{S}FCC", "{S}HEEL", "{S}CAL"],
    "mt1_{s}": ["{S}FM1", "{S}MT1", "{S}MH1"],
    "mt2_{s}": ["{S}FM2", "{S}MT2", "{S}MH2"],
    "mt5_{s}": ["{S}FM5", "{S}MT5", "{S}MH5"],
    "c7": ["CV7", "C7"],
    "t10": ["TV10", "T10"],
    "t8": ["TV8", "T8"],
    "clav": ["SJN", "SNJ", "IJ", "JN", "STER", "CLAV"],
    "strn": ["SXS", "PX", "XIPH", "XP", "STRN"],
    "acromion_{s}": ["{S}SAE", "{S}SAJ", "{S}ACR", "{S}ACRO", "{S}AC", "{S}SHO"],
    "elbow_lat_{s}": ["{S}HLE", "{S}LHE", "{S}ELBL", "{S}LEL", "{S}ELB"],
    "elbow_med_{s}": ["{S}HME", "{S}MHE", "{S}ELBM", "{S}MEL"],
    "wrist_a_{s}": ["{S}RSP", "{S}RS", "{S}WRA"],
    "wrist_b_{s}": ["{S}USP", "{S}UHE", "{S}US", "{S}WRB"],
    "head_front_{s}": ["{S}HDF", "{S}FHD", "{S}HEADF"],
    "head_back_{s}": ["{S}HDB", "{S}BHD", "{S}HEADB"],
}
MARKER_SETS: dict[str, dict[str, list[str]]] = {"Plug-in Gait": _PIG, "CMU 41": _CMU, "ISB anatomical": _ISB}
SET_REQUIREMENTS: dict[str, list[tuple[str, ...]]] = {
    # each entry: alternatives (any one present is enough); sided roles listed once with _{s}
    "Plug-in Gait": [
        ("asis_{s}",),
        ("psis_{s}", "sacrum"),
        ("thigh_{s}", "knee_med_{s}"),
        ("knee_lat_{s}",),
        ("tibia_{s}", "ankle_med_{s}"),
        ("ankle_lat_{s}",),
        ("toe_{s}",),
    ],
    "CMU 41": [
        ("asis_{s}",),
        ("psis_{s}",),
        ("thigh_{s}",),
        ("knee_lat_{s}",),
        ("tibia_{s}",),
        ("ankle_lat_{s}",),
        ("toe_{s}",),
        ("mt5_{s}",),
    ],
    "ISB anatomical": [
        ("asis_{s}",),
        ("psis_{s}", "sacrum"),
        ("knee_lat_{s}",),
        ("knee_med_{s}",),
        ("ankle_lat_{s}",),
        ("ankle_med_{s}",),
        ("toe_{s}", "mt1_{s}", "mt2_{s}"),
    ],
}
UPPER_REQUIREMENTS: list[tuple[str, ...]] = [
    ("c7",),
    ("clav",),
    ("acromion_{s}",),
    ("elbow_lat_{s}",),
    ("wrist_a_{s}", "wrist_b_{s}"),
    ("head_front_{s}",),
    ("head_back_{s}",),
]
"""The trunk, arms and head every set needs (the method's features use the neck and head)."""
ROLES: tuple[str, ...] = tuple(
    sorted(
        {
            c
            for t in (_PIG, _CMU, _ISB)
            for r in t
            for c, _ in ([(r.replace("{s}", s), s) for s in ("l", "r")] if "{s}" in r else [(r, "")])
        }
    )
)
"""Every role name a marker map may use (besides canonical joints)."""


def _expand(role: str) -> list[tuple[str, str]]:
    """[(concrete role, side letter)] of a role pattern."""
    if "{s}" in role:
        return [(role.replace("{s}", s), s.upper()) for s in ("l", "r")]
    return [(role, "")]


def parse_marker_map(text: str | dict[str, str] | None) -> dict[str, list[str]]:
    """``"knee_l=LKNE+LKNM, asis_l=L.ASIS"`` (or a dict) -> {role or joint: [labels]}."""
    if not text:
        return {}
    items = (
        text.items()
        if isinstance(text, dict)
        else (p.split("=", 1) if "=" in p else (p, "") for p in re.split(r"[,;\n]", text) if p.strip())
    )
    out: dict[str, list[str]] = {}
    for key, value in items:
        key, value = str(key).strip(), str(value).strip()
        if not value or not key:
            raise MarkerSetError(f"marker map entry {key or value!r}: expected ROLE=LABEL")
        if key not in JOINTS and key not in ROLES:
            raise MarkerSetError(
                f"marker map: unknown role {key!r} (a canonical joint such as knee_l, "
                "or a marker role such as asis_l, knee_lat_l, acromion_r)"
            )
        out[key] = [v.strip() for v in value.split("+") if v.strip()]
    return out


@dataclass
class JointCentres:
    """Joint centres of a trial in the lab frame (metres), with how they were obtained."""

    positions: np.ndarray
    """(frames, len(JOINTS), 3), canonical JOINTS order, lab axes, metres."""
    marker_set: str
    methods: dict[str, str]
    filled: dict[str, int] = field(default_factory=dict)
    """Marker label -> number of frames filled."""
    labels: dict[str, str] = field(default_factory=dict)
    """Role -> marker label used."""
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "marker_set": self.marker_set,
            "methods": dict(self.methods),
            "filled": dict(self.filled),
            "labels": dict(self.labels),
            "warnings": list(self.warnings),
        }


class _Markers:
    """Role lookup on a trial: aliases -> label -> gap-filled (F, 3) mm trajectory."""

    def __init__(self, trial: C3dTrial) -> None:
        self.trial = trial
        self.index: dict[str, int] = {}
        for i, label in enumerate(trial.labels):
            if not np.all(np.isnan(trial.points[:, i, 0])):
                self.index.setdefault(_norm(label), i)
        self.to_mm = trial.unit_scale() * 1000.0
        self.filled: dict[str, int] = {}
        self.used: dict[str, str] = {}
        self._cache: dict[int, np.ndarray] = {}

    def find(self, aliases: list[str], side: str) -> int | None:
        for alias in aliases:
            i = self.index.get(_norm(alias.replace("{S}", side)))
            if i is not None:
                return i
        return None

    def label_index(self, label: str) -> int | None:
        return self.index.get(_norm(label))

    def series(self, i: int) -> np.ndarray:
        if i not in self._cache:
            self._cache[i] = self._fill(i)
        return self._cache[i]

    def _fill(self, i: int) -> np.ndarray:
        t = self.trial
        x = t.points[:, i] * self.to_mm
        missing = np.isnan(x).any(axis=1)
        if not missing.any():
            return x
        label = t.labels[i]
        limit = max(1, int(math.floor(MAX_GAP_S * t.rate + 1e-9)))
        runs = _runs(missing)
        long = [(a, b) for a, b in runs if b - a > limit]
        if long:
            a, b = max(long, key=lambda r: r[1] - r[0])
            raise MarkerSetError(
                f"{t.file_name}: marker {label} is missing for {(b - a) / t.rate:.2f} s (frames "
                f"{t.first_frame + a}-{t.first_frame + b - 1}), "
                f"longer than the {MAX_GAP_S:g} s that are filled"
                + (f"; {len(long)} such gaps" if len(long) > 1 else "")
            )
        from scipy.interpolate import CubicSpline

        good = np.flatnonzero(~missing)
        out = x.copy()
        if len(good) >= 4:
            spline = CubicSpline(good, x[good], axis=0)
        for a, b in runs:
            idx = np.arange(a, b)
            if a == 0 or b == len(x) or len(good) < 4:  # an end of the trial: hold the nearest sample
                nearest = good[np.abs(good[:, None] - idx[None, :]).argmin(axis=0)]
                out[idx] = x[nearest]
            else:
                out[idx] = spline(idx)
        self.filled[label] = int(missing.sum())
        return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) runs of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _chord(proximal: np.ndarray, lateral: np.ndarray, wand: np.ndarray, delta: float) -> np.ndarray:
    """Plug-in Gait's chord: the joint centre J in the plane (proximal, lateral, wand) with
    |J - lateral| = delta and a right angle at J between proximal and lateral, on the far side
    of the proximal-lateral line from the wand (the wand stands on the limb's lateral face)."""
    d_vec = proximal - lateral
    d = np.linalg.norm(d_vec, axis=-1, keepdims=True)
    u = d_vec / np.maximum(d, 1e-9)
    w = wand - lateral
    v = -(w - np.sum(w * u, axis=-1, keepdims=True) * u)
    v = _unit(v)
    cos_phi = np.clip(delta / np.maximum(d, 1e-9), -1.0, 1.0)
    sin_phi = np.sqrt(1.0 - cos_phi**2)
    return lateral + delta * (cos_phi * u + sin_phi * v)


def _subject(trial: C3dTrial, name: str) -> float | None:
    value = trial.parameter("PROCESSING", name)
    if value is None or isinstance(value, (str, list)):
        return None
    arr = np.asarray(value, dtype=float).ravel()
    return float(arr[0]) if arr.size and math.isfinite(arr[0]) and arr[0] > 0 else None


def _score(markers: _Markers, table: dict[str, list[str]], reqs: list[tuple[str, ...]]) -> list[str]:
    """Labels (as the set names them) missing for the set's requirements."""
    missing = []
    for alternatives in reqs:
        for side in ("L", "R") if any("{s}" in a for a in alternatives) else ("",):
            found = any(markers.find(table.get(a, []), side) is not None for a in alternatives)
            if not found:
                first = table.get(alternatives[0], [alternatives[0]])
                missing.append(first[0].replace("{S}", side) if first else alternatives[0])
    return missing


def detect_marker_set(trial: C3dTrial) -> tuple[str, list[str]]:
    """(name of the best-matching marker set, labels it lacks: [] when it is complete)."""
    markers = _Markers(trial)
    best = None
    for name, table in MARKER_SETS.items():
        miss = _score(markers, table, SET_REQUIREMENTS[name] + UPPER_REQUIREMENTS)
        if best is None or len(miss) < len(best[1]):
            best = (name, miss)
    return best  # type: ignore[return-value]


def joint_centres(trial: C3dTrial, marker_map: str | dict[str, str] | None = None) -> JointCentres:
    """The canonical joint centres of a trial (metres, lab axes); MarkerSetError names the problem."""
    user = parse_marker_map(marker_map)
    markers = _Markers(trial)
    fname = trial.file_name
    absent = [lab for labels in user.values() for lab in labels if markers.label_index(lab) is None]
    if absent:
        raise MarkerSetError(
            f"{fname}: the marker map names labels the file does not have (or that are "
            f"never seen): {', '.join(absent)}"
        )
    chosen, table = None, None
    for name, tbl in MARKER_SETS.items():
        if not _score(markers, tbl, SET_REQUIREMENTS[name]) and not _score(markers, tbl, UPPER_REQUIREMENTS):
            chosen, table = name, tbl
            break
    if chosen is None:
        lower = [n for n, tbl in MARKER_SETS.items() if not _score(markers, tbl, SET_REQUIREMENTS[n])]
        if lower and not user:
            miss = _score(markers, MARKER_SETS[lower[0]], UPPER_REQUIREMENTS)
            raise MarkerSetError(
                f"{fname}: lower-body {lower[0]} marker set; the method needs the trunk, arms and head "
                f"too (missing {', '.join(miss)})"
            )
        if not user:
            name, miss = detect_marker_set(trial)
            shown = ", ".join(miss[:8]) + (", ..." if len(miss) > 8 else "")
            raise MarkerSetError(
                f"{fname}: no recognisable marker set (Plug-in Gait, CMU 41, ISB anatomical); "
                f"closest {name} lacks {shown}; give a marker map"
            )
        chosen, table = "marker map", _ISB
    return _compute(trial, markers, chosen, table, user)


def _compute(
    trial: C3dTrial, markers: _Markers, set_name: str, table: dict[str, list[str]], user: dict[str, list[str]]
) -> JointCentres:
    fname = trial.file_name
    labels_used: dict[str, str] = {}

    def role(name: str, required: bool = True) -> np.ndarray | None:
        if name in user:
            arrays = [markers.series(markers.label_index(lab)) for lab in user[name]]
            labels_used[name] = "+".join(user[name])
            return np.mean(arrays, axis=0)
        base, side = (name[:-2] + "_{s}", name[-1].upper()) if name[-2:] in ("_l", "_r") else (name, "")
        i = markers.find(table.get(base, []), side) if set_name != "marker map" else None
        if i is None and set_name == "marker map":
            for tbl in MARKER_SETS.values():
                i = markers.find(tbl.get(base, []), side)
                if i is not None:
                    break
        if i is None:
            if required:
                raise MarkerSetError(
                    f"{fname}: no marker for {name} ({set_name}); map it (--marker-map {name}=LABEL)"
                )
            return None
        labels_used[name] = trial.labels[i]
        return markers.series(i)

    methods: dict[str, str] = {}
    warnings: list[str] = []
    radius = 0.5 * (_subject(trial, "MARKERDIAMETER") or DEFAULT_MARKER_DIAMETER)
    j: dict[str, np.ndarray] = {}

    def joint(name: str, compute):
        if name in user:
            j[name] = role(name)
            methods[name] = f"marker map: mean of {'+'.join(user[name])}"
        else:
            compute()

    geometry: dict[str, object] = {}

    def pelvis() -> dict[str, object]:
        """The pelvis frame and hip centres, computed when a joint needs them (a marker map may
        give every joint directly, e.g. a markerless system's joint-centre export)."""
        if geometry:
            return geometry
        # pelvis frame: origin mid-ASIS, y to the left ASIS, x forward (from mid-PSIS / sacrum), z up
        asis_l, asis_r = role("asis_l"), role("asis_r")
        psis_l, psis_r = role("psis_l", False), role("psis_r", False)
        back = 0.5 * (psis_l + psis_r) if psis_l is not None and psis_r is not None else role("sacrum")
        origin = 0.5 * (asis_l + asis_r)
        y = _unit(asis_l - asis_r)
        fwd = origin - back
        x = _unit(fwd - np.sum(fwd * y, axis=-1, keepdims=True) * y)
        z = np.cross(x, y)
        width = float(np.median(np.linalg.norm(asis_l - asis_r, axis=-1)))
        depth = float(np.median(np.linalg.norm(fwd, axis=-1)))
        leg_l, leg_r = _subject(trial, "LLEGLENGTH"), _subject(trial, "RLEGLENGTH")
        hips: dict[str, np.ndarray] = {}
        if set_name == "Plug-in Gait" and leg_l and leg_r:
            inter = _subject(trial, "INTERASISDISTANCE") or width
            mean_leg = 0.5 * (leg_l + leg_r)
            c = mean_leg * 0.115 - 15.3
            theta, beta = 0.5, 0.314
            for s, leg in (("l", leg_l), ("r", leg_r)):
                troc = _subject(trial, f"{s.upper()}ASISTROCANTERDISTANCE") or (0.1288 * leg - 48.56)
                hx = c * math.cos(theta) * math.sin(beta) - (troc + radius) * math.cos(beta)
                hy = (1.0 if s == "l" else -1.0) * (0.5 * inter - c * math.sin(theta))
                hz = -c * math.cos(theta) * math.cos(beta) - (troc + radius) * math.sin(beta)
                hips[s] = origin + hx * x + hy * y + hz * z
            methods["hip"] = (
                f"Davis et al. 1991 (Plug-in Gait): leg length {leg_l:.0f}/{leg_r:.0f} mm, "
                f"inter-ASIS {inter:.0f} mm, marker radius {radius:.1f} mm"
            )
        else:
            for s in ("l", "r"):
                hx = -0.24 * depth - 9.9
                hz = -0.30 * width - 10.9
                hy = (1.0 if s == "l" else -1.0) * (0.33 * width + 7.3)
                hips[s] = origin + hx * x + hy * y + hz * z
            methods["hip"] = f"Harrington et al. 2007: pelvis width {width:.0f} mm, depth {depth:.0f} mm" + (
                " (waist markers as ASIS/PSIS)" if set_name == "CMU 41" else ""
            )
        geometry.update(hips=hips, x=x, z=z)
        return geometry

    for s in ("l", "r"):
        joint(f"hip_{s}", lambda s=s: j.__setitem__(f"hip_{s}", pelvis()["hips"][s]))
    joint("pelvis", lambda: j.__setitem__("pelvis", 0.5 * (j["hip_l"] + j["hip_r"])))

    def width_of(key: str, side: str, default_key: str) -> tuple[float, str]:
        value = _subject(trial, f"{side.upper()}{key}")
        if value:
            return value, f"{value:.0f} mm from the file"
        value = DEFAULTS_MM[default_key]
        warn = f"{default_key.replace('_', ' ')} not in the file: {value:.0f} mm assumed"
        if warn not in warnings:
            warnings.append(warn)
        return value, f"{value:.0f} mm assumed"

    for s in ("l", "r"):

        def knee(s=s):
            lat, med = role(f"knee_lat_{s}"), role(f"knee_med_{s}", False)
            if med is not None:
                j[f"knee_{s}"] = 0.5 * (lat + med)
                methods["knee"] = "mid-point of the femoral epicondyles"
            else:
                w, how = width_of("KNEEWIDTH", s, "knee_width")
                j[f"knee_{s}"] = _chord(j[f"hip_{s}"], lat, role(f"thigh_{s}"), 0.5 * w + radius)
                methods["knee"] = (
                    f"Plug-in Gait chord (hip centre, knee marker, thigh wand), knee width {how}"
                )

        def ankle(s=s):
            lat, med = role(f"ankle_lat_{s}"), role(f"ankle_med_{s}", False)
            if med is not None:
                j[f"ankle_{s}"] = 0.5 * (lat + med)
                methods["ankle"] = "mid-point of the malleoli"
            else:
                w, how = width_of("ANKLEWIDTH", s, "ankle_width")
                j[f"ankle_{s}"] = _chord(j[f"knee_{s}"], lat, role(f"tibia_{s}"), 0.5 * w + radius)
                methods["ankle"] = (
                    f"Plug-in Gait chord (knee centre, ankle marker, tibia wand), ankle width {how}"
                )

        def toe(s=s):
            t = role(f"toe_{s}", False)
            if t is None:
                t = role(f"mt2_{s}", False)
            if t is None:
                t = 0.5 * (role(f"mt1_{s}") + role(f"mt5_{s}"))
                methods["toe"] = "mid-point of the 1st and 5th metatarsal heads"
            else:
                methods.setdefault("toe", "toe marker (2nd metatarsal head)")
            j[f"toe_{s}"] = t

        joint(f"knee_{s}", knee)
        joint(f"ankle_{s}", ankle)
        joint(f"toe_{s}", toe)

    # trunk and head
    def neck():
        j["neck"] = 0.5 * (role("c7") + role("clav"))
        methods["neck"] = "mid-point of C7 and the jugular notch (CLAV)"

    def chest():
        back_m = role("t10", False)
        if back_m is None:
            back_m = role("t8", False)
        front = role("strn", False)
        if back_m is not None and front is not None:
            j["chest"] = 0.5 * (back_m + front)
            methods["chest"] = (
                f"mid-point of {labels_used.get('t10', labels_used.get('t8'))} and {labels_used['strn']}"
            )
        else:
            j["chest"] = j["pelvis"] + (0.175 / 0.295) * (j["neck"] - j["pelvis"])
            methods["chest"] = "on the pelvis-neck line (anthropometry.py proportions)"

    joint("neck", neck)
    joint("chest", chest)
    def spine():
        # fixed in the pelvis frame (a rigid pelvis carries it, as the skeleton's pelvis does):
        # anthropometry.py's lumbar joint, 0.075 H up and 0.020 H back from the mid-hip, with the
        # hip spacing 0.100 H as the measure of H
        spacing = np.linalg.norm(j["hip_l"] - j["hip_r"], axis=-1, keepdims=True)
        g = pelvis()
        j["spine"] = j["pelvis"] + spacing * (0.75 * g["z"] - 0.20 * g["x"])
        methods["spine"] = "fixed in the pelvis: 0.75 hip spacings up and 0.2 back from the mid-hip"

    joint("spine", spine)
    thorax_up = _unit(j["neck"] - j["chest"])

    def head():
        parts = [role(f"head_{p}_{s}") for p in ("front", "back") for s in ("l", "r")]
        centre = np.mean(parts, axis=0)
        j["head"] = j["neck"] + 0.8 * (centre - j["neck"])
        methods["head"] = "0.8 of the way from the neck to the head markers' centre"
        if "head_top" not in user:
            j["head_top"] = j["neck"] + 1.46 * (centre - j["neck"])
            methods["head_top"] = "1.46 of the way from the neck to the head markers' centre"

    joint("head", head)
    if "head_top" not in j:
        joint("head_top", lambda: j.__setitem__("head_top", j["head"] + 0.95 * (j["head"] - j["neck"])))

    for s in ("l", "r"):

        def shoulder(s=s):
            off, how = width_of("SHOULDEROFFSET", s, "shoulder_offset")
            j[f"shoulder_{s}"] = role(f"acromion_{s}") - (off + radius) * thorax_up
            methods["shoulder"] = f"acromion marker moved down the thorax axis by the shoulder offset ({how})"

        def wrist(s=s):
            a, b = role(f"wrist_a_{s}", False), role(f"wrist_b_{s}", False)
            j[f"wrist_{s}"] = a if b is None else b if a is None else 0.5 * (a + b)
            methods["wrist"] = (
                "mid-point of the wrist markers (styloids)"
                if a is not None and b is not None
                else "the one wrist marker"
            )

        def elbow(s=s):
            lat, med = role(f"elbow_lat_{s}"), role(f"elbow_med_{s}", False)
            if med is not None:
                j[f"elbow_{s}"] = 0.5 * (lat + med)
                methods["elbow"] = "mid-point of the humeral epicondyles"
                return
            w, how = width_of("ELBOWWIDTH", s, "elbow_width")
            sh, wr = j[f"shoulder_{s}"], j[f"wrist_{s}"]
            upper, fore = lat - sh, wr - lat
            # the flexion axis: upper x fore points medially on the left arm, laterally on the right
            normal = (1.0 if s == "l" else -1.0) * np.cross(upper, fore)
            sin_bend = np.linalg.norm(normal, axis=-1, keepdims=True) / np.maximum(
                np.linalg.norm(upper, axis=-1, keepdims=True) * np.linalg.norm(fore, axis=-1, keepdims=True),
                1e-9,
            )
            a, b = role(f"wrist_a_{s}", False), role(f"wrist_b_{s}", False)
            if a is not None and b is not None:  # nearly straight arm: the wrist bar (radial -> ulnar)
                bar = b - a
                u = _unit(upper)
                fallback = _unit(bar - np.sum(bar * u, axis=-1, keepdims=True) * u)
            else:
                fallback = _unit(normal)
            axis = np.where(sin_bend > 0.2, _unit(normal), fallback)
            j[f"elbow_{s}"] = lat + (0.5 * w + radius) * axis
            methods["elbow"] = f"elbow marker moved medially along the elbow axis (elbow width {how})"

        def wrist_bar(s=s):
            # Plug-in Gait / CMU wrist markers sit on a bar on the back of the wrist: the joint
            # centre is half the wrist thickness plus the marker radius towards the palm,
            # perpendicular to the bar and the forearm (upper x fore: palmar on the right arm)
            a, b = role(f"wrist_a_{s}", False), role(f"wrist_b_{s}", False)
            if a is None or b is None or f"wrist_{s}" in user or set_name not in ("Plug-in Gait", "CMU 41"):
                return
            w, how = width_of("WRISTWIDTH", s, "wrist_width")
            fore = j[f"wrist_{s}"] - j[f"elbow_{s}"]
            palm = (1.0 if s == "r" else -1.0) * _unit(np.cross(fore, b - a))
            j[f"wrist_{s}"] = j[f"wrist_{s}"] + (0.5 * w + radius) * palm
            methods["wrist"] = f"wrist bar mid-point moved palmar by half the wrist thickness ({how})"

        joint(f"shoulder_{s}", shoulder)
        joint(f"wrist_{s}", wrist)
        joint(f"elbow_{s}", elbow)
        wrist_bar()

    pos = np.stack([j[name] for name in JOINTS], axis=1) / 1000.0
    bad = ~np.all(np.isfinite(pos), axis=-1)
    if bad.any():
        f, k = np.argwhere(bad)[0]
        raise MarkerSetError(
            f"{fname}: the {JOINTS[k]} centre cannot be computed at frame "
            f"{trial.first_frame + f} ({int(bad.any(axis=1).sum())} frames)"
        )
    return JointCentres(
        positions=pos,
        marker_set=set_name,
        methods=methods,
        filled=dict(markers.filled),
        labels=labels_used,
        warnings=warnings,
    )
