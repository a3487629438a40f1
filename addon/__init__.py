"""Lucent: real-time heterogeneous translucency (Ozawa et al. 2016) on a native engine.

Registration only: each module keeps a `classes` tuple; they register in order and unregister in
reverse, then the handlers and the Scene/Object pointer properties go, leaving nothing behind.
The cache playback handler registers before the live preview's, which skips frames it served.
Then the menu entries (menus.py) and the timeline's cache bar (timeline.py).

Only this file, registering, needs the Blender-side modules; the format layer (contract,
materials, units, signatures, emitters, environment, bridge, cache, export, farm) imports no bpy.
Outside Blender (tests/python) the add-on folder is imported as a bare package without running
this file (tests/python/_addon.py), rather than this file guessing whether bpy is there."""

# Blender reads bl_info without running this file (ast), so the addresses are literals. They are
# the project's intended public home (placeholder until it is published; blender_manifest.toml's
# website says the same).
bl_info = {
    "name": "Lucent Translucency",
    "author": "Lucent developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Object / Scene > Lucent Translucency; Object > Lucent; Render menu",
    "description": "Bakes heterogeneous subsurface translucency by shortest optical paths on voxels, "
                   "with a live EEVEE preview, sequence caches and VDB/EXR exports",
    "doc_url": "https://github.com/lucent-translucency/lucent/blob/main/README.md",
    "tracker_url": "https://github.com/lucent-translucency/lucent/issues",
    "warning": "Needs the engine module built for this Blender's Python (see the README)",
    "category": "Render",
}

if "bpy" in locals():  # F8 / script reload: re-import the submodules, dependencies first
    import importlib
    for _name in ("contract", "materials", "units", "signatures", "emitters", "environment", "bridge", "cache",
                  "export", "fields", "media", "world", "gather", "vertex_proxy", "material_outputs", "writeback",
                  "preferences", "preview_sequence", "pipeline", "playback", "cache_status", "handlers",
                  "properties", "operators", "sequence", "panels", "menus", "timeline"):
        if _name in locals():
            importlib.reload(locals()[_name])

import bpy

from . import handlers, menus, operators, panels, playback, preferences, properties, sequence, timeline

_MODULES = (properties, preferences, operators, sequence, panels, menus)


def _classes():
    return [c for m in _MODULES for c in m.classes]


def register():
    for cls in _classes():
        bpy.utils.register_class(cls)
    properties.register_pointers()
    playback.register()
    handlers.register()
    menus.register()
    timeline.register()


def unregister():
    timeline.unregister()
    menus.unregister()
    handlers.unregister()
    playback.unregister()
    properties.unregister_pointers()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
