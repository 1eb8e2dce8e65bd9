"""Skeleton mapping: from a file's joint names to the canonical joints of skeleton.py.

Built in for the common naming schemes, without a table per scheme: a name is split into a side
(left / right / none) and a lower-case base word, then each canonical joint has a list of base
words in order of preference.  This covers

- CMU-style and the sample data (Hips, LHipJoint, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase,
  LowerBack, Spine, Spine1, Neck, Neck1, Head, LeftShoulder, LeftArm, LeftForeArm, LeftHand),
- Mixamo (mixamorig:Hips, mixamorig:LeftUpLeg, ..., Spine2, HeadTop_End),
- generic Left/Right prefixes and suffixes, L_/R_, _l/_r, .L/.R, "Bip01 L Thigh", Kinect-style
  HipLeft/KneeLeft, Unreal-style thigh_l/calf_l/ball_l, Blender-style thigh.L/shin.L.

When the hierarchy and rest pose are known (`map_clip`), a candidate must be a descendant of the
joint already chosen for the canonical parent and must not sit at the same place (CMU's
LowerBack and Neck have zero offsets: the spine becomes Spine, the neck Neck1), and the chest
is the last spine joint below the neck.

End Sites count as points named "<joint> (end)" (bvh.END_SITE_SUFFIX): head_top falls back to
the Head's End Site.  Users fix unknown names with `overrides` {canonical: file name}.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..body.skeleton import JOINTS, PARENT, REQUIRED_JOINTS
from .bvh import END_SITE_SUFFIX, BvhClip

OPTIONAL_JOINTS: tuple[str, ...] = tuple(j for j in JOINTS if j not in REQUIRED_JOINTS)


class MappingError(ValueError):
    """The mapping cannot be built (bad override, a file joint used twice, ...)."""


class MissingJointsError(MappingError):
    """Required canonical joints have no file joint; `missing` lists them."""

    def __init__(self, source: str, missing: Sequence[str], names: Sequence[str]) -> None:
        self.source = source
        self.missing = tuple(missing)
        self.names = tuple(names)
        shown = ", ".join(n for n in names if not n.endswith(END_SITE_SUFFIX))
        if len(shown) > 200:
            shown = shown[:200] + ", ..."
        super().__init__(
            f"{source}: no joint found for {', '.join(self.missing)} "
            f"(the file has: {shown}); map them by hand (joint overrides)"
        )


# Name analysis -----------------------------------------------------------------------------------

_PREFIXES = re.compile(r"^(bip0?1|biped|def|org|mch|bone|jnt|j|b|c|cc_base|rig|skel|sk)[ _\-.]+", re.I)
_SIDE_WORDS = {"left": "l", "right": "r", "l": "l", "r": "r", "lft": "l", "rgt": "r", "rt": "r", "lt": "l"}


def split_name(name: str) -> tuple[str | None, str, bool]:
    """(side, base, is_end_site) of a file joint name: "mixamorig:LeftUpLeg" -> ("l", "upleg", False)."""
    end = name.endswith(END_SITE_SUFFIX)
    if end:
        name = name[: -len(END_SITE_SUFFIX)]
    n = re.split(r"[:|]", name)[-1].strip()
    for _ in range(2):
        n = _PREFIXES.sub("", n)
    side = None
    m = re.match(r"^(left|right)(?=[A-Z0-9_ .\-]|$)", n, re.I) or re.match(r"^(left|right)", n, re.I)
    if m:
        side, n = _SIDE_WORDS[m.group(1).lower()], n[m.end():]
    else:
        m = re.search(r"(?<=[a-z0-9_ .\-])(left|right)$", n, re.I) if len(n) > 5 else None
        if m:
            side, n = _SIDE_WORDS[m.group(1).lower()], n[: m.start()]
        else:
            m = re.match(r"^([lr]|lft|rgt)[ _.\-]", n, re.I)
            if m:
                side, n = _SIDE_WORDS[m.group(1).lower()], n[m.end():]
            else:
                m = re.search(r"[ _.\-]([lr]|lft|rgt|left|right)$", n, re.I)
                if m:
                    side, n = _SIDE_WORDS[m.group(1).lower()], n[: m.start()]
                else:
                    m = re.match(r"^([LlRr])(?=[A-Z])", n) if not n.isupper() else None
                    if m:
                        side, n = _SIDE_WORDS[m.group(1).lower()], n[1:]
    base = re.sub(r"[^a-z0-9]", "", n.lower())
    base = re.sub(r"0+(\d)", r"\1", base)  # spine_01 -> spine1, spine.001 -> spine1
    return side, base, end


# Base words per canonical joint, best first.  Sided joints use the side of the name.
_SIDED: dict[str, tuple[str, ...]] = {
    "hip": ("upleg", "upperleg", "thigh", "hip", "femur", "legupper", "uleg", "hipjoint"),
    "knee": ("leg", "knee", "shin", "calf", "lowerleg", "loleg", "crus", "leglower", "lleg", "shank"),
    "ankle": ("ankle", "foot", "heel"),
    "toe": ("toebase", "toe", "toes", "ball", "toe0", "toe1", "forefoot", "foot", "toeend", "toetip",
            "toesend", "footend"),
    "shoulder": ("arm", "upperarm", "uparm", "humerus", "armupper", "shoulder"),
    "elbow": ("forearm", "elbow", "lowerarm", "loarm", "armlower", "farm"),
    "wrist": ("hand", "wrist"),
}
_UNSIDED: dict[str, tuple[str, ...]] = {
    "pelvis": ("hips", "pelvis", "hip", "spinebase", "hipcenter", "hipscenter", "root", "cog", "waist"),
    "spine": ("spine", "lowerback", "spine1", "spine0", "abdomen", "spinemid", "spinelower", "torso",
              "back", "lumbar", "waist", "spine2"),
    "chest": ("chest", "upperchest", "spine5", "spine4", "spine3", "spine2", "spine1", "thorax",
              "spineshoulder", "spineupper", "upperback"),
    "neck": ("neck", "neck1", "neck2", "necklower"),
    "head": ("head",),
    "head_top": ("headtop", "headtopend", "headend", "headsite", "headtip", "crown", "headnub"),
}
_SPINE_LIKE = re.compile(r"^(spine\d*|chest|upperchest|lowerback|back|abdomen|torso|thorax|spinemid|"
                         r"spineshoulder|spinelower|spineupper|upperback|lumbar)$")
_NECK_LIKE = re.compile(r"^neck\d*(lower|upper)?$")


def _candidates(canonical: str) -> tuple[str | None, tuple[str, ...]]:
    if canonical in _UNSIDED:
        return None, _UNSIDED[canonical]
    part, side = canonical.rsplit("_", 1)
    return side, _SIDED[part]


# The mapping -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Mapping:
    """Canonical joint -> file point name (an End Site is "<joint> (end)")."""

    joints: dict[str, str]
    scheme: str = "generic"
    """"cmu" (also the sample data), "mixamo", "generic", or any of them + "+overrides"."""
    source: str = ""
    overridden: tuple[str, ...] = ()
    missing_optional: tuple[str, ...] = field(default=())

    def __getitem__(self, canonical: str) -> str:
        return self.joints[canonical]

    def __contains__(self, canonical: object) -> bool:
        return canonical in self.joints

    @property
    def canonical(self) -> tuple[str, ...]:
        """Mapped canonical joints in skeleton.JOINTS order."""
        return tuple(j for j in JOINTS if j in self.joints)

    def to_dict(self) -> dict:
        return {"joints": dict(self.joints), "scheme": self.scheme, "source": self.source,
                "overridden": list(self.overridden), "missing_optional": list(self.missing_optional)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict) -> Mapping:
        return cls(joints=dict(data["joints"]), scheme=data.get("scheme", "generic"),
                   source=data.get("source", ""), overridden=tuple(data.get("overridden", ())),
                   missing_optional=tuple(data.get("missing_optional", ())))


def detect_scheme(names: Iterable[str]) -> str:
    names = list(names)
    if any(n.lower().startswith("mixamorig") for n in names):
        return "mixamo"
    if {"Hips", "LeftUpLeg", "LeftToeBase"} <= set(names) and ("LHipJoint" in names or "LowerBack" in names):
        return "cmu"
    return "generic"


def parse_overrides(text: str | dict | None) -> dict[str, str]:
    """Overrides from a dict, a JSON object or "canonical=name, canonical=name" text."""
    if not text:
        return {}
    if isinstance(text, dict):
        return {str(k).strip(): ("" if v is None else str(v)) for k, v in text.items()}
    text = text.strip()
    if text.startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MappingError(f"joint overrides: not valid JSON ({exc.msg})") from None
        return parse_overrides(data)
    out: dict[str, str] = {}
    for item in re.split(r"[,;\n]", text):
        if not item.strip():
            continue
        if "=" not in item:
            raise MappingError(f"joint overrides: {item.strip()!r} is not 'canonical=file_joint'")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def map_skeleton(
    names: Sequence[str],
    overrides: dict[str, str] | str | None = None,
    *,
    parents: Sequence[int] | None = None,
    rest: np.ndarray | None = None,
    source: str = "skeleton",
) -> Mapping:
    """Map file point names to canonical joints; raise MissingJointsError if a required one is missing.

    names: joint names (End Sites as "<joint> (end)" when available); parents: parent index per
    name (-1 for the root); rest: (len(names), 3) rest positions.  overrides: {canonical: file
    name} ("" unmaps an optional joint); they win over the built-in rules.
    """
    names = list(names)
    index = {n: i for i, n in enumerate(names)}
    if len(index) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise MappingError(f"{source}: duplicate joint names {', '.join(dup)}")
    overrides = parse_overrides(overrides)
    unknown = sorted(set(overrides) - set(JOINTS))
    if unknown:
        raise MappingError(f"{source}: unknown canonical joint(s) in overrides: {', '.join(unknown)} "
                           f"(known: {', '.join(JOINTS)})")
    for canonical, target in overrides.items():
        if target and target not in index:
            raise MappingError(f"{source}: override {canonical}={target!r}: the file has no joint {target!r}")
        if not target and canonical in REQUIRED_JOINTS:
            raise MappingError(f"{source}: override {canonical}: a required joint cannot be left unmapped")

    info = [split_name(n) for n in names]
    tol = 0.0
    if rest is not None:
        rest = np.asarray(rest, dtype=float)
        tol = 1e-4 * max(float(np.ptp(rest, axis=0).max()), 1e-9)

    def ancestors(i: int) -> list[int]:
        out = []
        while parents is not None and parents[i] >= 0:
            i = parents[i]
            out.append(i)
        return out

    def is_descendant(i: int, of: int) -> bool:
        return parents is None or of in ancestors(i)

    def coincident(i: int, j: int) -> bool:
        return rest is not None and float(np.linalg.norm(rest[i] - rest[j])) <= tol

    chosen: dict[str, int] = {}
    for canonical, target in overrides.items():
        if target:
            chosen[canonical] = index[target]

    def pick(canonical: str) -> int | None:
        side, bases = _candidates(canonical)
        parent_c = PARENT[canonical]
        parent_i = chosen.get(parent_c) if parent_c else None
        used = set(chosen.values())
        for base in bases:
            for i, (s, b, end) in enumerate(info):
                if b != base or s != side or i in used:
                    continue
                if end and canonical not in ("head_top", "toe_l", "toe_r"):
                    continue
                if parent_i is not None and (not is_descendant(i, parent_i) or coincident(i, parent_i)):
                    continue
                return i
        return None

    def pick_chain() -> None:
        """spine / chest / neck from the chain of joints between pelvis and head."""
        pelvis, head = chosen.get("pelvis"), chosen.get("head")
        if parents is None or pelvis is None or head is None:
            return
        chain = ancestors(head)
        if pelvis not in chain:
            return
        chain = list(reversed(chain[: chain.index(pelvis)]))  # pelvis (excl.) upwards to head (excl.)
        spine_like = [i for i in chain if _SPINE_LIKE.match(info[i][1]) and info[i][0] is None]
        neck_like = [i for i in chain if _NECK_LIKE.match(info[i][1]) and info[i][0] is None]
        if "spine" not in chosen:
            for i in spine_like:
                if not coincident(i, pelvis):
                    chosen["spine"] = i
                    break
        spine = chosen.get("spine")
        if "chest" not in chosen and spine is not None:
            below_neck = [i for i in spine_like
                          if not neck_like or chain.index(i) < chain.index(neck_like[0])]
            for i in reversed(below_neck):
                if i != spine and chain.index(i) > chain.index(spine) and not coincident(i, spine):
                    chosen["chest"] = i
                    break
        chest = chosen.get("chest")
        if "neck" not in chosen and chest is not None:
            for i in neck_like:
                if chain.index(i) > chain.index(chest) and not coincident(i, chest) \
                        and not coincident(i, head):
                    chosen["neck"] = i
                    break

    # pelvis and head first (they anchor the chain), then the chain, then the rest in tree order
    for canonical in ("pelvis",):
        if canonical not in chosen:
            i = pick(canonical)
            if i is None and parents is not None:
                roots = [k for k, p in enumerate(parents) if p < 0]
                i = roots[0] if roots else None
            if i is not None:
                chosen[canonical] = i
    if "head" not in chosen:
        i = pick("head")  # the neck is not known yet: any "head" below the pelvis
        if i is not None and (chosen.get("pelvis") is None or is_descendant(i, chosen["pelvis"])):
            chosen["head"] = i
    pick_chain()
    for canonical in JOINTS:
        if canonical in chosen or overrides.get(canonical) == "":
            continue
        i = pick(canonical)
        if i is None and canonical == "head_top" and "head" in chosen:
            end = names[chosen["head"]] + END_SITE_SUFFIX
            if end in index:
                i = index[end]
        if i is None and canonical in ("toe_l", "toe_r") and f"ankle_{canonical[-1]}" in chosen:
            end = names[chosen[f"ankle_{canonical[-1]}"]] + END_SITE_SUFFIX
            if end in index:
                i = index[end]
        if i is not None:
            chosen[canonical] = i

    used: dict[int, str] = {}
    for canonical in JOINTS:
        if canonical in chosen:
            i = chosen[canonical]
            if i in used:
                raise MappingError(f"{source}: joint {names[i]!r} is mapped to both {used[i]} "
                                   f"and {canonical}")
            used[i] = canonical
    missing = [j for j in REQUIRED_JOINTS if j not in chosen]
    if missing:
        raise MissingJointsError(source, missing, names)
    scheme = detect_scheme(names)
    if overrides:
        scheme += "+overrides"
    return Mapping(
        joints={j: names[chosen[j]] for j in JOINTS if j in chosen},
        scheme=scheme,
        source=source,
        overridden=tuple(j for j in JOINTS if j in overrides),
        missing_optional=tuple(j for j in OPTIONAL_JOINTS if j not in chosen),
    )


def map_clip(clip: BvhClip, overrides: dict[str, str] | str | None = None) -> Mapping:
    """map_skeleton with the clip's hierarchy, rest pose and End Sites."""
    names = clip.point_names(end_sites=True)
    parents = list(clip.parents) + list(clip.end_site_joints)
    return map_skeleton(names, overrides, parents=parents, rest=clip.rest_positions(end_sites=True),
                        source=os.path.basename(clip.path))
