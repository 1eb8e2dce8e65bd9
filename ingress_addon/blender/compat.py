"""What differs between the Blender versions the add-on supports (4.2 LTS to 5.3), decided in one place.

Every version-dependent spelling the Blender layer uses is chosen here from ``bpy.app.version``, so a new
release is one reviewed change in this file; tests/blender/test_compat.py checks each choice against the
API of the running Blender (4.2.23, 4.5.17, 5.0.1, 5.1.2, 5.2.6, 5.3.1 in the test command), so a wrong
one fails there rather than in a user's scene.  Nothing else in ingress_addon reads ``bpy.app.version``.
"""

from __future__ import annotations

import bpy

VERSION: tuple[int, int] = tuple(bpy.app.version[:2])
"""(major, minor) of the running Blender."""


def at_least(major: int, minor: int = 0) -> bool:
    return VERSION >= (major, minor)


SLOTTED_ACTIONS = at_least(4, 4)
"""Actions hold slots, layers, keyframe strips and channel bags, and ``AnimData.action_slot`` says which
slot an object plays (4.4+); before, an action is a flat ``action.fcurves`` list."""

ACTION_FCURVES = not at_least(5, 0)
"""``Action.fcurves`` exists (4.2-4.5; on 4.4/4.5 a legacy view of the first slot; gone in 5.0)."""

FCURVE_GROUP_KEYWORD: str | None = ("action_group" if not SLOTTED_ACTIONS
                                    else "group_name" if at_least(5, 0) else None)
"""The group argument of ``fcurves.new`` on fcurve_collection()'s result: ``action_group`` on the legacy
list (4.2/4.3), none on a 4.4/4.5 channel bag, ``group_name`` on a 5.0+ channel bag."""

EEVEE_ENGINE = "BLENDER_EEVEE" if at_least(5, 0) else "BLENDER_EEVEE_NEXT"
"""EEVEE's render-engine identifier: 4.2-4.5 call the new EEVEE "EEVEE Next", 5.0+ "EEVEE" again."""

IMAGE_MEDIA_TYPE = at_least(5, 0)
"""``ImageFormatSettings.media_type`` ('IMAGE' / 'MULTI_LAYER_IMAGE' / 'VIDEO') exists and must be set
before a ``file_format`` of that kind (5.0+)."""

SEQUENCER_STRIPS = at_least(4, 4)
"""The sequencer's strips are ``SequenceEditor.strips`` (4.4+); ``sequences`` before (removed in 5.0)."""


def set_media_type(image_settings: bpy.types.ImageFormatSettings, kind: str) -> None:
    """Set ``media_type`` ('IMAGE' or 'VIDEO') where it exists; call before setting ``file_format``."""
    if IMAGE_MEDIA_TYPE:
        image_settings.media_type = kind


def sequencer_strips(sequence_editor: bpy.types.SequenceEditor):
    """The collection new strips are made in (``strips.new_image(...)``)."""
    return sequence_editor.strips if SEQUENCER_STRIPS else sequence_editor.sequences


def fcurve_collection(action: bpy.types.Action, id_name: str):
    """Where an object's F-curves live: the action itself (4.2/4.3) or the channel bag of its first
    slot, made with a layer and a keyframe strip when missing (4.4+). Either has ``.fcurves``."""
    if not SLOTTED_ACTIONS:
        return action
    slot = action.slots[0] if len(action.slots) else action.slots.new(id_type="OBJECT", name=id_name)
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


def new_fcurve(collection, data_path: str, index: int, group: str) -> bpy.types.FCurve:
    """A new F-curve in fcurve_collection()'s result, in the named group where the API can say so."""
    if FCURVE_GROUP_KEYWORD is None:
        return collection.fcurves.new(data_path, index=index)
    return collection.fcurves.new(data_path, index=index, **{FCURVE_GROUP_KEYWORD: group})


def action_fcurves(action: bpy.types.Action) -> list:
    """Every F-curve of the action: the legacy list, or those of every channel bag of every strip."""
    if SLOTTED_ACTIONS and len(action.layers):
        return [fc for layer in action.layers for strip in layer.strips
                for bag in strip.channelbags for fc in bag.fcurves]
    return list(action.fcurves) if ACTION_FCURVES else []


def assign_action(ob: bpy.types.Object, action: bpy.types.Action) -> None:
    """Play ``action`` on ``ob``: on slotted versions also pick its first slot when Blender chose none."""
    adt = ob.animation_data or ob.animation_data_create()
    adt.action = action
    if SLOTTED_ACTIONS and len(action.slots) and adt.action_slot is None:
        adt.action_slot = action.slots[0]


def action_slot(ob: bpy.types.Object):
    """The slot ``ob`` plays (None before 4.4 or without animation data), to put back later."""
    adt = ob.animation_data
    return adt.action_slot if SLOTTED_ACTIONS and adt is not None else None


def restore_action(ob: bpy.types.Object, action, slot) -> None:
    """Put back what action_slot() and ``animation_data.action`` said before a change."""
    adt = ob.animation_data
    if adt is None:
        return
    adt.action = action
    if slot is not None and SLOTTED_ACTIONS:
        adt.action_slot = slot
