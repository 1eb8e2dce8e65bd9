"""Pose features (18-D per keyframe event) and the 144-D motion feature (docs/method.md §4).

Per pose, in this order (names in POSE_FEATURE_NAMES):

==========  ===  ==========================================================================
trunk_inc    3   unit vector from the pelvis (hip centre) to the neck: trunk inclination
trunk_head   3   unit vector the trunk faces: left-right hip axis x trunk axis, normalised
waist        1   waist (lumbar) extension: angle at the spine between pelvis and chest, rad
neck         1   neck extension: angle at the neck between chest and head, rad
toe_l        3   unit vector from the hip centre to the left foot tip
toe_r        3   unit vector from the hip centre to the right foot tip
abd_l/abd_r  2   leg abduction: angle of the thigh out of the pelvis' sagittal plane, rad
knee_l/_r    2   knee extension: angle at the knee between thigh and shank, rad (pi = straight)
==========  ===  ==========================================================================

Units and scaling (docs/method.md §4): angles are in radians, unscaled.  A unit
vector turned by a small angle a moves by about a in Euclidean distance (2 sin(a/2)), so an
angle of a radians and a direction change of a radians weigh the same in ||u_s - u_t||: no
component dominates because of its unit.  Extension angles are pi when the segment is straight.

The car's frame: the way a person faces the door is part of the strategy, so the direction vectors
(trunk inclination and heading, hip-centre-to-toe) are kept relative to the car, never to the
world.  Their components (_x, _y, _z) are along the car's forward direction, the door-plane normal
pointing into the car, and up (``CarFrame``, from the layout's door side).  A door on the right is
the mirror image of a door on the left: a person getting in the same way through it uses the other
leg first, so the features of the left and right limbs (toe_l/toe_r, abd_l/abd_r, knee_l/knee_r)
are swapped too.  Then a motion and its mirror image through the mirrored layout have the same
144-D feature (tests/core/test_features.py), and a strategy lands on the same place of the map
whichever side the door is on.  "_l" is the person's left limb through a left-hand door.

All features are differences of joint positions, so translating a motion changes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..body.skeleton import EVENTS, JOINTS, Motion, positions_at
from ..car.layout import DOOR_SIDES, Layout
from ..car.layout import from_dict as layout_from_dict

POSE_FEATURE_NAMES: tuple[str, ...] = (
    "trunk_inc_x", "trunk_inc_y", "trunk_inc_z",
    "trunk_head_x", "trunk_head_y", "trunk_head_z",
    "waist_ext", "neck_ext",
    "toe_l_x", "toe_l_y", "toe_l_z",
    "toe_r_x", "toe_r_y", "toe_r_z",
    "abd_l", "abd_r", "knee_ext_l", "knee_ext_r",
)
POSE_DIM = len(POSE_FEATURE_NAMES)  # 18
FEATURE_NAMES: tuple[str, ...] = tuple(f"{e}.{n}" for e in EVENTS for n in POSE_FEATURE_NAMES)
MOTION_DIM = len(FEATURE_NAMES)  # 144
ANGLE_FEATURES: tuple[str, ...] = ("waist_ext", "neck_ext", "abd_l", "abd_r", "knee_ext_l", "knee_ext_r")

_EPS = 1e-9


class FeatureError(ValueError):
    """A pose or motion cannot give a feature (degenerate pose, missing event, NaN)."""


@dataclass(frozen=True)
class CarFrame:
    """The car's axes in world coordinates and whether the layout is the mirrored one.

    ``axes`` rows: car forward, door-plane normal into the car, up.  ``mirrored``: the door is on
    the right (the mirror image of the paper's left-hand door), so left and right limbs swap.
    """

    axes: np.ndarray
    mirrored: bool = False


WORLD = CarFrame(np.eye(3), False)
"""World axes, no swap: for a pose on its own (a car frame needs a layout)."""


def car_frame(layout: Layout | Mapping | str | CarFrame | None) -> CarFrame:
    """The car frame of a layout (a Layout, its to_dict() record, or a door side "left"/"right").

    None gives the default layout's frame (door on the left, forward -X), see core/car/layout.py."""
    if isinstance(layout, CarFrame):
        return layout
    if layout is None:
        side = Layout().door_side
    elif isinstance(layout, str):
        side = layout
    elif isinstance(layout, Layout):
        side = layout.door_side
    else:
        side = layout_from_dict(dict(layout)).door_side
    if side not in DOOR_SIDES:
        raise FeatureError(f"door side must be one of {', '.join(DOOR_SIDES)}, got {side!r}")
    forward = -1.0 if side == "left" else 1.0  # core/car/layout.py: Layout.forward
    return CarFrame(np.array([[forward, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), side == "right")


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < _EPS):
        raise FeatureError(f"degenerate pose: {what} has zero length")
    return v / n


def _angle(a: np.ndarray, b: np.ndarray, what: str) -> np.ndarray:
    """Angle between vectors a and b (radians, 0..pi), robust near 0 and pi."""
    a = _unit(a, what)
    b = _unit(b, what)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.sum(a * b, axis=-1))


def pose_features(poses: np.ndarray, joints: Sequence[str] = JOINTS,
                  car: CarFrame | None = None) -> np.ndarray:
    """18-D pose features for one pose (J, 3) or a stack of poses (..., J, 3), in the car frame
    ``car`` (``car_frame(layout)``; None: world axes, no swap)."""
    car = WORLD if car is None else car
    poses = np.asarray(poses, dtype=float)
    if not np.all(np.isfinite(poses)):
        raise FeatureError("pose contains NaN or infinite joint positions")
    idx = {name: i for i, name in enumerate(joints)}

    def j(name: str) -> np.ndarray:
        try:
            return poses[..., idx[name], :]
        except KeyError:
            raise FeatureError(f"pose lacks the joint {name!r}") from None

    hip_l, hip_r = j("hip_l"), j("hip_r")
    hip_centre = 0.5 * (hip_l + hip_r)
    trunk = _unit(j("neck") - hip_centre, "trunk (hip centre to neck)")
    lateral = _unit(hip_l - hip_r, "hip axis")
    heading = _unit(np.cross(lateral, trunk), "trunk heading")
    waist = _angle(j("pelvis") - j("spine"), j("chest") - j("spine"), "lumbar segments")
    neck = _angle(j("chest") - j("neck"), j("head") - j("neck"), "neck segments")
    toe_l = _unit(j("toe_l") - hip_centre, "hip centre to left toe")
    toe_r = _unit(j("toe_r") - hip_centre, "hip centre to right toe")
    thigh_l = _unit(j("knee_l") - hip_l, "left thigh")
    thigh_r = _unit(j("knee_r") - hip_r, "right thigh")
    abd_l = np.arcsin(np.clip(np.sum(thigh_l * lateral, axis=-1), -1.0, 1.0))
    abd_r = np.arcsin(np.clip(np.sum(thigh_r * -lateral, axis=-1), -1.0, 1.0))
    knee_l = _angle(hip_l - j("knee_l"), j("ankle_l") - j("knee_l"), "left leg")
    knee_r = _angle(hip_r - j("knee_r"), j("ankle_r") - j("knee_r"), "right leg")
    if car.mirrored:  # the mirror image's left limb does what the right one does through a left door
        toe_l, toe_r, abd_l, abd_r, knee_l, knee_r = toe_r, toe_l, abd_r, abd_l, knee_r, knee_l
    axes = np.asarray(car.axes, dtype=float)
    trunk, heading, toe_l, toe_r = (v @ axes.T for v in (trunk, heading, toe_l, toe_r))
    scalars = np.stack([waist, neck], axis=-1)
    legs = np.stack([abd_l, abd_r, knee_l, knee_r], axis=-1)
    return np.concatenate([trunk, heading, scalars, toe_l, toe_r, legs], axis=-1)


def motion_feature(motion: Motion, events: Mapping[str, int | float | None],
                   layout: Layout | Mapping | str | CarFrame | None = None) -> np.ndarray:
    """144-D motion feature: the pose features at the 8 events, in EVENTS order, in the car frame of
    ``layout`` (None: the motion's own ``meta["layout"]``, else the default layout).

    Fractional event frames are linearly interpolated between the two frames around them.
    """
    missing = [e for e in EVENTS if events.get(e) is None]
    if missing:
        raise FeatureError(f"motion {motion.name!r}: missing event(s) {', '.join(missing)}")
    if layout is None:
        layout = motion.meta.get("layout") or None
    try:
        car = car_frame(layout)
    except (ValueError, TypeError) as exc:
        raise FeatureError(f"motion {motion.name!r}: its layout gives no car frame: {exc}") from None
    poses = np.stack([_pose_at(motion, float(events[e]), e) for e in EVENTS])
    try:
        return pose_features(poses, motion.joints, car).reshape(-1)
    except FeatureError as exc:
        raise FeatureError(f"motion {motion.name!r}: {exc}") from None


def _pose_at(motion: Motion, frame: float, event: str) -> np.ndarray:
    if not 0.0 <= frame <= motion.frames - 1:
        raise FeatureError(f"motion {motion.name!r}: event {event} at frame {frame:g} is outside "
                           f"the motion's 0..{motion.frames - 1}")
    return positions_at(motion.positions, frame)


def split_motion_feature(u: np.ndarray) -> np.ndarray:
    """(..., 144) -> (..., 8, 18): one row of pose features per event."""
    return np.asarray(u).reshape(*np.shape(u)[:-1], len(EVENTS), POSE_DIM)
