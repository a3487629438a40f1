"""Properties-editor panels: Object > Lucent (enable, quality) and Scene > Lucent (live preview,
backend, quality preset, bake buttons, the last frame's time per stage)."""

import bpy

from . import bridge, contract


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
            layout.label(text="Engine missing: see the console", icon='ERROR')
        layout.prop(s, "live_preview")
        row = layout.row()
        row.active = s.live_preview
        row.prop(s, "playback_draft")
        layout.prop(s, "backend")
        layout.prop(s, "preset")
        col = layout.column(align=True)
        col.prop(s, "resolution")
        col.prop(s, "rsm_factor")
        col.prop(s, "connectivity")
        layout.prop(s, "model")
        layout.prop(s, "intensity")
        layout.prop(s, "surface")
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


classes = (LUCENT_PT_object, LUCENT_PT_scene, LUCENT_PT_scene_timings)
