"""Properties-editor panels: Object > Lucent (enable, quality) and Scene > Lucent (live preview,
backend, quality preset, bake buttons), its Cache subpanel (like a point cache's) and the last
frame's time per stage. The panels say in their own text what is missing or wrong: the engine
(bridge.available's reason) and a GPU backend on a software renderer."""

import textwrap

import bpy

from . import bridge, cache_status, contract, playback

# Renderer names of GL drivers that run on the CPU: the GPU backend there is many times slower
# than the CPU backend (25x with llvmpipe on the 2-core test machine, issue 13).
SOFTWARE_RENDERERS = ('llvmpipe', 'softpipe', 'swrast', 'software rasterizer', 'lavapipe')
_gpu = {}  # the GPU backend's renderer, found once per session: (ok, text)


def gpu_renderer():
    """(True, the GL renderer the GPU backend runs on) or (False, why it cannot run)."""
    if 'info' not in _gpu:
        try:
            _gpu['info'] = (True, str(bridge.native().gpu_info()))
        except Exception as e:  # noqa: BLE001 - BridgeError (no engine) or RuntimeError (no GL 4.3)
            _gpu['info'] = (False, str(e))
    return _gpu['info']


def is_software(renderer):
    return any(name in renderer.lower() for name in SOFTWARE_RENDERERS)


def _lines(layout, text, icon='NONE', width=60):
    """text wrapped over labels (a label does not wrap); the icon on the first."""
    for i, line in enumerate(textwrap.wrap(text, width) or ['']):
        layout.label(text=line, icon=icon if i == 0 else 'BLANK1')


def draw_engine_missing(layout, reason):
    box = layout.box()
    box.label(text="The Lucent engine is missing", icon='ERROR')
    _lines(box, reason)


def draw_gpu(layout):
    ok, text = gpu_renderer()
    box = layout.box()
    if not ok:
        _lines(box, f"GPU backend unavailable: {text}", icon='ERROR')
        return
    _lines(box, f"GPU: {text}", icon='INFO')
    if is_software(text):
        _lines(box, "This is a software renderer: it runs on the CPU and the GPU backend is far slower "
                    "than the CPU backend here. Use the CPU backend.", icon='ERROR')


class LUCENT_PT_object(bpy.types.Panel):
    bl_label = "Lucent Translucency"
    bl_idname = "LUCENT_PT_object"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == 'MESH'

    def draw_header(self, context):
        self.layout.prop(context.object.lucent, "enabled", text="")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        s = context.object.lucent
        layout.active = s.enabled
        layout.prop(s, "use_scene_quality")
        row = layout.row()
        row.active = not s.use_scene_quality
        row.prop(s, "resolution")
        layout.prop(s, "density_scale")
        # Heterogeneous medium sources (addon/media.py, docs/media.md).
        layout.prop(s, "medium_source")
        if s.medium_source == 'VOLUME':
            layout.prop(s, "medium_volume")
            layout.prop(s, "medium_grid")
        elif s.medium_source == 'FIELD':
            layout.prop(s, "medium_field")
        elif s.medium_source == 'ATTRIBUTE':
            layout.prop_search(s, "medium_attribute", context.object.data, "attributes")
        if s.medium_source != 'NONE':
            layout.prop(s, "medium_strength")
        layout.prop(s, "medium_inclusions")
        row = layout.row(align=True)
        row.operator("lucent.preview_enable", icon='SHADING_RENDERED', text="Preview On")
        row.operator("lucent.preview_disable", icon='X', text="Preview Off")
        if s.last_message:
            layout.label(text=s.last_message, icon='INFO')


class LUCENT_PT_scene(bpy.types.Panel):
    bl_label = "Lucent Translucency"
    bl_idname = "LUCENT_PT_scene"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "scene"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        s = context.scene.lucent
        ok, info = bridge.available()
        if not ok:
            draw_engine_missing(layout, info)
        layout.prop(s, "live_preview")
        row = layout.row()
        row.active = s.live_preview
        row.prop(s, "playback_draft")
        layout.prop(s, "backend")
        if ok and s.backend == 'GPU':
            draw_gpu(layout)
        layout.prop(s, "preset")
        col = layout.column(align=True)
        col.prop(s, "resolution")
        col.prop(s, "rsm_factor")
        col.prop(s, "connectivity")
        layout.prop(s, "model")
        layout.prop(s, "intensity")
        layout.prop(s, "surface")
        layout.prop(s, "cycles")
        layout.prop(s, "debounce")
        for use, count in (("use_world", "world_lights"), ("use_emitters", "emitter_lights")):
            row = layout.row(heading=s.bl_rna.properties[use].name)
            row.prop(s, use, text="")
            sub = row.row()
            sub.active = getattr(s, use)
            sub.prop(s, count)
        row = layout.row(align=True)
        row.operator("lucent.bake_frame", icon='RENDER_STILL')
        row.operator("lucent.bake_sequence", icon='RENDER_ANIMATION')
        if s.last_message:
            layout.label(text=s.last_message, icon='INFO')


class LUCENT_PT_scene_cache(bpy.types.Panel):
    """The sequence cache, laid out like Blender's point caches (Physics > Cache)."""
    bl_label = "Cache"
    bl_idname = "LUCENT_PT_scene_cache"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "scene"
    bl_parent_id = "LUCENT_PT_scene"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        scene = context.scene
        s = scene.lucent
        layout.prop(s, "use_cache")
        layout.prop(s, "cache_use_scene_range")
        col = layout.column(align=True)
        col.active = not s.cache_use_scene_range
        col.prop(s, "cache_frame_start", text="Start")
        col.prop(s, "cache_frame_end", text="End")
        info = cache_status.summary(scene, context)
        box = layout.box()
        for line in status_lines(info, scene.frame_current):
            box.label(text=line[0], icon=line[1])
        reason = cache_status.refusal(context, scene.get(playback.SCENE_KEY, ''))
        if reason:
            _lines(layout, reason, icon='ERROR')
        row = layout.row(align=True)
        row.enabled = reason is None
        row.operator("lucent.cache_bake", text="Bake", icon='RENDER_ANIMATION').rebake = False
        row.operator("lucent.cache_bake", text="Bake All").rebake = True
        row = layout.row(align=True)
        row.operator("lucent.cache_delete", icon='TRASH')
        row.operator("lucent.cache_check", icon='VIEWZOOM')


def status_lines(info, frame):
    """The Cache panel's status: [(text, icon)]: 'N frames cached, M stale', the cached runs,
    the current frame's finding."""
    a, b = info['range']
    n, m = len(info['cached']), len(info['stale'])
    lines = [(f"{n} frames cached, {m} stale (of {b - a + 1} in {a}-{b})", 'ERROR' if m else 'INFO')]
    if info['runs']:
        text = ", ".join(f"{x}-{y}" if x != y else f"{x}" for x, y in info['runs'][:6])
        lines.append((f"Cached: {text}{' ...' if len(info['runs']) > 6 else ''}", 'BLANK1'))
    bad = {k: v for k, v in info['current'].items() if v != 'hit'}
    if bad:
        names = ", ".join(f"{k} ({v})" for k, v in sorted(bad.items()))
        lines.append((f"Frame {frame} is stale: {names}; not shown", 'ERROR'))
    return lines


class LUCENT_PT_scene_timings(bpy.types.Panel):
    bl_label = "Last Frame Timings"
    bl_idname = "LUCENT_PT_scene_timings"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "scene"
    bl_parent_id = "LUCENT_PT_scene"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        s = context.scene.lucent
        col = self.layout.column(align=True)
        col.label(text=f"Frame {s.last_frame}")
        for k in contract.STAGES + ('addon',):
            col.label(text=f"{k.capitalize():<10} {getattr(s, 'time_' + k):9.1f} ms")
        # Heterogeneous media: the engine's medium stage plus the add-on's description of the source.
        frame_medium = s.time_medium + s.time_medium_source
        col.label(text=f"Medium src {s.time_medium_source:9.1f} ms  (frame medium {frame_medium:.1f} ms)")


classes = (LUCENT_PT_object, LUCENT_PT_scene, LUCENT_PT_scene_cache, LUCENT_PT_scene_timings)
