"""The motion map: the training set of motion features and the trained 2-D map (docs/method.md §5).

Pure numpy (never imports bpy).  The flow, shared by the Blender operator, the ``train`` CLI and
the tests::

    entries = [entry_from_motion(id, motion, events, label=..., layout=..., stamp=...), ...]
    ts = build_training_set(entries)          # validates; ts.warnings lists what was left out
    mmap = train_map(ts, seed=0)              # GPLVM fit; raises gplvm.Cancelled on request
    text = json.dumps(mmap.to_dict())         # .blend text / model file
    mmap = MotionMap.from_dict(json.loads(text))

Validation (``build_training_set``)
-----------------------------------
* a motion with problems (flagged by the library, or missing events) is left out with a warning
  naming it and the reason;
* a feature with NaN / inf values is an error naming the motion (it means the capture or the
  event frames are broken, and silently dropping it would change the map behind the user's back);
* fewer than 3 usable motions is an error (the map needs at least 3 points to say anything);
* identical motions (same feature to 1e-9 of the data's spread) are a warning: they land on the
  same point, training goes on (the GPLVM's white-noise term keeps K positive definite);
* all usable motions identical is an error (there is nothing to lay out).

Feature scaling (settled here)
------------------------------
``u' = (u - mean) / sigma`` with the per-column mean and ONE global scalar
``sigma = sqrt(mean over columns of the column variance)``.  Columns are *not* standardised one by
one: the features already share units (radians and unit vectors, see features.py), the paper's
similarity is the plain Euclidean ``||u_s - u_t||``, and per-column standardisation would blow up
columns that hardly vary (e.g. the vertical trunk-heading component at an event where everybody is
upright) into noise.  A single scalar keeps that metric exactly (up to the factor 1/sigma) while
making the scaled data's mean column variance 1, so the GPLVM's hyper-parameters and the map's
predictive variance (the shading) are on the same scale for any data set: a variance near 0 means
"the map knows this place", near ``rbf_variance + bias_variance`` (about 1) "no data here".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..body.skeleton import EVENTS, Motion
from ..car.layout import Layout
from ..feature.features import MOTION_DIM, FeatureError, motion_feature
from . import gplvm as _gplvm
from .blas import limit_blas_threads, single_blas_thread

__all__ = [
    "Cancelled",
    "MapInputError",
    "MotionEntry",
    "MotionMap",
    "TrainingSet",
    "build_training_set",
    "entry_from_motion",
    "train_map",
]

FORMAT_NAME = "ingress_addon.motion_map"
FORMAT_VERSION = 1
MIN_MOTIONS = 3
DEFAULT_MAX_ITERS = 1000
DEFAULT_RESTARTS = 4
"""Fits per training: the PCA start plus 3 starts perturbed with the seed; the best log posterior
wins (the objective has many local optima, see gplvm.py).  About 4x the time of one fit."""
MAP_FTOL = 1e-7
"""The fit ends when an iteration improves the objective by less than this, relative (L-BFGS-B
ftol; the GPLVM's own default, 1e-10, runs into the 1000-iteration cap here).  On the 80-clip
sample set the map then differs from the fully converged one (ftol 1e-12, ~3000 iterations) by
about 0.5 % of its extent and by < 0.1 in -log posterior (of ~757), in about 400 iterations;
benchmarks/bench_map.py measures it again on every run (results/map.md)."""
IDENTICAL_TOL = 1e-9
"""Two features closer than this times the data's RMS spread count as identical."""

Cancelled = _gplvm.Cancelled
"""Raised by ``train_map`` when the progress callback returns False."""

ProgressCallback = Callable[[int, float], bool | None]


class MapInputError(ValueError):
    """The motions cannot give a map (too few, NaN features, ...).  ``motion`` names the culprit."""

    def __init__(self, message: str, motion: str | None = None) -> None:
        super().__init__(message)
        self.motion = motion


# --------------------------------------------------------------------------------------------
# training set
# --------------------------------------------------------------------------------------------


@dataclass
class MotionEntry:
    """One candidate motion for training: its feature (None if it could not be computed) and metadata.

    ``id`` is what names the motion to the user (the action name in Blender, the file path in the
    CLI); ``stamp`` is the library's event-version stamp (anything with a stable ``str``);
    ``problems`` non-empty means "leave it out" (the reasons are shown in the warning);
    ``events`` ({event: frame}) and ``source`` (file path) are kept in the map for synthesis.
    """

    id: str
    feature: np.ndarray | None
    label: str = ""
    layout: str = ""
    stamp: str = ""
    problems: tuple[str, ...] = ()
    events: dict[str, float] | None = None
    source: str = ""


def entry_from_motion(
    motion_id: str,
    motion: Motion,
    events: Mapping[str, int | float | None],
    *,
    label: str = "",
    layout: str = "",
    stamp: Any = "",
    problems: Sequence[str] = (),
    source: str = "",
    car_layout: Layout | None = None,
) -> MotionEntry:
    """Compute a motion's 144-D feature into an entry, in the car frame of ``car_layout`` (the layout
    the motion was captured in; None: the motion's ``meta["layout"]``, see features.motion_feature).

    Missing events become a problem (the motion is left out with a warning); any other failure to
    compute the feature (NaN joint positions, a degenerate pose, an event outside the motion)
    raises MapInputError naming the motion.
    """
    probs = list(problems)
    missing = [e for e in EVENTS if events.get(e) is None]
    feature = None
    if missing:
        probs.append(f"missing event(s) {', '.join(missing)}")
    elif not probs:
        try:
            feature = motion_feature(motion, events, car_layout)
        except FeatureError as exc:
            raise MapInputError(f"{motion_id}: cannot compute the motion feature: {_strip(exc)}",
                                motion_id) from None
    ev = {e: float(events[e]) for e in EVENTS if events.get(e) is not None}
    return MotionEntry(motion_id, feature, str(label or ""), str(layout or ""), str(stamp), tuple(probs),
                       ev, str(source or ""))


def _strip(exc: Exception) -> str:
    text = str(exc)
    return text.split(": ", 1)[1] if text.startswith("motion '") and ": " in text else text


@dataclass
class TrainingSet:
    """Validated training data: features (N x D) and, per row, id, label, layout, event stamp,
    event frames and source file (the last two may be empty).

    ``excluded`` maps the ids left out to the reason; ``warnings`` are the user-facing messages
    (left-out motions, identical motions).  Build it with ``build_training_set``.
    """

    features: np.ndarray
    ids: list[str]
    labels: list[str]
    layouts: list[str]
    stamps: list[str]
    excluded: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    events: list[dict[str, float]] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.n
        self.events = list(self.events) or [{} for _ in range(n)]
        self.sources = list(self.sources) or ["" for _ in range(n)]
        if not (len(self.ids) == len(self.labels) == len(self.layouts) == len(self.stamps)
                == len(self.events) == len(self.sources) == n):
            raise ValueError("training set: per-motion lists do not match the number of features")

    @property
    def n(self) -> int:
        return int(self.features.shape[0])

    def stamp_map(self) -> dict[str, str]:
        """{motion id: event stamp} of the motions used, what ``MotionMap.is_stale`` compares."""
        return dict(zip(self.ids, self.stamps))


def build_training_set(entries: Iterable[MotionEntry], *, min_motions: int = MIN_MOTIONS) -> TrainingSet:
    """Validate candidate motions into a TrainingSet (rules in the module docstring).

    Raises MapInputError with a message naming the motion(s) and the problem.
    """
    entries = list(entries)
    seen: set[str] = set()
    for e in entries:
        if e.id in seen:
            raise MapInputError(f"{e.id}: the same motion is listed twice", e.id)
        seen.add(e.id)

    excluded: dict[str, str] = {}
    usable: list[MotionEntry] = []
    dim: int | None = None
    for e in entries:
        if e.problems or e.feature is None:
            excluded[e.id] = "; ".join(e.problems) if e.problems else "no feature (events missing?)"
            continue
        f = np.asarray(e.feature, dtype=float)
        if f.ndim != 1:
            raise MapInputError(f"{e.id}: feature must be a vector, got shape {f.shape}", e.id)
        if dim is None:
            dim = f.shape[0]
        elif f.shape[0] != dim:
            raise MapInputError(f"{e.id}: feature has {f.shape[0]} values, the others {dim}", e.id)
        bad = np.flatnonzero(~np.isfinite(f))
        if bad.size:
            raise MapInputError(
                f"{e.id}: the motion feature contains NaN or infinite values "
                f"({bad.size} of {f.shape[0]}, first at index {int(bad[0])}"
                f"{_feature_name(int(bad[0]), f.shape[0])})", e.id)
        usable.append(MotionEntry(e.id, f, e.label, e.layout, e.stamp, (), dict(e.events or {}), e.source))

    warnings: list[str] = []
    if excluded:
        warnings.append(f"{len(excluded)} motion(s) left out of training: "
                        + "; ".join(f"{k} ({v})" for k, v in excluded.items()))
    if len(usable) < min_motions:
        names = ", ".join(e.id for e in usable) or "none"
        more = f"; left out: {', '.join(excluded)}" if excluded else ""
        raise MapInputError(f"need at least {min_motions} usable motions to train a map, got "
                            f"{len(usable)} (usable: {names}{more})",
                            usable[0].id if len(usable) == 1 else None)

    feats = np.stack([e.feature for e in usable])
    spread = math.sqrt(float(np.mean(feats.var(axis=0))))
    if not spread > 0.0:
        raise MapInputError(f"all {len(usable)} usable motions have identical features: nothing to "
                            "lay out on a map")
    # identical pairs
    # identical pairs: a cheap Gram-matrix screen, then the exact check on the few candidates
    fc = feats - feats.mean(axis=0)
    sq = np.sum(fc * fc, axis=1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * fc @ fc.T
    tol2 = (IDENTICAL_TOL * spread) ** 2 * feats.shape[1]
    for i, j in np.argwhere(np.triu(d2 <= 1e-6 * spread**2 * feats.shape[1], 1)):
        if float(np.sum((feats[i] - feats[j]) ** 2)) > tol2:
            continue
        how = "identical" if np.array_equal(feats[i], feats[j]) else "almost identical"
        warnings.append(f"{usable[i].id} and {usable[j].id} have {how} features: they will sit on "
                        "the same point of the map")
    return TrainingSet(
        features=feats,
        ids=[e.id for e in usable],
        labels=[e.label for e in usable],
        layouts=[e.layout for e in usable],
        stamps=[e.stamp for e in usable],
        excluded=excluded,
        warnings=warnings,
        events=[dict(e.events or {}) for e in usable],
        sources=[e.source for e in usable],
    )


def _feature_name(index: int, dim: int) -> str:
    if dim != MOTION_DIM:
        return ""
    from ..feature.features import FEATURE_NAMES

    return f", {FEATURE_NAMES[index]}"


# --------------------------------------------------------------------------------------------
# the trained map
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class MotionMap:
    """A trained motion map: the GPLVM over the scaled features plus what it was trained on.

    ``latent`` (N x 2) is the map position of every motion (row order = ``ids``); ``feature_mean``
    (D,) and ``feature_scale`` (scalar) are the feature scaling (module docstring); ``stamps`` the
    event-version stamp of each motion at training time, ``events`` its event frames ({event:
    frame}, possibly empty) and ``sources`` its file ("" if unknown).  Treat it as immutable.
    """

    model: _gplvm.GPLVM
    ids: list[str]
    labels: list[str]
    layouts: list[str]
    stamps: list[str]
    feature_mean: np.ndarray
    feature_scale: float
    seed: int = 0
    max_iters: int = DEFAULT_MAX_ITERS
    excluded: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    events: list[dict[str, float]] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.model.n
        self.events = list(self.events) or [{} for _ in range(n)]
        self.sources = list(self.sources) or ["" for _ in range(n)]
        if not (len(self.ids) == len(self.labels) == len(self.layouts) == len(self.stamps)
                == len(self.events) == len(self.sources) == n):
            raise ValueError("motion map: per-motion lists do not match the model's size")

    # ------------------------------------------------------------ basics
    @property
    def latent(self) -> np.ndarray:
        return self.model.latent

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def info(self) -> dict[str, Any]:
        """Optimiser report (iterations, converged, neg_log_posterior, ...)."""
        return dict(self.model.info)

    def index(self, motion_id: str) -> int:
        return self.ids.index(motion_id)

    def scale_features(self, u: Any) -> np.ndarray:
        """Raw features (D,) or (M, D) -> the scaled rows the GPLVM was trained on."""
        return (np.asarray(u, dtype=float) - self.feature_mean) / self.feature_scale

    def unscale_features(self, u: Any) -> np.ndarray:
        return np.asarray(u, dtype=float) * self.feature_scale + self.feature_mean

    # ------------------------------------------------------------ queries
    def predict(self, points: Any) -> tuple[np.ndarray, np.ndarray]:
        """Mean raw feature (M, D) and predictive variance (M,) at map points (scaled units)."""
        with single_blas_thread():
            mean, var = self.model.predict(points)
        return self.unscale_features(mean), var

    def variance(self, points: Any) -> np.ndarray | float:
        """Predictive variance at map point(s) (0 = known here; about ``prior_variance`` = no data)."""
        with single_blas_thread():
            return self.model.predict(points)[1]

    @property
    def prior_variance(self) -> float:
        """The variance far away from every motion: rbf + bias variance."""
        return float(self.model.rbf_variance + self.model.bias_variance)

    def certainty(self, point: Any) -> float:
        """1 at a motion's own point, towards 0 far from the data (1 - variance / prior variance)."""
        return float(np.clip(1.0 - float(self.variance(np.asarray(point, float))) / self.prior_variance,
                             0.0, 1.0))

    def weights(self, points: Any, smoothing: bool | None = None) -> np.ndarray:
        """Blend weights s(r) over the motions (row order = ``ids``), each set summing to 1.

        ``smoothing`` None: the GPLVM's recommended kind (see gplvm.GPLVM.weights)."""
        with single_blas_thread():
            if smoothing is None:
                return self.model.weights(points)
            return self.model.weights(points, smoothing=smoothing)

    def project(self, features: Any) -> np.ndarray:
        """Map point(s) of new raw motion feature(s)."""
        with single_blas_thread():
            return self.model.project(self.scale_features(features))

    def nearest(self, point: Any) -> str:
        """Id of the motion whose map point is nearest to ``point``."""
        p = np.asarray(point, dtype=float).reshape(1, 2)
        return self.ids[int(np.argmin(np.sum((self.latent - p) ** 2, axis=1)))]

    def group_labels(self) -> list[str]:
        """The non-empty strategy labels, sorted."""
        return sorted({lab for lab in self.labels if lab})

    def group_centres(self, by: str = "label") -> dict[str, tuple[float, float]]:
        """Mean map point of each group's motions: by strategy ``label`` or by ``layout``.

        Motions without a label (empty string) form no group.
        """
        keys = self._keys(by)
        out: dict[str, tuple[float, float]] = {}
        for k in sorted({k for k in keys if k}):
            pts = self.latent[[i for i, kk in enumerate(keys) if kk == k]]
            c = pts.mean(axis=0)
            out[k] = (float(c[0]), float(c[1]))
        return out

    def _keys(self, by: str) -> list[str]:
        if by == "label":
            return self.labels
        if by == "layout":
            return self.layouts
        raise ValueError(f"group by 'label' or 'layout', got {by!r}")

    def loo_strategy_accuracy(self, by: str = "label") -> float | None:
        """Leave-one-out 1-NN classification accuracy of the labels in the 2-D map (0..1).

        Only labelled motions take part; None when fewer than 2 are labelled.
        """
        keys = self._keys(by)
        idx = [i for i, k in enumerate(keys) if k]
        if len(idx) < 2:
            return None
        errors = _gplvm.loo_nn_errors(self.latent[idx], np.array([keys[i] for i in idx]))
        return 1.0 - errors / len(idx)

    def bounds(self, margin: float = 0.25) -> tuple[float, float, float, float]:
        """Square map extent (xmin, xmax, ymin, ymax) around the motions, ``margin`` x span each side."""
        lo, hi = self.latent.min(axis=0), self.latent.max(axis=0)
        centre = 0.5 * (lo + hi)
        half = 0.5 * float(np.max(hi - lo))
        half = max(half, 0.5 * self.model.lengthscale, 1e-3) * (1.0 + 2.0 * margin)
        return (float(centre[0] - half), float(centre[0] + half),
                float(centre[1] - half), float(centre[1] + half))

    def variance_grid(self, size: int | tuple[int, int] = 150,
                      bounds: tuple[float, float, float, float] | None = None) -> np.ndarray:
        """(ny, nx) predictive variance over ``bounds`` (default ``self.bounds()``), row 0 at ymin."""
        with single_blas_thread():
            return _gplvm.variance_grid(self.model, bounds or self.bounds(), size)

    # ------------------------------------------------------------ staleness
    def stamp_map(self) -> dict[str, str]:
        return dict(zip(self.ids, self.stamps))

    def stale_reasons(self, current_stamps: Mapping[str, Any]) -> list[str]:
        """Why the map no longer matches the library ([] = up to date).

        ``current_stamps`` maps the id of every motion that would be used for training *now* to
        its current event stamp.  Added, removed and re-evented motions are reported.
        """
        cur = {str(k): str(v) for k, v in current_stamps.items()}
        old = self.stamp_map()
        reasons = []
        gone = [k for k in old if k not in cur]
        new = [k for k in cur if k not in old]
        changed = [k for k in old if k in cur and cur[k] != old[k]]
        if gone:
            reasons.append(f"{len(gone)} motion(s) gone or now left out: {', '.join(gone)}")
        if new:
            reasons.append(f"{len(new)} motion(s) not in the map: {', '.join(new)}")
        if changed:
            reasons.append(f"events changed on {len(changed)} motion(s): {', '.join(changed)}")
        return reasons

    def is_stale(self, current_stamps: Mapping[str, Any]) -> bool:
        """True when motions or their events changed since training (see ``stale_reasons``)."""
        return bool(self.stale_reasons(current_stamps))

    # ------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (exact float round trip)."""
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "ids": list(self.ids),
            "labels": list(self.labels),
            "layouts": list(self.layouts),
            "stamps": list(self.stamps),
            "feature_mean": self.feature_mean.tolist(),
            "feature_scale": float(self.feature_scale),
            "scaling": "centred, divided by one global RMS column deviation",
            "seed": int(self.seed),
            "max_iters": int(self.max_iters),
            "excluded": dict(self.excluded),
            "warnings": list(self.warnings),
            "events": [dict(e) for e in self.events],
            "sources": list(self.sources),
            "gplvm": self.model.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MotionMap:
        """Rebuild a map saved by ``to_dict``; ValueError on a foreign, newer or broken record."""
        if not isinstance(data, Mapping) or data.get("format") != FORMAT_NAME:
            fmt = data.get("format") if isinstance(data, Mapping) else type(data).__name__
            raise ValueError(f"not a saved motion map (format {fmt!r})")
        if int(data.get("version", -1)) > FORMAT_VERSION:
            raise ValueError(f"saved motion map version {data.get('version')} is newer than this "
                             f"add-on understands ({FORMAT_VERSION})")
        try:
            model = _gplvm.GPLVM.from_dict(data["gplvm"])
            ids = [str(v) for v in data["ids"]]
            labels = [str(v) for v in data["labels"]]
            layouts = [str(v) for v in data["layouts"]]
            stamps = [str(v) for v in data["stamps"]]
            mean = np.array(data["feature_mean"], dtype=float)
            scale = float(data["feature_scale"])
            events = [{str(k): float(v) for k, v in dict(e).items()} for e in data.get("events", [])]
            sources = [str(v) for v in data.get("sources", [])]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"saved motion map is incomplete: {exc}") from exc
        n = model.n
        if not (len(ids) == len(labels) == len(layouts) == len(stamps) == n
                and len(events) in (0, n) and len(sources) in (0, n)):
            raise ValueError("saved motion map: per-motion lists do not match the model's size")
        if mean.shape != (model.train.shape[1],) or not scale > 0.0 or model.latent_dim != 2:
            raise ValueError("saved motion map: inconsistent feature scaling or latent size")
        for what, values in (("latent point", model.latent), ("training feature", model.train),
                             ("feature mean", mean), ("feature scale", [scale])):
            rows = np.asarray(values, dtype=float).reshape(len(values), -1)
            bad = np.flatnonzero(~np.isfinite(rows).all(axis=1))
            if bad.size:
                who = f" of {ids[bad[0]]}" if what in ("latent point", "training feature") else ""
                raise ValueError(f"saved motion map: a {what}{who} is not a finite number (NaN or "
                                 "infinite); the file is damaged, train the map again")
        return cls(model=model, ids=ids, labels=labels, layouts=layouts, stamps=stamps,
                   feature_mean=mean, feature_scale=scale, seed=int(data.get("seed", 0)),
                   max_iters=int(data.get("max_iters", DEFAULT_MAX_ITERS)),
                   excluded={str(k): str(v) for k, v in dict(data.get("excluded", {})).items()},
                   warnings=[str(w) for w in data.get("warnings", [])], events=events, sources=sources)


# --------------------------------------------------------------------------------------------
# training
# --------------------------------------------------------------------------------------------


def feature_scaling(features: np.ndarray) -> tuple[np.ndarray, float]:
    """(column mean, global RMS column deviation) of an N x D feature array (module docstring)."""
    mean = features.mean(axis=0)
    scale = math.sqrt(float(np.mean(features.var(axis=0))))
    if not scale > 0.0:
        raise MapInputError("all motions have identical features: nothing to lay out on a map")
    return mean, scale


def train_map(
    training_set: TrainingSet,
    seed: int = 0,
    max_iters: int = DEFAULT_MAX_ITERS,
    callback: ProgressCallback | None = None,
    ftol: float = MAP_FTOL,
    blas_threads: int | None = 1,
    restarts: int = DEFAULT_RESTARTS,
) -> MotionMap:
    """Fit the GPLVM (2-D, RBF + bias + white) to the scaled features from ``restarts`` starts (the
    PCA start, then starts perturbed with ``seed``) and keep the best log posterior.

    The map's ``warnings`` are the training set's (motions left out, identical motions) followed
    by the fit's (``gplvm.check_data``; not converged), in words for the user.

    ``callback(iteration, neg_log_posterior)`` runs after every optimiser iteration; returning
    False raises ``Cancelled`` and nothing is returned (so a caller's previous map stays as it
    was).  Deterministic for a given training set and seed.  ``ftol``: see MAP_FTOL.
    ``blas_threads``: OpenBLAS threads during the fit (see ``limit_blas_threads``); None leaves
    them alone (for a caller that limits them itself).
    """
    ts = training_set
    if ts.n < MIN_MOTIONS:
        raise MapInputError(f"need at least {MIN_MOTIONS} usable motions to train a map, got {ts.n}")
    mean, scale = feature_scaling(ts.features)
    scaled = (ts.features - mean) / scale
    restore = limit_blas_threads(blas_threads) if blas_threads is not None else None
    try:
        model = _gplvm.GPLVM.fit(scaled, 2, max_iters=int(max_iters), seed=int(seed), callback=callback,
                                 ftol=float(ftol), restarts=int(restarts))
    except _gplvm.DegenerateDataError as exc:
        raise MapInputError(f"cannot train a map: {exc}") from None
    finally:
        if restore is not None:
            restore()
    return MotionMap(model=model, ids=list(ts.ids), labels=list(ts.labels), layouts=list(ts.layouts),
                     stamps=list(ts.stamps), feature_mean=mean, feature_scale=scale, seed=int(seed),
                     max_iters=int(max_iters), excluded=dict(ts.excluded),
                     warnings=list(ts.warnings) + list(model.info.get("warnings", ())),
                     events=[dict(e) for e in ts.events], sources=list(ts.sources))
