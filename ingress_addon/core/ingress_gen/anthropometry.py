"""Synthetic subjects: segment lengths scaled from stature, and a personal movement style.

Segment lengths are stature ratios of the classic Drillis & Contini (1966) figure as reproduced in
Winter, *Biomechanics and Motor Control of Human Movement* (4th ed., 2009, fig. 4.1):
hip joint (greater trochanter) 0.530 H, knee 0.285 H, ankle 0.039 H, shoulder 0.818 H, chin
0.870 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, foot length 0.152 H, foot breadth
0.055 H, shoulder width 0.259 H, hip width 0.191 H.  Joint-centre values not in the figure
(lumbar and thoracic joints, hip-joint spacing, head joint) are placed between those landmarks
and stated below; they are choices of this generator, not measurements.

Statures (m) are round values for the usual design percentiles of adult populations
(e.g. ANSUR II / NHANES-style tables: 5th-percentile woman ~1.52, 50th woman ~1.62, 5th man ~1.64,
50th man ~1.75, 95th man ~1.86).  The people are invented; only their proportions follow the
published ratios.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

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
    "r_foot": 0.018,
    "r_upper_arm": 0.022,
    "r_forearm": 0.018,
    "r_shoulders": 0.025,
    "seated_hip": 0.052,  # hip joint above the seat surface when seated (ischial soft tissue)
}


@dataclass(frozen=True)
class Style:
    """How a subject moves (fixed per subject; trials add noise around it)."""

    tempo: float = 1.0
    """Duration factor (>1 slower)."""
    stance_width: float = 0.20
    """Distance between the ankles when standing (m)."""
    stance_distance: float = 0.0
    """Extra distance of the starting stance from the door plane (m; the base is set by reach)."""
    toe_out: float = 8.0
    """Foot toe-out angle (deg)."""
    facing_a: float = 115.0
    """Start heading for head-first (deg; 90 = facing the car, 180 = facing car forward)."""
    facing_b: float = 182.0
    """Start heading for hips-first (deg)."""
    trunk_lean: float = 40.0
    """Trunk flexion (pelvis + lumbar + thoracic) while entering head first (deg)."""
    trunk_lean_b: float = 45.0
    """Trunk flexion while sitting down backward (hips first) (deg)."""
    neck_flex: float = 12.0
    """Habitual neck flexion when entering (deg)."""
    neck_share: float = 0.7
    """Share of extra ducking the subject takes with the neck (rest with the trunk)."""
    knee_lift: float = 0.05
    """Extra foot clearance over the sill (m)."""
    head_margin: float = 0.035
    """Clearance the subject keeps between the head and the roof rail (m)."""
    foot_forward: float = 0.54
    """Seated ankle distance in front of the hip joint, per leg length."""
    lead_foot_b: str = "r"
    """Foot that leaves first when swinging the legs in (hips first)."""


@dataclass(frozen=True)
class Subject:
    id: str
    stature: float
    sex: str
    percentile: int
    style: Style = field(default_factory=Style)

    def length(self, key: str) -> float:
        return RATIOS[key] * self.stature

    @property
    def thigh(self) -> float:
        return (RATIOS["hip_height"] - RATIOS["knee_height"]) * self.stature

    @property
    def shank(self) -> float:
        return (RATIOS["knee_height"] - RATIOS["ankle_height"]) * self.stature

    @property
    def leg(self) -> float:
        return self.thigh + self.shank

    def segments(self) -> dict[str, float]:
        """Segment lengths (m) as written in the sidecar."""
        h = self.stature
        r = RATIOS
        return {
            "thigh": round(self.thigh, 5),
            "shank": round(self.shank, 5),
            "ankle_height": round(r["ankle_height"] * h, 5),
            "toe_height": round(r["toe_height"] * h, 5),
            "foot_ankle_to_ball": round(
                ((r["toe_forward"]) ** 2 + (r["ankle_height"] - r["toe_height"]) ** 2) ** 0.5 * h, 5
            ),
            "hip_spacing": round(r["hip_spacing"] * h, 5),
            "hip_height": round(r["hip_height"] * h, 5),
            "pelvis_to_lumbar": round((r["lumbar"] ** 2 + r["lumbar_back"] ** 2) ** 0.5 * h, 5),
            "lumbar_to_thoracic": round(r["thoracic"] * h, 5),
            "thoracic_to_neck": round(r["cervical"] * h, 5),
            "neck_to_head": round(r["head_joint"] * h, 5),
            "head_to_top": round(r["head_top"] * h, 5),
            "shoulder_spacing": round(2 * r["shoulder_half"] * h, 5),
            "upper_arm": round(r["upper_arm"] * h, 5),
            "forearm": round(r["forearm"] * h, 5),
            "head_radius": round(r["r_head"] * h, 5),
            "seated_hip_height": round(r["seated_hip"] * h, 5),
        }

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "stature": self.stature,
            "sex": self.sex,
            "percentile": self.percentile,
            **self.segments(),
            "style": asdict(self.style),
        }


SUBJECTS: dict[str, Subject] = {
    s.id: s
    for s in (
        Subject(
            "F05",
            1.52,
            "female",
            5,
            Style(
                tempo=1.15,
                stance_width=0.17,
                toe_out=10.0,
                facing_a=136.0,
                facing_b=240.0,
                trunk_lean=34.0,
                trunk_lean_b=42.0,
                neck_flex=14.0,
                neck_share=0.75,
                knee_lift=0.04,
                head_margin=0.045,
                foot_forward=0.50,
                lead_foot_b="r",
            ),
        ),
        Subject(
            "F50",
            1.62,
            "female",
            50,
            Style(
                tempo=1.0,
                stance_width=0.19,
                toe_out=7.0,
                facing_a=144.0,
                facing_b=248.0,
                trunk_lean=38.0,
                trunk_lean_b=46.0,
                neck_flex=10.0,
                neck_share=0.65,
                knee_lift=0.06,
                head_margin=0.030,
                foot_forward=0.55,
                lead_foot_b="l",
            ),
        ),
        Subject(
            "M05",
            1.64,
            "male",
            5,
            Style(
                tempo=0.88,
                stance_width=0.22,
                toe_out=12.0,
                facing_a=128.0,
                facing_b=236.0,
                trunk_lean=36.0,
                trunk_lean_b=44.0,
                neck_flex=8.0,
                neck_share=0.6,
                knee_lift=0.035,
                head_margin=0.025,
                foot_forward=0.52,
                lead_foot_b="r",
                stance_distance=0.03,
            ),
        ),
        Subject(
            "M50",
            1.75,
            "male",
            50,
            Style(
                tempo=0.95,
                stance_width=0.21,
                toe_out=9.0,
                facing_a=136.0,
                facing_b=244.0,
                trunk_lean=42.0,
                trunk_lean_b=48.0,
                neck_flex=12.0,
                neck_share=0.7,
                knee_lift=0.07,
                head_margin=0.040,
                foot_forward=0.56,
                lead_foot_b="r",
                stance_distance=0.02,
            ),
        ),
        Subject(
            "M95",
            1.86,
            "male",
            95,
            Style(
                tempo=1.08,
                stance_width=0.24,
                toe_out=11.0,
                facing_a=144.0,
                facing_b=242.0,
                trunk_lean=46.0,
                trunk_lean_b=52.0,
                neck_flex=15.0,
                neck_share=0.6,
                knee_lift=0.05,
                head_margin=0.035,
                foot_forward=0.55,
                lead_foot_b="l",
                stance_distance=0.04,
            ),
        ),
    )
}
"""The sample-data subjects, from a 5th-percentile woman to a 95th-percentile man."""
