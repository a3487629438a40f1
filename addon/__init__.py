"""Lucent: real-time heterogeneous translucency (Ozawa et al. 2016) on a native engine.

Registration only: each module keeps a `classes` tuple; they register in order and unregister in
reverse, then the handlers and the Scene/Object pointer properties go, leaving nothing behind.
The cache playback handler registers before the live preview's, which skips frames it served.

Only this file, registering, needs the Blender-side modules; the format layer (contract,
materials, units, signatures, emitters, environment, bridge, cache, export, farm) imports no bpy.
Outside Blender (tests/python) the add-on folder is imported as a bare package without running
this file (tests/python/_addon.py), rather than this file guessing whether bpy is there."""

bl_info = {
    "name": "Lucent Translucency",
    "author": "Lucent developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Object / Scene > Lucent Translucency",
    "description": "Bakes heterogeneous subsurface translucency by shortest optical paths on voxels, "
                   "with a live EEVEE preview, sequence caches and VDB/EXR exports",
    "doc_url": "",
    "category": "Render",
}

if "bpy" in locals():  # F8 / script reload: re-import the submodules, dependencies first
    import importlib
    for _name in ("contract", "materials", "units", "signatures", "emitters", "environment", "bridge", "cache",
                  "export", "fields", "media", "world", "gather", "vertex_proxy", "writeback", "preferences",
                  "preview_sequence", "pipeline", "playback",
                  "handlers", "properties", "operators", "sequence", "panels"):
        if _name in locals():
            importlib.reload(locals()[_name])

import bpy

from . import handlers, operators, panels, playback, preferences, properties, sequence

_MODULES = (properties, preferences, operators, sequence, panels)


def _classes():
    return [c for m in _MODULES for c in m.classes]


def register():
    for cls in _classes():
        bpy.utils.register_class(cls)
    properties.register_pointers()
    playback.register()
    handlers.register()


def unregister():
    handlers.unregister()
    playback.unregister()
    properties.unregister_pointers()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
