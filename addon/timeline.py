"""The cached frames drawn on the Timeline (and the Dope Sheet), as Blender draws a point cache's:
a bar along the bottom of the editor, light where a frame is cached, red where it was found stale
(cache_status.py). A draw handler of SpaceDopeSheetEditor's main region, in region pixels."""

import bpy

from . import cache_status

BAR_PX = 4
CACHED = (0.45, 0.75, 1.0, 0.8)
STALE = (1.0, 0.3, 0.2, 0.9)
_handle = []


def bars(runs, stale, to_x):
    """[(x0, x1, colour)]: one bar per run of cached frames, then one per stale frame; to_x maps a
    frame to region x (a frame's bar spans [f - 1/2, f + 1/2])."""
    out = [(to_x(a - 0.5), to_x(b + 0.5), CACHED) for a, b in runs]
    out += [(to_x(f - 0.5), to_x(f + 0.5), STALE) for f in stale]
    return out


def draw():
    import gpu
    from gpu_extras.batch import batch_for_shader
    context = bpy.context
    scene, region = context.scene, context.region
    if scene is None or region is None or getattr(scene, 'lucent', None) is None:
        return
    info = cache_status.summary(scene, context)
    if not info['cached']:
        return
    v2d = region.view2d
    rects = bars(info['runs'], info['stale'], lambda f: v2d.view_to_region(f, 0.0, clip=False)[0])
    shader = gpu.shader.from_builtin('2D_UNIFORM_COLOR' if bpy.app.version < (4, 0) else 'UNIFORM_COLOR')
    gpu.state.blend_set('ALPHA')
    for x0, x1, colour in rects:
        verts = ((x0, 0), (x1, 0), (x1, BAR_PX), (x0, BAR_PX))
        batch = batch_for_shader(shader, 'TRIS', {"pos": verts}, indices=((0, 1, 2), (0, 2, 3)))
        shader.bind()
        shader.uniform_float("color", colour)
        batch.draw(shader)
    gpu.state.blend_set('NONE')


def register():
    if not _handle:
        _handle.append(bpy.types.SpaceDopeSheetEditor.draw_handler_add(draw, (), 'WINDOW', 'POST_PIXEL'))


def unregister():
    while _handle:
        bpy.types.SpaceDopeSheetEditor.draw_handler_remove(_handle.pop(), 'WINDOW')
