"""The skeleton the method works on: canonical joints, their tree, and the 8 keyframe events.

Every motion, whatever its source naming, is reduced to a `Motion`: world positions of these
canonical joints (metres, Z up, frame of layout.py) per frame, with its frame rate.  Importers
map file joint names onto these (see naming.py); the generator writes them out under CMU-style
names (CMU_NAMES) so the sample data looks like a common capture.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

JOINTS: tuple[str, ...] = (
    "pelvis", "spine", "chest", "neck", "head", "head_top",
    "hip_l", "knee_l", "ankle_l", "toe_l",
    "hip_r", "knee_r", "ankle_r", "toe_r",
    "shoulder_l", "elbow_l", "wrist_l",
    "shoulder_r", "elbow_r", "wrist_r",
)
"""Canonical joints.  toe_* is the foot tip (ball/toe end), head_top the crown of the head."""

PARENT: dict[str, str | None] = {
    "pelvis": None, "spine": "pelvis", "chest": "spine", "neck": "chest", "head": "neck",
    "head_top": "head",
    "hip_l": "pelvis", "knee_l": "hip_l", "ankle_l": "knee_l", "toe_l": "ankle_l",
    "hip_r": "pelvis", "knee_r": "hip_r", "ankle_r": "knee_r", "toe_r": "ankle_r",
    "shoulder_l": "chest", "elbow_l": "shoulder_l", "wrist_l": "elbow_l",
    "shoulder_r": "chest", "elbow_r": "shoulder_r", "wrist_r": "elbow_r",
}

REQUIRED_JOINTS: tuple[str, ...] = (
    "pelvis", "spine", "chest", "neck", "head",
    "hip_l", "knee_l", "ankle_l", "toe_l", "hip_r", "knee_r", "ankle_r", "toe_r",
)
"""Joints the events and pose features need; arms and head_top are optional."""

LINKS: tuple[tuple[str, str], ...] = tuple((PARENT[j], j) for j in JOINTS if PARENT[j] is not None)

CMU_NAMES: dict[str, str] = {
    "pelvis": "Hips", "spine": "LowerBack", "chest": "Spine1", "neck": "Neck", "head": "Head",
    "hip_l": "LeftUpLeg", "knee_l": "LeftLeg", "ankle_l": "LeftFoot", "toe_l": "LeftToeBase",
    "hip_r": "RightUpLeg", "knee_r": "RightLeg", "ankle_r": "RightFoot", "toe_r": "RightToeBase",
    "shoulder_l": "LeftArm", "elbow_l": "LeftForeArm", "wrist_l": "LeftHand",
    "shoulder_r": "RightArm", "elbow_r": "RightForeArm", "wrist_r": "RightHand",
}
"""CMU-style BVH joint for each canonical joint (head_top is the Head's End Site)."""

EVENTS: tuple[str, ...] = (
    "foot1_off", "ankle1_cross", "foot1_land", "hip1_cross",
    "hip2_cross", "foot2_off", "ankle2_cross", "foot2_land",
)
"""The 8 keyframe events of docs/method.md §3, in the paper's numbering (1..8).

foot1 is the foot that leaves the ground first, hip1 the hip joint that crosses the door plane
first.  The identity of an event is fixed; its time may come in another order in some motions.
"""

EVENT_LABELS: dict[str, str] = {
    "foot1_off": "1 first foot off ground",
    "ankle1_cross": "2 first ankle crosses door",
    "foot1_land": "3 first foot lands on floor",
    "hip1_cross": "4 first hip crosses door",
    "hip2_cross": "5 second hip crosses door",
    "foot2_off": "6 second foot off ground",
    "ankle2_cross": "7 second ankle crosses door",
    "foot2_land": "8 second foot lands on floor",
}


def positions_at(positions: np.ndarray, frames: np.ndarray | float) -> np.ndarray:
    """Joint positions (F, J, 3) at fractional frame numbers, linear between captured frames.

    The one resampler of the add-on (review clips, prediction's normalised time, poses at events):
    frames outside 0..F-1 are held at the first or last frame.  A scalar frame gives one (J, 3) pose.
    """
    p = np.asarray(positions, dtype=float)
    t = np.clip(np.asarray(frames, dtype=float), 0.0, p.shape[0] - 1)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, p.shape[0] - 1)
    w = (t - lo)[..., None, None]
    return (1.0 - w) * p[lo] + w * p[hi]


@dataclass
class Motion:
    """Joint trajectories of one captured or generated motion."""

    positions: np.ndarray
    """(frames, len(joints), 3) world positions in metres, Z up."""
    fps: float
    joints: tuple[str, ...] = JOINTS
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=float)
        if self.positions.ndim != 3 or self.positions.shape[1:] != (len(self.joints), 3):
            raise ValueError(f"motion {self.name!r}: positions must be (frames, {len(self.joints)}, 3), "
                             f"got {self.positions.shape}")

    @property
    def frames(self) -> int:
        return self.positions.shape[0]

    def joint(self, name: str) -> np.ndarray:
        """(frames, 3) trajectory of one canonical joint."""
        return self.positions[:, self.joints.index(name)]

    def link_lengths(self) -> np.ndarray:
        """(frames, links) lengths of the links present in this motion."""
        idx = {j: i for i, j in enumerate(self.joints)}
        pairs = [(idx[a], idx[b]) for a, b in LINKS if a in idx and b in idx]
        a, b = np.array(pairs).T
        return np.linalg.norm(self.positions[:, b] - self.positions[:, a], axis=-1)
