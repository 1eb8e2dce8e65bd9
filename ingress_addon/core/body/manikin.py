"""The synthesis target: a person's skeleton as rest joint positions (link lengths and rigid parts).

A `Manikin` is what a synthesised motion is fitted to: its link lengths (every LINK of
skeleton.py), the shape of its two rigid parts (the pelvis: hip joints and lumbar joint around the
mid-hip; the chest: neck base and shoulder joints around the thoracic joint) and the heights that
the contact constraints need (ankle and ball of the foot above the sole, hip joints above a seat).
Everything else is free, so a manikin can be made

* from a stature (and sex / percentile) with the proportions of core.body.anthropometry, the one source
  of body proportions in the add-on (`Manikin.from_stature`);
* from rest joint positions: a user's armature, or a captured subject (`Manikin.from_rest`); its
  stature is then estimated from the leg length with the same ratios.

Rest pose of `from_stature`: standing at the origin, facing -Y (the person's left is +X), arms
hanging 10 degrees out from the sides, feet flat with the sole at z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from .. import limits
from .anthropometry import RATIOS
from .skeleton import JOINTS, LINKS

SEXES = ("female", "male")
STATURE_MEAN_SD = {"female": (1.62, 0.061), "male": (1.75, 0.067)}
"""Adult stature mean and SD (m): the round design values of anthropometry.py (5th woman 1.52, 50th
1.62; 5th man 1.64, 50th 1.75, 95th 1.86) give these under a normal model."""
ARM_ABDUCTION_DEG = 10.0
MIN_STATURE, MAX_STATURE = limits.STATURE.lo, limits.STATURE.hi
"""The stature a manikin may be made with (core.limits.STATURE: an adult, in metres)."""

_IDX = {j: i for i, j in enumerate(JOINTS)}


class ManikinError(ValueError):
    """A target that cannot carry a motion (missing joints, zero-length links, absurd size)."""


def stature_for(sex: str = "male", percentile: float = 50.0) -> float:
    """Stature (m) of a sex and percentile (1..99) under the normal model of STATURE_MEAN_SD."""
    if sex not in STATURE_MEAN_SD:
        raise ManikinError(f"sex must be one of {', '.join(SEXES)}, got {sex!r}")
    if not 1.0 <= float(percentile) <= 99.0:
        raise ManikinError(f"percentile must be between 1 and 99, got {percentile}")
    mean, sd = STATURE_MEAN_SD[sex]
    return round(mean + sd * NormalDist().inv_cdf(float(percentile) / 100.0), 4)


def rest_pose(stature: float) -> np.ndarray:
    """(joints, 3) standing rest pose of a person of this stature (anthropometry ratios)."""
    h, r = float(stature), RATIOS
    half = 0.5 * r["hip_spacing"] * h
    arm = math.radians(ARM_ABDUCTION_DEG)
    p: dict[str, np.ndarray] = {}
    p["pelvis"] = np.array([0.0, 0.0, r["hip_height"] * h])
    p["spine"] = p["pelvis"] + [0.0, r["lumbar_back"] * h, r["lumbar"] * h]
    p["chest"] = p["spine"] + [0.0, 0.0, r["thoracic"] * h]
    p["neck"] = p["chest"] + [0.0, 0.0, r["cervical"] * h]
    p["head"] = p["neck"] + [0.0, 0.0, r["head_joint"] * h]
    p["head_top"] = p["head"] + [0.0, 0.0, r["head_top"] * h]
    for s, sign in (("l", 1.0), ("r", -1.0)):
        x = sign * half
        p[f"hip_{s}"] = np.array([x, 0.0, r["hip_height"] * h])
        p[f"knee_{s}"] = np.array([x, 0.0, r["knee_height"] * h])
        p[f"ankle_{s}"] = np.array([x, 0.0, r["ankle_height"] * h])
        p[f"toe_{s}"] = np.array([x, -r["toe_forward"] * h, r["toe_height"] * h])
        down = np.array([sign * math.sin(arm), 0.0, -math.cos(arm)])
        p[f"shoulder_{s}"] = p["neck"] + [sign * r["shoulder_half"] * h, 0.0, -r["shoulder_drop"] * h]
        p[f"elbow_{s}"] = p[f"shoulder_{s}"] + r["upper_arm"] * h * down
        p[f"wrist_{s}"] = p[f"elbow_{s}"] + r["forearm"] * h * down
    return np.array([p[j] for j in JOINTS])


def stature_from_legs(thigh: float, shank: float) -> float:
    """Stature estimated from thigh + shank length (hip to ankle = (0.530 - 0.039) H)."""
    return (thigh + shank) / (RATIOS["hip_height"] - RATIOS["ankle_height"])


def link_lengths_of(positions: np.ndarray) -> np.ndarray:
    """(links,) lengths of skeleton.LINKS in a (joints, 3) pose, or medians over (F, joints, 3)."""
    p = np.asarray(positions, float)
    a = [_IDX[x] for x, _ in LINKS]
    b = [_IDX[y] for _, y in LINKS]
    ln = np.linalg.norm(p[..., b, :] - p[..., a, :], axis=-1)
    return ln if ln.ndim == 1 else np.median(ln, axis=0)


@dataclass(frozen=True, eq=False)
class Manikin:
    """A synthesis target: rest joint positions (metres, canonical JOINTS order) and its stature."""

    rest: np.ndarray
    stature: float
    sex: str = ""
    percentile: float | None = None
    name: str = "manikin"

    def __post_init__(self) -> None:
        rest = np.asarray(self.rest, dtype=float)
        if rest.shape != (len(JOINTS), 3):
            raise ManikinError(f"{self.name}: rest pose must be ({len(JOINTS)}, 3), got {rest.shape}")
        if not np.all(np.isfinite(rest)):
            raise ManikinError(f"{self.name}: rest pose has NaN or infinite positions")
        lengths = link_lengths_of(rest)
        short = [f"{a}-{b}" for (a, b), ln in zip(LINKS, lengths) if ln < 1e-4]
        if short:
            raise ManikinError(f"{self.name}: zero-length link(s) {', '.join(short)}")
        if not limits.SKELETON_HEIGHT.contains(self.stature):
            raise ManikinError(f"{self.name}: stature {self.stature:g} m is not a person's (expected "
                               f"{limits.SKELETON_HEIGHT.describe()}; lengths are in metres)")
        object.__setattr__(self, "rest", rest)
        object.__setattr__(self, "_lengths", lengths)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_stature(cls, stature: float | None = None, sex: str = "male",
                     percentile: float | None = 50.0, name: str = "") -> Manikin:
        """A manikin with anthropometry.py's proportions; stature None: from sex and percentile."""
        if stature is None:
            stature = stature_for(sex, 50.0 if percentile is None else percentile)
        stature = float(stature)
        if not limits.STATURE.contains(stature):
            raise ManikinError(f"stature {stature:g} m: expected {limits.STATURE.what} of "
                               f"{limits.STATURE.describe()} (an adult, in metres)")
        label = name or f"manikin {stature:.2f} m"
        return cls(rest_pose(stature), stature, sex, percentile, label)

    @classmethod
    def from_rest(cls, rest: np.ndarray, name: str = "target", stature: float | None = None) -> Manikin:
        """A manikin from rest joint positions (a rig or a captured subject); stature from the legs
        when not given."""
        rest = np.asarray(rest, dtype=float)
        if rest.shape != (len(JOINTS), 3):
            raise ManikinError(f"{name}: rest pose must be ({len(JOINTS)}, 3), got {rest.shape}")
        if stature is None:
            ln = dict(zip([b for _, b in LINKS], link_lengths_of(rest)))
            stature = stature_from_legs(0.5 * (ln["knee_l"] + ln["knee_r"]),
                                        0.5 * (ln["ankle_l"] + ln["ankle_r"]))
        return cls(rest, float(stature), name=name)

    # ------------------------------------------------------------------ measures
    @property
    def link_lengths(self) -> np.ndarray:
        """(links,) target length of every skeleton.LINKS entry."""
        return self._lengths  # type: ignore[attr-defined]

    def length(self, child: str) -> float:
        """Length of the link ending at joint ``child``."""
        return float(self._lengths[[b for _, b in LINKS].index(child)])  # type: ignore[attr-defined]

    @property
    def ankle_height(self) -> float:
        return RATIOS["ankle_height"] * self.stature

    @property
    def toe_height(self) -> float:
        return RATIOS["toe_height"] * self.stature

    @property
    def seated_hip_height(self) -> float:
        return RATIOS["seated_hip"] * self.stature

    @property
    def standing_hip_height(self) -> float:
        """Mid-hip height standing: ankle height + shank + thigh."""
        return self.ankle_height + 0.5 * (self.length("knee_l") + self.length("knee_r")
                                          + self.length("ankle_l") + self.length("ankle_r"))

    def key(self) -> tuple:
        """Hashable identity for caches."""
        return (round(self.stature, 9), self.rest.round(9).tobytes())
