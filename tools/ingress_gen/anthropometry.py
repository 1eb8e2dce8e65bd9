"""Synthetic subjects of the sample generator: a stature (proportions from core.body.anthropometry) and a
personal movement style."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from ingress_addon.core.body.anthropometry import RATIOS, segment_lengths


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
    facing: float = 180.0
    """Habitual start heading beside the door, the same whatever the strategy (deg; 90 = facing the
    car, 180 = facing car forward)."""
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
    foot_forward: float = 0.60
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
        return {k: round(v, 5) for k, v in segment_lengths(self.stature).items()}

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
                facing=172.0,
                trunk_lean=34.0,
                trunk_lean_b=42.0,
                neck_flex=14.0,
                neck_share=0.75,
                knee_lift=0.04,
                head_margin=0.045,
                foot_forward=0.57,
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
                facing=188.0,
                trunk_lean=38.0,
                trunk_lean_b=46.0,
                neck_flex=10.0,
                neck_share=0.65,
                knee_lift=0.06,
                head_margin=0.030,
                foot_forward=0.61,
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
                facing=181.0,
                trunk_lean=36.0,
                trunk_lean_b=44.0,
                neck_flex=8.0,
                neck_share=0.6,
                knee_lift=0.035,
                head_margin=0.025,
                foot_forward=0.59,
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
                facing=185.0,
                trunk_lean=42.0,
                trunk_lean_b=48.0,
                neck_flex=12.0,
                neck_share=0.7,
                knee_lift=0.07,
                head_margin=0.040,
                foot_forward=0.63,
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
                facing=175.0,
                trunk_lean=46.0,
                trunk_lean_b=52.0,
                neck_flex=15.0,
                neck_share=0.6,
                knee_lift=0.05,
                head_margin=0.035,
                foot_forward=0.61,
                lead_foot_b="l",
                stance_distance=0.04,
            ),
        ),
    )
}
"""The sample-data subjects, from a 5th-percentile woman to a 95th-percentile man."""
