"""Body proportions from stature: one source for the sample generator, the manikin and body volumes.

Segment lengths are stature ratios of the classic Drillis & Contini (1966) figure as reproduced in
Winter, *Biomechanics and Motor Control of Human Movement* (4th ed., 2009, fig. 4.1):
hip joint (greater trochanter) 0.530 H, knee 0.285 H, ankle 0.039 H, shoulder 0.818 H, chin
0.870 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, foot length 0.152 H, foot breadth
0.055 H, shoulder width 0.259 H, hip width 0.191 H.  Joint-centre values not in the figure
(lumbar and thoracic joints, hip-joint spacing, head joint) are placed between those landmarks
and stated below; they are choices of this add-on, not measurements.

Statures (m) are round values for the usual design percentiles of adult populations
(e.g. ANSUR II / NHANES-style tables: 5th-percentile woman ~1.52, 50th woman ~1.62, 5th man ~1.64,
50th man ~1.75, 95th man ~1.86).  The people are invented; only their proportions follow the
published ratios.
"""

from __future__ import annotations

RATIOS: dict[str, float] = {
    "hip_height": 0.530,  # hip joint centre above the sole, standing (Drillis & Contini)
    "knee_height": 0.285,
    "ankle_height": 0.039,  # ankle joint above the sole
    "toe_height": 0.015,  # ball-of-foot (toe joint) above the sole: generator choice
    "toe_forward": 0.080,  # ankle to ball of foot, horizontally: 0.152 H foot minus heel/toe parts
    "toe_tip": 0.042,  # ball of foot to toe tip
    "hip_spacing": 0.100,  # between hip joint centres (about 0.52 x the 0.191 H hip width)
    "lumbar": 0.075,  # pelvis (mid-hip) -> lumbar joint (L3/L4 level, 0.605 H)
    "lumbar_back": 0.020,  # lumbar joint behind the hip joints
    "thoracic": 0.100,  # lumbar -> thoracic joint (T9/T10, 0.705 H)
    "cervical": 0.120,  # thoracic -> neck base (C7/T1, 0.825 H; shoulders at 0.818 H)
    "head_joint": 0.090,  # neck base -> head joint (atlanto-occipital, 0.915 H)
    "head_top": 0.085,  # head joint -> vertex (1.0 H)
    "shoulder_half": 0.115,  # half the distance between shoulder joint centres (0.259 H biacromial)
    "shoulder_drop": 0.015,  # shoulder joints below the neck base (0.810 H)
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    # simple-volume body (radii), generator choices sized from the same stature
    "r_head": 0.055,  # head sphere: half the head length (~0.107 H)
    "r_neck": 0.030,
    "r_trunk": 0.062,  # trunk capsules (chest depth ~0.124 H)
    "r_pelvis": 0.045,  # capsule between the hip joints (buttocks), < seated hip height 0.052 H
    "r_thigh": 0.034,
    "r_shank": 0.024,
    "r_foot": 0.015,  # heel-to-ball capsule = the ball's height: a flat foot's capsule rests on the sole
    "heel_back": 0.030,  # back of the heel behind the ankle: 0.152 H foot = 0.030 + 0.080 + 0.042
    "r_upper_arm": 0.022,
    "r_forearm": 0.018,
    "r_shoulders": 0.025,
    "seated_hip": 0.052,  # hip joint above the seat surface when seated (ischial soft tissue)
}


def segment_lengths(stature: float) -> dict[str, float]:
    """Segment lengths (m) of a person of this stature, keyed as in the sample sidecars."""
    h = stature
    r = RATIOS
    return {
        "thigh": (r["hip_height"] - r["knee_height"]) * h,
        "shank": (r["knee_height"] - r["ankle_height"]) * h,
        "ankle_height": r["ankle_height"] * h,
        "toe_height": r["toe_height"] * h,
        "foot_ankle_to_ball": (
            (r["toe_forward"]) ** 2 + (r["ankle_height"] - r["toe_height"]) ** 2
        ) ** 0.5 * h,
        "hip_spacing": r["hip_spacing"] * h,
        "hip_height": r["hip_height"] * h,
        "pelvis_to_lumbar": (r["lumbar"] ** 2 + r["lumbar_back"] ** 2) ** 0.5 * h,
        "lumbar_to_thoracic": r["thoracic"] * h,
        "thoracic_to_neck": r["cervical"] * h,
        "neck_to_head": r["head_joint"] * h,
        "head_to_top": r["head_top"] * h,
        "shoulder_spacing": 2 * r["shoulder_half"] * h,
        "upper_arm": r["upper_arm"] * h,
        "forearm": r["forearm"] * h,
        "head_radius": r["r_head"] * h,
        "seated_hip_height": r["seated_hip"] * h,
    }
