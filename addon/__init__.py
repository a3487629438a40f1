"""Lucent: real-time heterogeneous translucency (Ozawa et al. 2016) on a native engine.

Registration only: each module keeps a `classes` tuple; they register in order and unregister in
reverse, then the handlers and the Scene/Object pointer properties go, leaving nothing behind."""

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

if "bpy" in locals():  # F8 / script reload: re-import the submodules
    import importlib
    for _name in ("materials", "units", "bridge", "gather", "writeback", "properties", "preferences",
                  "operators", "handlers", "panels", "cache", "export", "sequence"):
        if _name in locals():
            importlib.reload(locals()[_name])

import bpy  # noqa: E402

from . import preferences, properties, operators, handlers, panels  # noqa: E402

try:
    from . import sequence  # noqa: E402  (the sequence bake, its caches and exports)
except ImportError as _e:  # pragma: no cover - only while sequence.py is being written
    sequence = None
    print(f"lucent: sequence bake unavailable: {_e}")


def _modules():
    mods = [properties, preferences, operators]
    if sequence is not None:
        mods.append(sequence)
    mods.append(panels)
    return mods


def _classes():
    return [c for m in _modules() for c in getattr(m, "classes", ())]


def register():
    for cls in _classes():
        bpy.utils.register_class(cls)
    properties.register_pointers()
    handlers.register()


def unregister():
    handlers.unregister()
    properties.unregister_pointers()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
