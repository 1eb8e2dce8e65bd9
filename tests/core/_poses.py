"""A hand-made standing pose shared by the core tests: upright, facing +X, legs together."""

from __future__ import annotations

import numpy as np

from ingress_addon.core.body.skeleton import JOINTS

STANDING = {
    "pelvis": (0, 0, 1.00), "spine": (0, 0, 1.10), "chest": (0, 0, 1.30), "neck": (0, 0, 1.50),
    "head": (0, 0, 1.60), "head_top": (0, 0, 1.75),
    "hip_l": (0, 0.1, 0.95), "knee_l": (0, 0.1, 0.52), "ankle_l": (0, 0.1, 0.08), "toe_l": (0.15, 0.1, 0.0),
    "hip_r": (0, -0.1, 0.95), "knee_r": (0, -0.1, 0.52), "ankle_r": (0, -0.1, 0.08),
    "toe_r": (0.15, -0.1, 0.0),
    "shoulder_l": (0, 0.2, 1.45), "elbow_l": (0, 0.2, 1.15), "wrist_l": (0, 0.2, 0.9),
    "shoulder_r": (0, -0.2, 1.45), "elbow_r": (0, -0.2, 1.15), "wrist_r": (0, -0.2, 0.9),
}


def standing() -> np.ndarray:
    """(joints, 3) positions of STANDING in skeleton.JOINTS order."""
    return np.array([STANDING[j] for j in JOINTS], dtype=float)
