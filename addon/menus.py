"""Menu entries, so that F3 (menu search) finds the operators: View3D > Object > Lucent and
Topbar > Render."""

import bpy


class LUCENT_MT_object(bpy.types.Menu):
    bl_label = "Lucent"
    bl_idname = "LUCENT_MT_object"

    def draw(self, context):
        layout = self.layout
        layout.operator("lucent.bake_frame", icon='RENDER_STILL')
        layout.operator("lucent.bake_sequence", icon='RENDER_ANIMATION')
        layout.separator()
        layout.operator("lucent.preview_enable", icon='SHADING_RENDERED')
        layout.operator("lucent.preview_disable", icon='X')
        layout.separator()
        layout.operator("lucent.cache_check", icon='VIEWZOOM')
        layout.operator("lucent.cache_delete", icon='TRASH')


def draw_object_menu(self, context):
    self.layout.separator()
    self.layout.menu(LUCENT_MT_object.bl_idname)


def draw_render_menu(self, context):
    layout = self.layout
    layout.separator()
    layout.operator("lucent.bake_frame", text="Bake Lucent Frame", icon='RENDER_STILL')
    layout.operator("lucent.bake_sequence", text="Bake Lucent Sequence", icon='RENDER_ANIMATION')


# (menu type name, draw function): appended on register, removed on unregister.
ENTRIES = (("VIEW3D_MT_object", draw_object_menu), ("TOPBAR_MT_render", draw_render_menu))

classes = (LUCENT_MT_object,)


def register():
    for menu, fn in ENTRIES:
        getattr(bpy.types, menu).append(fn)


def unregister():
    for menu, fn in reversed(ENTRIES):
        getattr(bpy.types, menu).remove(fn)
