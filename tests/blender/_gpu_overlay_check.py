"""Draw what the map overlay (blender/ops_map.py) draws, off-screen, on a Blender whose gpu module starts
in background mode (gpu.init, 5.2+); print JSON.  Run by test_compat.py in a subprocess (gpu.init there
must not change the test process):

    python tests/blender/_gpu_overlay_check.py ingress_addon/blender/ops_map.py

The built-in shader names come from ops_map.py's source; the attribute and uniform names are the ones
its draw_map uses (a wrong one raises).
"""

import json
import re
import sys

import bpy  # noqa: F401  (gpu needs it first)
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader
from mathutils import Matrix

with open(sys.argv[1], encoding="utf-8") as fh:
    src = fh.read()
names = sorted(set(re.findall(r'from_builtin\("(\w+)"\)', src)))
gpu.init()
out = {"shaders": names}
data = np.ones(4 * 4 * 4, dtype=np.float32)
tex = gpu.types.GPUTexture((4, 4), format="RGBA16F", data=gpu.types.Buffer("FLOAT", data.size, data))
off = gpu.types.GPUOffScreen(32, 32)
with off.bind():
    fb = gpu.state.active_framebuffer_get()
    fb.clear(color=(0.0, 0.0, 0.0, 0.0))
    with gpu.matrix.push_pop():
        gpu.matrix.load_identity()
        gpu.matrix.load_projection_matrix(Matrix.Identity(4))
        img = gpu.shader.from_builtin("IMAGE")
        quad = [(-1, -1), (0, -1), (0, 1), (-1, 1)]
        b = batch_for_shader(img, "TRI_FAN", {"pos": quad, "texCoord": [(0, 0), (1, 0), (1, 1), (0, 1)]})
        img.bind()
        img.uniform_sampler("image", tex)
        b.draw(img)
        line = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
        line.bind()
        line.uniform_float("viewportSize", (32, 32))
        line.uniform_float("lineWidth", 3.0)
        line.uniform_float("color", (1, 0, 0, 1))
        batch_for_shader(line, "LINE_STRIP", {"pos": [(0.5, -1), (0.5, 1)]}).draw(line)
    px = np.array(fb.read_color(0, 0, 32, 32, 4, 0, "FLOAT").to_list()).reshape(32, 32, 4)
out["left_white"] = float(px[:, :14, :3].mean())
out["right_red"] = [float(px[:, 20:28, 0].max()), float(px[:, 20:28, 1].max())]
off.free()
print(json.dumps(out))
