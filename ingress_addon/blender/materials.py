"""Materials that look the same in Workbench, EEVEE and Cycles.

Workbench (colour type MATERIAL) shows a material's viewport colour; EEVEE and Cycles render its
node tree, and an object colour alone renders grey there.  So every material of the add-on gets
both: the viewport colour and a principled BSDF of the same base colour.
"""

from __future__ import annotations

import bpy


def principled(mat: bpy.types.Material, colour: tuple[float, float, float, float],
               roughness: float = 0.6) -> bpy.types.Material:
    """Give ``mat`` the Workbench colour and a principled BSDF of the same base colour, so EEVEE and
    Cycles render the colour Workbench shows (an object colour alone renders grey there)."""
    mat.diffuse_color = colour
    mat.roughness = roughness
    if mat.node_tree is None:  # 4.x: no tree until use_nodes (always on, and deprecated, from 5.0)
        mat.use_nodes = True
    tree = mat.node_tree
    if tree is None:
        return mat
    bsdf = next((n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if bsdf is None:
        bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
        out = next((n for n in tree.nodes if n.type == "OUTPUT_MATERIAL"), None) \
            or tree.nodes.new("ShaderNodeOutputMaterial")
        tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    bsdf.inputs["Base Color"].default_value = colour
    bsdf.inputs["Roughness"].default_value = roughness
    return mat
