"""Predict the ingress motion for a layout nobody captured (pure numpy).

The captured motions are grouped into *cells*: one cell = one layout x one subject (its trials).
A prediction for a target layout (and stature) blends them with weights that are the product of

* **within-cell weights**: uniform over the cell's trials of the chosen strategy, or the motion map's
  blend weights at a chosen map point (negative weights clipped, renormalised inside the cell), and
* **layout weights** over the cells: the weights of a Gaussian-process posterior mean over the
  adverbs, the layout parameters that vary among the captured cells (plus the stature when the
  subjects are mixed); kernel linear + squared-exponential, hyper-parameters by marginal likelihood
  on the training motions.  The rows sum to 1.  The cardinal basis functions of Rose, Cohen &
  Bodenheimer's "verbs and adverbs" (1998) are there too (``layout_weighting="adverbs"``).

Then the blend goes through synthesis' constraint step (issue 10, core.synthesis.synthesizer.Synthesizer with
these weights): every motion is retargeted to the target body and the new seat, the event times
are blended and the motions time-normalised onto them (only motions with the blended event order
take part), contacts are held (feet on the new floor, pelvis on the new seat), every link gets the
target manikin's length, the posture adapts to keep the exemplars' margins to the new door frame and
roof and the body volumes are pushed out of them (issue 25), and the result says whether the body
can do it at all (``Prediction.feasible``).  So a prediction and a map synthesis share one
adaptation; what prediction adds is the layout-space weighting, ``Prediction.outside`` (for every
layout parameter and the stature, how far outside the captured range the request is) and
``uncertainty_m`` (the GP posterior's expected error).
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import limits
from ..body.manikin import Manikin
from ..body.skeleton import EVENTS, JOINTS, LINKS, Motion, positions_at
from ..car.layout import LENGTH_FIELDS, Layout, validate
from ..map.gp import LinearRBF, gaussian_nll, posterior_mean_weights
from .constraints import Projector
from .synthesizer import Exemplar, SynthesisError, Synthesizer, mirror_layout

DENSE_SAMPLES = 241
"""Each captured motion is resampled once onto this many points of its own normalised time."""
DEFAULT_SAMPLES = 64
"""Points of normalised time of the validation's error measure."""
SPREAD_TOL = 1e-6
"""A parameter whose captured values differ by less than this (m) does not vary."""
RIDGE = 1e-8

_J = {j: i for i, j in enumerate(JOINTS)}


class PredictionError(ValueError):
    """No prediction possible (no motion of that strategy, bad layout, ...)."""


# --------------------------------------------------------------------------------------------
# captured motions
# --------------------------------------------------------------------------------------------


@dataclass
class Captured:
    """One captured motion as prediction uses it (same fields as synthesis.Exemplar)."""

    motion_id: str
    label: str
    subject: str
    positions: np.ndarray
    """(F, len(JOINTS), 3) metres, Z up, layout frame."""
    fps: float
    events: dict[str, float]
    layout: Layout
    stature: float


def estimate_stature(positions: np.ndarray) -> float:
    """Stature from the standing start: crown height over the first 5 % of frames (m)."""
    n = max(1, positions.shape[0] // 20)
    return float(np.median(positions[:n, _J["head_top"], 2]))


def load_captured(paths: Sequence[str | os.PathLike] | str | os.PathLike) -> list[Captured]:
    """Read motion files (or folders) with their sidecars, as the importer does.

    Events: the sidecar's when it gives all eight, else the detected ones; a motion with a missing
    event is refused with its file name (it cannot be put on the event timeline).
    """
    from ..io.capture import CaptureError, list_motion_files, load_capture

    out = []
    for path in list_motion_files(paths):
        cap = load_capture(path, detect=True)
        side = (cap.sidecar or {}).get("events") or {}
        if all(side.get(e) is not None for e in EVENTS):
            events = {e: float(side[e]) for e in EVENTS}
        else:
            events = {e: cap.events.frames.get(e) for e in EVENTS}
            missing = [e for e, f in events.items() if f is None]
            if missing:
                raise CaptureError(f"{cap.file_name}: no {', '.join(missing)} event: cannot be used for "
                                   "prediction")
        subject = (cap.sidecar or {}).get("subject")
        stature = subject.get("stature") if isinstance(subject, dict) else None
        stature = float(stature) if stature else estimate_stature(cap.motion.positions)
        out.append(Captured(cap.file_name, cap.strategy, cap.subject or cap.file_name, cap.motion.positions,
                            float(cap.motion.fps), events, cap.layout, stature))
    return out


def layout_vector(layout: Layout) -> np.ndarray:
    """The layout's length fields (layout.LENGTH_FIELDS order, metres)."""
    return np.array([float(getattr(layout, f)) for f in LENGTH_FIELDS])


# --------------------------------------------------------------------------------------------
# the library: every motion resampled once, stacked
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class Library:
    """Captured motions prepared for fast blending (what a sweep worker loads once).

    ``dense`` (N, S, J, 3): each motion at S points of its own normalised time; ``event_t`` (N, 8)
    event times on normalised time; ``duration`` (N,) clip length (s); ``ingress`` (N,) first foot
    off to second foot landed (s); ``layouts`` (N, P) layout vectors; ``links`` (N, L) median link
    lengths.
    """

    ids: list[str]
    labels: list[str]
    subjects: list[str]
    layout_records: list[Layout]
    dense: np.ndarray
    event_t: np.ndarray
    duration: np.ndarray
    ingress: np.ndarray
    statures: np.ndarray
    fps: np.ndarray
    links: np.ndarray
    layouts: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.layouts = np.stack([layout_vector(lay) for lay in self.layout_records])

    @property
    def n(self) -> int:
        return len(self.ids)

    @classmethod
    def from_captured(cls, motions: Iterable[Captured], samples: int = DENSE_SAMPLES) -> Library:
        motions = list(motions)
        if not motions:
            raise PredictionError("no captured motions to predict from")
        dense, event_t, dur, ing, links = [], [], [], [], []
        idx = np.array([(_J[a], _J[b]) for a, b in LINKS])
        for m in motions:
            p = np.asarray(m.positions, float)
            if p.ndim != 3 or p.shape[1:] != (len(JOINTS), 3) or p.shape[0] < 2:
                raise PredictionError(f"{m.motion_id}: positions must be (frames >= 2, {len(JOINTS)}, 3), "
                                      f"got {p.shape}")
            if not np.all(np.isfinite(p)):
                raise PredictionError(f"{m.motion_id}: joint positions contain NaN or infinite values")
            f = p.shape[0]
            missing = [e for e in EVENTS if m.events.get(e) is None]
            if missing:
                raise PredictionError(f"{m.motion_id}: missing event(s) {', '.join(missing)}")
            ev = np.array([float(m.events[e]) for e in EVENTS])
            if np.any(ev < 0) or np.any(ev > f - 1):
                raise PredictionError(f"{m.motion_id}: an event lies outside the motion's {f} frames")
            src = np.linspace(0.0, f - 1.0, samples)
            dense.append(positions_at(p, src))
            event_t.append(ev / (f - 1))
            dur.append((f - 1) / m.fps)
            ing.append((ev[EVENTS.index("foot2_land")] - ev[EVENTS.index("foot1_off")]) / m.fps)
            links.append(np.median(np.linalg.norm(p[:, idx[:, 1]] - p[:, idx[:, 0]], axis=-1), axis=0))
        return cls(ids=[m.motion_id for m in motions], labels=[m.label for m in motions],
                   subjects=[m.subject for m in motions], layout_records=[m.layout for m in motions],
                   dense=np.stack(dense), event_t=np.stack(event_t), duration=np.array(dur),
                   ingress=np.array(ing), statures=np.array([m.stature for m in motions]),
                   fps=np.array([m.fps for m in motions]), links=np.stack(links))

    def subset(self, keep: Sequence[int] | np.ndarray) -> Library:
        k = list(np.asarray(keep, int))
        return Library(ids=[self.ids[i] for i in k], labels=[self.labels[i] for i in k],
                       subjects=[self.subjects[i] for i in k],
                       layout_records=[self.layout_records[i] for i in k], dense=self.dense[k],
                       event_t=self.event_t[k], duration=self.duration[k], ingress=self.ingress[k],
                       statures=self.statures[k], fps=self.fps[k], links=self.links[k])

    # ------------------------------------------------------------ file (for sweep workers)
    def save(self, target) -> None:
        """Write to a path or a binary file object (npz; float32 trajectories)."""
        import json

        meta = {"ids": self.ids, "labels": self.labels, "subjects": self.subjects,
                "layouts": [lay.to_dict() for lay in self.layout_records]}
        np.savez(target, meta=np.array(json.dumps(meta)), dense=self.dense.astype(np.float32),
                 event_t=self.event_t, duration=self.duration, ingress=self.ingress,
                 statures=self.statures, fps=self.fps, links=self.links)

    @classmethod
    def load(cls, path) -> Library:
        import json

        from ..car.layout import from_dict

        name = os.path.basename(os.fspath(path)) if isinstance(path, (str, os.PathLike)) else "library"
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                arrays = {k: np.asarray(z[k], float) for k in ("dense", "event_t", "duration", "ingress",
                                                              "statures", "fps", "links")}
        except (OSError, KeyError, ValueError) as exc:
            raise PredictionError(f"{name}: not a saved prediction library ({exc})") from None
        return cls(ids=meta["ids"], labels=meta["labels"], subjects=meta["subjects"],
                   layout_records=[from_dict(d, source=name) for d in meta["layouts"]], **arrays)


# --------------------------------------------------------------------------------------------
# layout-space weights (verbs and adverbs)
# --------------------------------------------------------------------------------------------


def cardinal_weights(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Verbs-and-adverbs cardinal weights (M, n) of n example points (n, p) at targets (M, p).

    Linear part: the least-squares fit of the Kronecker deltas in [1, x] (pseudo-inverse, so fewer
    examples than dimensions still give the minimum-norm answer); radial part: Gaussians of width
    = distance to the nearest other example (Rose et al.) interpolating the residual.  Rows sum to 1.
    """
    x = np.atleast_2d(np.asarray(points, float))
    t = np.atleast_2d(np.asarray(targets, float))
    n = x.shape[0]
    if n == 1:
        return np.ones((t.shape[0], 1))
    a = np.hstack([np.ones((n, 1)), x])
    lin = np.linalg.pinv(a)  # (p+1, n)
    resid = np.eye(n) - a @ lin
    d = np.sqrt(np.maximum(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1), 0.0))
    off = d + np.diag(np.full(n, np.inf))
    width = np.min(off, axis=0)
    width = np.where(np.isfinite(width) & (width > 0), width, 1.0)
    phi = np.exp(-(d / width[None, :]) ** 2)
    coef = np.linalg.solve(phi + RIDGE * np.eye(n), resid)
    dt = np.sqrt(((t[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    w = np.hstack([np.ones((t.shape[0], 1)), t]) @ lin + np.exp(-(dt / width[None, :]) ** 2) @ coef
    return w


LayoutKernel = LinearRBF
"""Prediction's GP prior over (scaled, centred) adverbs: core.map.gp.LinearRBF (linear + RBF)."""


def gp_weights(points: np.ndarray, targets: np.ndarray, kernel: LayoutKernel, noise: float) -> np.ndarray:
    """Weights (M, n) of the GP posterior mean around the cells' mean: rows sum to 1 (core.map.gp)."""
    return posterior_mean_weights(kernel, points, targets, noise)


def fit_layout_kernel(groups: Sequence[tuple[np.ndarray, np.ndarray, float]]) -> LayoutKernel:
    """Kernel hyper-parameters by maximum marginal likelihood over groups of cells.

    Each group is (scaled centred adverbs (n, p), cell-mean outputs (n, D), noise variance); the
    output columns are independent draws of one GP (the GPLVM's likelihood).  Only training data
    enter; the fit is shared by all groups (e.g. every subject x strategy).
    """
    from scipy.optimize import minimize

    usable = [(x, y - y.mean(axis=0), nz) for x, y, nz in groups if x.shape[0] >= 2 and x.shape[1] > 0]
    if not usable:
        return LayoutKernel()

    def nll(theta: np.ndarray) -> float:
        k = LayoutKernel(*np.exp(theta))
        total = 0.0
        for x, yc, nz in usable:
            c = k(x, x) + max(nz, 1e-10) * np.eye(x.shape[0])
            try:
                total += gaussian_nll(c, yc, gradient=False, robust=False, constant=False)[0]
            except np.linalg.LinAlgError:
                return 1e30
        return float(total)

    best = None
    for start in ([-2.0, -2.0, 0.0], [-6.0, -2.0, 0.0], [-2.0, -6.0, 1.0]):
        res = minimize(nll, np.array(start), method="L-BFGS-B", bounds=[(-16, 4), (-16, 4), (-3, 3)])
        if best is None or res.fun < best.fun:
            best = res
    return LayoutKernel(*np.exp(best.x))


# --------------------------------------------------------------------------------------------
# prediction
# --------------------------------------------------------------------------------------------


@dataclass
class Prediction:
    """A predicted motion (frames at ``fps``), what it is made of and how sure it is."""

    motion: Motion
    """The adapted motion: (F, len(JOINTS), 3) positions in the target layout, at its fps."""
    event_frames: dict[str, int]
    stature: float
    target: Manikin
    layout: Layout
    weights: dict[str, float]
    """Final weight of each captured motion taking part (sums to 1; after synthesis' order rule)."""
    cell_weights: dict[str, float]
    """Layout weight of each cell ("layout|subject")."""
    outside: dict[str, float]
    """Per adverb (layout field or "stature"): how far outside the captured range (m, signed; 0 inside)."""
    uncertainty_m: float | None
    """Expected joint-position error of the prediction from the GP posterior (m): sqrt(3 x (posterior
    variance + cell noise)) per joint; grows with the distance from the captured layouts."""
    warnings: list[str] = field(default_factory=list)
    feasible: bool = True
    """False when the body cannot pass or sit in the layout (synthesis' SynthesisResult.feasible)."""
    infeasible_reason: str = ""

    @property
    def positions(self) -> np.ndarray:
        return self.motion.positions

    @property
    def fps(self) -> float:
        return float(self.motion.fps)

    @property
    def frames(self) -> int:
        return int(self.motion.positions.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.frames - 1) / self.fps

    @property
    def ingress_s(self) -> float:
        """First foot off the ground to second foot landed in the car (s)."""
        return (self.event_frames["foot2_land"] - self.event_frames["foot1_off"]) / self.fps

    @property
    def event_t(self) -> dict[str, float]:
        """Event times on normalised time 0..1."""
        return {e: f / max(self.frames - 1, 1) for e, f in self.event_frames.items()}

    @property
    def extrapolating(self) -> bool:
        return any(abs(v) > SPREAD_TOL for v in self.outside.values())

    def summary_outside(self) -> str:
        """'d 239 mm above, ...' or '' when inside."""
        parts = []
        for k, v in self.outside.items():
            if abs(v) > SPREAD_TOL:
                parts.append(f"{k} {abs(v) * (1000 if k != 'stature' else 100):.0f} "
                             f"{'mm' if k != 'stature' else 'cm'} {'above' if v > 0 else 'below'}")
        return ", ".join(parts)


def _cell_keys(lib: Library, rows: np.ndarray, by_subject: bool) -> list[str]:
    keys = []
    for i in rows:
        lay = ",".join(f"{v:.6f}" for v in lib.layouts[i])
        keys.append(f"{lay}|{lib.subjects[i] if by_subject else ''}")
    return keys


def seat_key(layout: Layout) -> tuple:
    """What synthesis' retargeting reads from the target layout (door side, seat place and height)."""
    return (layout.forward, round(layout.seat_height, 9), tuple(round(v, 9) for v in layout.seat_centre))


def seat_shift_weights(synth: Synthesizer) -> tuple[np.ndarray, np.ndarray]:
    """Per exemplar frame (padded as synth.data, (N, fmax) each): how much of a seat move
    synthesis.retarget applies.

    Retargeting moves the whole body with the pelvis: vertically by (1 - w) of a change of the
    target seat height and horizontally by (1 - clip(w, 0, 1)) of a move of the seat centre, where
    w = (pelvis z - own seated hip height) / (own standing - own seated hip height) is the exemplar's
    own (layout-independent) standing fraction.  Returns (z factor, xy factor).
    """
    n, fmax = len(synth.exemplars), synth.fmax
    fz = np.zeros((n, fmax))
    fxy = np.zeros((n, fmax))
    for i, ex in enumerate(synth.exemplars):
        own = ex.manikin()
        src_seat = ex.layout.seat_height + own.seated_hip_height
        span = own.standing_hip_height - src_seat
        pel = ex.positions[:, JOINTS.index("pelvis"), 2]
        w = (pel - src_seat) / span if abs(span) > 1e-6 else np.ones(ex.frames)
        fz[i, :ex.frames] = 1.0 - w
        fxy[i, :ex.frames] = 1.0 - np.clip(w, 0.0, 1.0)
        fz[i, ex.frames:] = fz[i, ex.frames - 1]
        fxy[i, ex.frames:] = fxy[i, ex.frames - 1]
    return fz, fxy


def relayout(synth: Synthesizer, layout: Layout) -> Synthesizer:
    """``synth`` for another layout with the same door side, without retargeting every motion again.

    Exact, because retargeting is a per-frame translation of the whole body followed by the lengths
    pass, and the lengths pass (without contacts) commutes with per-frame translations: a new seat
    adds ``seat_shift_weights`` x the seat move to every prepared frame (and its difference to the
    prepared event velocities); the contact channels are the exemplars' own; the new mock-up gets its
    own projector.  It reads the Synthesizer's prepared arrays (data, event_velocity, seat_floor), so
    tests/core/test_predict.py checks it against a fresh Synthesizer for roof, seat and floor moves.
    (Its natural home is core.synthesis.synthesizer; kept here until synthesis offers it.)
    """
    if layout.forward != synth.layout.forward:
        raise PredictionError("relayout keeps the door side; prepare a new synthesiser for the other side")
    new = copy.copy(synth)
    frame = mirror_layout(layout) if synth.mirrored else layout  # synthesis' (left-door) frame
    dz = frame.seat_height - synth.frame_layout.seat_height
    dxy = np.array(frame.seat_centre[:2]) - np.array(synth.frame_layout.seat_centre[:2])
    if dz != 0.0 or np.any(dxy != 0.0):
        if getattr(synth, "_seat_factors", None) is None:
            synth._seat_factors = seat_shift_weights(synth)
        fz, fxy = synth._seat_factors
        delta = np.stack([fxy * dxy[0], fxy * dxy[1], fz * dz], axis=-1)  # (N, fmax, 3)
        npos = len(JOINTS) * 3
        data = synth.data.copy()
        data[..., :npos] += np.tile(delta, (1, 1, len(JOINTS)))
        new.data = data
        ev = synth.event_frames.astype(int)
        lo = np.maximum(ev - 1, 0)
        hi = np.minimum(ev + 1, synth.last.astype(int)[:, None])
        rows = np.arange(len(ev))[:, None]
        dv = (delta[rows, hi] - delta[rows, lo]) / np.maximum(hi - lo, 1)[..., None]  # (N, 8, 3)
        new.event_velocity = synth.event_velocity + np.tile(dv, (1, 1, len(JOINTS)))
        new.seat_floor = synth.seat_floor + dz
    new.layout = layout
    new.frame_layout = frame
    new.projector = Projector(synth.frame_target, frame)
    return new


class Predictor:
    """Predictions from one library (build once, call ``predict`` many times).

    The adverbs are scaled once for the whole library (centre and standard deviation of every
    layout field and the stature over the distinct cells); the GP kernel is fitted on first use
    from this library only (``fit_layout_kernel``), one for subject-specific predictions (groups =
    strategy x subject, adverbs = layout) and one for mixed subjects (groups = strategy, adverbs =
    layout + stature).

    The adaptation to the target layout is synthesis' own (core.synthesis.synthesizer.Synthesizer: retarget,
    event-aligned blend, contacts, lengths, collisions).  Prepared synthesisers are cached per
    (motions, target, door side) and moved to a new layout by ``relayout`` (exact), so a sweep
    prepares each strategy x stature once.
    """

    NAMES: tuple[str, ...] = tuple(LENGTH_FIELDS) + ("stature",)
    CACHE_SIZE = 16

    def __init__(self, library: Library, kernels: Mapping[str, LayoutKernel] | None = None) -> None:
        self.lib = library
        adv = np.hstack([library.layouts, library.statures[:, None]])
        cells = np.unique(np.round(adv, 6), axis=0)
        self.centre = cells.mean(axis=0)
        spread = cells.max(axis=0) - cells.min(axis=0)
        self.vary = spread > SPREAD_TOL
        self.scale = np.where(self.vary, cells.std(axis=0), 1.0)
        self.range = (cells.min(axis=0), cells.max(axis=0))
        self._kernels: dict[str, LayoutKernel] = dict(kernels or {})
        self._exemplars: dict[int, Exemplar] = {}
        self._synths: dict[tuple, list[Synthesizer]] = {}
        """(motions, body, door side, fps) -> [as prepared, moved to the last layout asked for]."""

    @property
    def strategies(self) -> list[str]:
        return sorted({lab for lab in self.lib.labels if lab})

    def _dims(self, mixed: bool) -> np.ndarray:
        dims = self.vary.copy()
        if not mixed:
            dims[-1] = False
        return dims

    def _scaled(self, adv: np.ndarray, mixed: bool) -> np.ndarray:
        dims = self._dims(mixed)
        return ((adv - self.centre) / self.scale)[..., dims]

    def _groups(self, mixed: bool) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """(scaled adverbs, cell means, noise) per strategy (x subject) group of this library."""
        lib = self.lib
        keys = sorted({(lib.labels[i], "" if mixed else lib.subjects[i]) for i in range(lib.n)})
        out = []
        for label, subj in keys:
            rows = np.array([i for i in range(lib.n) if lib.labels[i] == label
                             and (mixed or lib.subjects[i] == subj)])
            adv, y, nz = self._cells(rows, mixed, None)
            out.append((self._scaled(adv, mixed), y, nz))
        return out

    def _cells(self, rows: np.ndarray, mixed: bool, within: np.ndarray | None):
        """Cell adverbs (n, P+1), cell-mean outputs (n, D) on a coarse time grid, noise variance."""
        lib = self.lib
        keys = _cell_keys(lib, rows, by_subject=True)
        cells = sorted(set(keys))
        coarse = lib.dense[:, :: max(1, lib.dense.shape[1] // 30)].reshape(lib.n, -1)
        adv, y, dev, count = [], [], [], []
        for c in cells:
            r = rows[[k == c for k in keys]]
            adv.append(np.concatenate([lib.layouts[r[0]], [float(np.mean(lib.statures[r]))]]))
            m = coarse[r].mean(axis=0)
            y.append(m)
            if r.size > 1:
                dev.append(np.mean((coarse[r] - m) ** 2) * r.size / (r.size - 1))
                count.append(r.size)
        noise = float(np.mean(dev) / np.mean(count)) if dev else 1e-6
        return np.stack(adv), np.stack(y), noise

    def kernel(self, mixed: bool) -> LayoutKernel:
        key = "mixed" if mixed else "subject"
        if key not in self._kernels:
            self._kernels[key] = fit_layout_kernel(self._groups(mixed))
        return self._kernels[key]

    def exemplar(self, i: int) -> Exemplar:
        """Library motion ``i`` as a synthesis exemplar (its dense samples as frames, events rounded)."""
        ex = self._exemplars.get(i)
        if ex is None:
            lib = self.lib
            last = lib.dense.shape[1] - 1
            events = {e: int(round(t * last)) for e, t in zip(EVENTS, lib.event_t[i])}
            ex = Exemplar(lib.ids[i], lib.labels[i], lib.subjects[i], np.asarray(lib.dense[i], float),
                          last / float(lib.duration[i]), events, lib.layout_records[i],
                          float(lib.statures[i]))
            self._exemplars[i] = ex
        return ex

    def _synthesizer(self, rows: np.ndarray, target: Manikin, layout: Layout, fps: float) -> Synthesizer:
        """A prepared synthesiser for these motions, body and layout (cached; see ``relayout``)."""
        key = (tuple(int(i) for i in rows), target.key(), layout.forward, float(fps))
        pair = self._synths.get(key)
        if pair is None:
            base = Synthesizer([self.exemplar(int(i)) for i in rows], target, layout, fps)
            while len(self._synths) >= self.CACHE_SIZE:
                self._synths.pop(next(iter(self._synths)))
            pair = self._synths[key] = [base, base]
        if pair[1].layout != layout:  # always moved from the prepared one, so nothing accumulates
            pair[1] = relayout(pair[0], layout)
        return pair[1]

    def target_for(self, rows: np.ndarray, subject: str | None, stature: float | None) -> Manikin:
        """The body to adapt to: the subject's own (from a captured motion) or one of ``stature``."""
        if subject and stature is None:
            return self.exemplar(int(rows[0])).manikin()
        return Manikin.from_stature(float(stature) if stature is not None
                                    else float(np.median(self.lib.statures[rows])))

    def predict(
        self,
        layout: Layout,
        *,
        strategy: str | None = None,
        subject: str | None = None,
        stature: float | None = None,
        target: Manikin | None = None,
        map_weights: Mapping[str, float] | None = None,
        fps: float | None = None,
        exclude_layout: Layout | None = None,
        layout_weighting: str = "gp",
        extrapolation: str = "clamp",
        name: str = "prediction",
    ) -> Prediction:
        """Predict the motion for ``layout``.

        strategy: only motions with that label (a strategy group); subject: only that subject's
        motions (adverbs = layout only); otherwise all subjects, with the stature as an adverb.
        target: the body to adapt to (default: the subject's own, else a manikin of ``stature``, else
        of the median stature).  map_weights: {motion id: weight} at a map point (MotionMap.weights),
        used inside each cell.  exclude_layout: leave that layout's motions out.  layout_weighting:
        "gp" (the method), "adverbs" (RBF + linear cardinal weights, unregularised), "nearest" (the
        captured cell nearest in layout space: a baseline) or "none" (all cells alike: plain map
        synthesis).  extrapolation: "clamp" (default) blends at the nearest point of the captured
        range and leaves the rest to the constraint step; "linear" lets the weights extrapolate.
        The uncertainty is always that of the true target.  fps: frame rate of the result (default
        the library's median capture rate).
        """
        layout = validate(layout)
        lib = self.lib
        rows = np.arange(lib.n)
        if strategy:
            rows = rows[[lib.labels[i] == strategy for i in rows]]
        if subject:
            rows = rows[[lib.subjects[i] == subject for i in rows]]
        if exclude_layout is not None:
            ex = layout_vector(exclude_layout)
            rows = rows[[not np.allclose(lib.layouts[i], ex, atol=1e-9) for i in rows]]
        within = np.ones(lib.n)
        if map_weights is not None:
            within = np.array([max(0.0, float(map_weights.get(i, 0.0))) for i in lib.ids])
            rows = rows[within[rows] > 0.0]
        if rows.size == 0:
            what = " ".join(x for x in (f"strategy {strategy!r}" if strategy else "",
                                        f"subject {subject!r}" if subject else "") if x)
            raise PredictionError(f"no captured motion to predict from{' for ' + what if what else ''}")
        if target is not None:
            stature = target.stature
        if stature is not None and not limits.STATURE.contains(stature):
            raise PredictionError(f"stature {stature!r} m: expected {limits.STATURE.what} of "
                                  f"{limits.STATURE.describe()}")
        body = target if target is not None else self.target_for(rows, subject, stature)
        stature = float(body.stature) if stature is None else float(stature)
        mixed = not subject
        keys = _cell_keys(lib, rows, by_subject=True)
        cells = sorted(set(keys))
        cell_of = np.array([cells.index(k) for k in keys])
        cell_rows = [rows[cell_of == c] for c in range(len(cells))]
        adv = np.stack([np.concatenate([lib.layouts[r[0]], [float(np.mean(lib.statures[r]))]])
                        for r in cell_rows])
        target_adv = np.concatenate([layout_vector(layout), [stature]])
        lo, hi = adv.min(axis=0), adv.max(axis=0)
        outside = {n: float(target_adv[k] - hi[k] if target_adv[k] > hi[k] + SPREAD_TOL else
                            (target_adv[k] - lo[k] if target_adv[k] < lo[k] - SPREAD_TOL else 0.0))
                   for k, n in enumerate(self.NAMES)}
        if not mixed:
            outside.pop("stature")
        xs, ts = self._scaled(adv, mixed), self._scaled(target_adv, mixed)
        true_ts = ts
        if extrapolation == "clamp":
            ts = np.clip(ts, xs.min(axis=0), xs.max(axis=0))
        elif extrapolation != "linear":
            raise ValueError(f"extrapolation must be 'clamp' or 'linear', got {extrapolation!r}")
        unc = None
        if layout_weighting == "gp":
            kern = self.kernel(mixed)
            noise = self._cells(rows, mixed, None)[2]
            cw = gp_weights(xs, ts[None, :], kern, noise)[0]
            c = kern(xs, xs) + max(noise, 1e-10) * np.eye(len(cells))
            kt = kern(true_ts[None, :], xs)[0]
            var = float(kern(true_ts[None, :], true_ts[None, :])[0, 0] - kt @ np.linalg.solve(c, kt))
            unc = math.sqrt(3.0 * max(var, 0.0) + 3.0 * noise)
        else:
            cw = self._layout_weights(xs, ts, layout_weighting)
        w = np.zeros(rows.size)
        for c, r in enumerate(cell_rows):
            w[np.isin(rows, r)] = cw[c] * within[r] / within[r].sum()
        fps = float(fps) if fps else float(np.median(lib.fps[rows]))
        try:
            result = self._synthesizer(rows, body, layout, fps).synthesize(w, name)
        except SynthesisError as exc:
            raise PredictionError(str(exc)) from None
        used = np.flatnonzero(result.weights)
        out = Prediction(
            motion=result.motion, event_frames=dict(result.event_frames), stature=stature, target=body,
            layout=layout, weights={lib.ids[rows[i]]: float(result.weights[i]) for i in used},
            cell_weights={cells[c]: float(cw[c]) for c in range(len(cells))},
            outside=outside, uncertainty_m=unc, warnings=list(result.warnings), feasible=result.feasible,
            infeasible_reason=result.infeasible_reason)
        if out.extrapolating:
            out.warnings.append(f"outside the captured range: {out.summary_outside()}")
        return out

    @staticmethod
    def _layout_weights(xs: np.ndarray, ts: np.ndarray, how: str) -> np.ndarray:
        n = xs.shape[0]
        if how == "none":
            return np.full(n, 1.0 / n)
        if how == "nearest":
            d = np.sum((xs - ts) ** 2, axis=1) if xs.shape[1] else np.zeros(n)
            near = np.flatnonzero(d <= d.min() + 1e-12)
            out = np.zeros(n)
            out[near] = 1.0 / near.size
            return out
        if how != "adverbs":
            raise ValueError(f"layout_weighting must be 'adverbs', 'nearest' or 'none', got {how!r}")
        if xs.shape[1] == 0:
            return np.full(n, 1.0 / n)
        return cardinal_weights(xs, ts[None, :])[0]


# --------------------------------------------------------------------------------------------
# evaluation helpers
# --------------------------------------------------------------------------------------------


def on_normalised_time(positions: np.ndarray, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """A captured motion (F, J, 3) at ``samples`` evenly spaced points of normalised time."""
    p = np.asarray(positions, float)
    return positions_at(p, np.linspace(0.0, p.shape[0] - 1.0, samples))


def joint_error(a: np.ndarray, b: np.ndarray) -> float:
    """Mean joint-position error (m) between two motions on the same normalised-time samples."""
    return float(np.mean(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)))
