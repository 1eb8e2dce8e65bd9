"""Instance the car mock-up (core.car.mockup) in a scene: one collection, one object per part.

`build_mockup(scene, layout)` is the API the operator, the batch CLI and the tests call.  It owns a
collection tagged as the mock-up and the objects tagged as its parts; it rebuilds them in place (same
objects, new mesh data) and never touches anything else in the scene.
"""

from __future__ import annotations

import json

import bpy

from ..core.car import mockup as core_mockup
from ..core.car.layout import Layout, validate
from .materials import principled

COLLECTION_NAME = "Ingress Mock-up"
OBJECT_PREFIX = "IngressMockup."
TAG_COLLECTION = "ingress_mockup"
"""ID property on the collection: the layout it was built from (JSON, metres)."""
TAG_PART = "ingress_mockup_part"
"""ID property on each object: the part name (core.car.mockup.Part.name)."""

PART_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "ground": (0.35, 0.35, 0.35, 1.0),
    "car_floor": (0.25, 0.25, 0.28, 1.0),
    "sill": (0.55, 0.45, 0.30, 1.0),
    "seat_cushion": (0.20, 0.35, 0.60, 1.0),
    "seat_back": (0.20, 0.35, 0.60, 1.0),
    "door_plane": (1.0, 0.6, 0.1, 1.0),
    "roof": (0.62, 0.62, 0.66, 1.0),
    "roof_side": (0.62, 0.62, 0.66, 1.0),
}
FRAME_COLOUR = (0.75, 0.75, 0.78, 1.0)


def find_mockup(scene: bpy.types.Scene) -> bpy.types.Collection | None:
    """The scene's mock-up collection, or None."""
    for collection in scene.collection.children_recursive:
        if TAG_COLLECTION in collection.keys():
            return collection
    return None


def built_layout(scene: bpy.types.Scene) -> dict | None:
    """The layout (as a dict, metres) the scene's mock-up was last built from, or None."""
    collection = find_mockup(scene)
    if collection is None:
        return None
    try:
        return json.loads(collection[TAG_COLLECTION])
    except (TypeError, ValueError):
        return None


def _parts_by_name(collection: bpy.types.Collection) -> dict[str, bpy.types.Object]:
    owned: dict[str, bpy.types.Object] = {}
    for obj in collection.objects:
        part = obj.get(TAG_PART)
        if isinstance(part, str) and part not in owned:
            owned[part] = obj
    return owned


def _material(name: str, colour: tuple[float, float, float, float]) -> bpy.types.Material:
    mat_name = OBJECT_PREFIX + name
    mat = bpy.data.materials.get(mat_name)
    if mat is None or mat.library is not None:
        mat = bpy.data.materials.new(mat_name)
        mat[TAG_PART] = name
    return principled(mat, colour)


def _fill_mesh(mesh: bpy.types.Mesh, part: core_mockup.Part, scale: float) -> None:
    verts, faces = core_mockup.box_mesh(part)
    local = (verts - part.centre) / scale
    mesh.clear_geometry()
    mesh.from_pydata([tuple(map(float, v)) for v in local], [], [tuple(f) for f in faces])
    mesh.update()


def build_mockup(scene: bpy.types.Scene, layout: Layout, label: str | None = None) -> bpy.types.Collection:
    """Build or update the mock-up of `layout` in `scene`; return its collection.

    Positions are in scene units (metres / unit scale), Z up, door plane y = 0, outside -Y.  Each part
    is an object `IngressMockup.<part>` placed at the part's centre with a box mesh around it.  Parts
    are updated in place; parts no longer in the layout are removed; nothing else is touched.
    ``label`` names a new collection "Mock-up <label>" and its new parts "<label> <part>" (one
    mock-up per scene in a file of several, without numeric suffixes).
    Raises LayoutError (before changing anything) when the layout is invalid.
    """
    validate(layout)
    parts = core_mockup.build_parts(layout)
    scale = scene.unit_settings.scale_length if scene.unit_settings.scale_length > 0 else 1.0

    collection = find_mockup(scene)
    if collection is None:
        collection = bpy.data.collections.new(f"Mock-up {label}" if label else COLLECTION_NAME)
        scene.collection.children.link(collection)
    collection[TAG_COLLECTION] = json.dumps(layout.to_dict(), sort_keys=True)

    owned = _parts_by_name(collection)
    wanted = {part.name for part in parts}
    for name, obj in list(owned.items()):
        if name not in wanted:
            _remove_object(obj)
            del owned[name]
    # Stray duplicates of our own parts (e.g. the user duplicated one inside the collection) are left
    # alone: they are the user's objects now.

    for part in parts:
        obj = owned.get(part.name)
        if obj is None or obj.type != "MESH":
            name = f"{label} {part.name}" if label else OBJECT_PREFIX + part.name
            mesh = bpy.data.meshes.new(name)
            obj = bpy.data.objects.new(name, mesh)
            obj[TAG_PART] = part.name
            collection.objects.link(obj)
        elif obj.data.users > 1:
            # Never edit a mesh the user shares with something else: give the part its own.
            obj.data = bpy.data.meshes.new(OBJECT_PREFIX + part.name)
        _fill_mesh(obj.data, part, scale)
        obj.location = tuple(c / scale for c in part.centre)
        obj.rotation_mode = "XYZ"
        obj.rotation_euler = (0.0, 0.0, 0.0)
        obj.scale = (1.0, 1.0, 1.0)
        obj.parent = None
        colour = PART_COLOURS.get(part.name, FRAME_COLOUR)
        obj.color = colour
        if part.render:
            obj.display_type = "TEXTURED"
            obj.hide_render = False
            mat = _material(part.name if part.name in PART_COLOURS else "frame", colour)
            if len(obj.data.materials) == 0:
                obj.data.materials.append(mat)
            else:
                obj.data.materials[0] = mat
        else:
            # Helpers (the door plane): visible in the viewport as a wire, never rendered.
            obj.display_type = "WIRE"
            obj.show_in_front = True
            obj.hide_render = True
            obj.data.materials.clear()
        obj.hide_select = part.name == "ground"
    return collection


def _remove_object(obj: bpy.types.Object) -> None:
    mesh = obj.data if obj.type == "MESH" else None
    bpy.data.objects.remove(obj, do_unlink=True)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)


def remove_mockup(scene: bpy.types.Scene) -> bool:
    """Remove the scene's mock-up collection and its own objects; True if there was one."""
    collection = find_mockup(scene)
    if collection is None:
        return False
    for obj in list(_parts_by_name(collection).values()):
        _remove_object(obj)
    if len(collection.objects) == 0 and len(collection.children) == 0:
        bpy.data.collections.remove(collection)
    else:
        # The user put their own things in it: keep them, drop only the tag.
        del collection[TAG_COLLECTION]
    return True


def mockup_objects(scene: bpy.types.Scene) -> dict[str, bpy.types.Object]:
    """The mock-up's objects by part name (empty if there is no mock-up)."""
    collection = find_mockup(scene)
    return _parts_by_name(collection) if collection is not None else {}
