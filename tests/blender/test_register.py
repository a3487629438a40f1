"""The add-on enables through addon_utils, registers its classes, properties and handlers, and
unregisters leaving nothing behind."""

import addon_utils
import bpy


def _lucent_types():
    return {name for name in dir(bpy.types) if name.startswith(("LUCENT_", "Lucent"))}


def _lucent_handlers():
    out = []
    for hname in ("frame_change_post", "frame_change_pre", "depsgraph_update_post", "load_post"):
        for h in getattr(bpy.app.handlers, hname):
            if "lucent" in (getattr(h, "__module__", "") or ""):
                out.append((hname, h.__name__))
    return out


def _all_classes(mod):
    return list(mod._classes())


def test_enable_registers_everything(lucent):
    types = _lucent_types()
    for cls in ("LUCENT_OT_bake_frame", "LUCENT_OT_preview_enable", "LUCENT_OT_preview_disable",
                "LUCENT_PT_object", "LUCENT_PT_scene", "LUCENT_PT_scene_timings"):
        assert cls in types, cls
    for cls in _all_classes(lucent):
        assert cls.is_registered, cls.__name__
    assert hasattr(bpy.types.Scene, "lucent") and hasattr(bpy.types.Object, "lucent")
    assert hasattr(bpy.ops.lucent, "bake_frame")
    hs = _lucent_handlers()
    assert ("frame_change_post", "on_frame_change_post") in hs
    assert ("depsgraph_update_post", "on_depsgraph_update_post") in hs
    assert "lucent" in bpy.context.preferences.addons  # preferences reachable
    prefs = bpy.context.preferences.addons["lucent"].preferences
    assert prefs.threads == 0 and prefs.memory_budget_mb > 0
    assert lucent.bl_info["blender"] == (3, 4, 0)


def test_every_property_has_name_and_description(lucent):
    from lucent import preferences, properties
    for cls in properties.classes + preferences.classes:
        for key, prop in cls.bl_rna.properties.items():
            if key in ("rna_type", "name", "bl_idname"):
                continue
            assert prop.name, f"{cls.__name__}.{key} has no name"
            assert prop.description, f"{cls.__name__}.{key} has no description"


def test_presets_set_quality(lucent):
    s = bpy.context.scene.lucent
    s.preset = 'FINAL'
    assert (s.resolution, s.rsm_factor, s.connectivity, s.model) == (128, 2, '18', 'CALIBRATED')
    s.model = 'PAPER'  # the model is part of the preset too
    assert s.preset == 'CUSTOM'
    s.preset = 'FINAL'
    assert s.model == 'CALIBRATED'
    s.preset = 'DRAFT'
    assert (s.resolution, s.rsm_factor, s.connectivity) == (32, 1, '6')
    s.resolution = 40  # editing a value by hand makes the preset custom
    assert s.preset == 'CUSTOM'
    s.preset = 'PREVIEW'
    assert s.resolution == 64


def test_disable_leaves_nothing_and_reenables(lucent):
    n_before = len(bpy.app.handlers.frame_change_post) + len(bpy.app.handlers.depsgraph_update_post)
    classes = _all_classes(lucent)
    assert len(classes) >= 8
    addon_utils.disable("lucent", default_set=True)
    try:
        assert not any(c.is_registered for c in classes), [c.__name__ for c in classes if c.is_registered]
        assert _lucent_types() == set(), _lucent_types()
        assert not hasattr(bpy.types.Scene, "lucent") and not hasattr(bpy.types.Object, "lucent")
        assert _lucent_handlers() == []
        assert "lucent" not in bpy.context.preferences.addons
        n_after = len(bpy.app.handlers.frame_change_post) + len(bpy.app.handlers.depsgraph_update_post)
        assert n_after < n_before
    finally:
        assert addon_utils.enable("lucent", default_set=True, handle_error=None) is not None
    assert hasattr(bpy.types.Scene, "lucent")
    assert len(_lucent_handlers()) >= 2
    # Enabling twice does not add handlers twice.
    counts = {}
    for name, fn in _lucent_handlers():
        counts[(name, fn)] = counts.get((name, fn), 0) + 1
    assert max(counts.values()) == 1


def test_missing_engine_gives_a_clear_error(lucent, monkeypatch):
    from lucent import bridge
    import importlib

    def fail(name, package=None):
        raise ImportError("No module named 'lucent.lucent_native'")
    monkeypatch.setattr(bridge, "_MODULE", None)
    monkeypatch.setattr(importlib, "import_module", fail)
    ok, why = bridge.available()
    assert not ok and "make build" in why and "lucent_native" in why


class _Layout:
    """Stands in for UILayout: records prop() calls and checks the property exists."""

    def __init__(self, calls):
        self.calls = calls
        self.use_property_split = False
        self.active = True

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name}"
        self.calls.append(name)

    def operator(self, idname, **kw):
        mod, op = idname.split('.')
        assert hasattr(getattr(bpy.ops, mod), op), idname
        self.calls.append(idname)
        return type('OperatorProperties', (), {})()

    def box(self, **kw):
        return self

    def label(self, **kw):
        pass

    def row(self, **kw):
        return self

    def column(self, **kw):
        return self


def test_panels_draw_existing_properties(lucent, scene):
    from lucent import panels
    bpy.ops.mesh.primitive_cube_add()
    calls = []

    class Ctx:
        object = bpy.context.active_object
        scene = bpy.context.scene
        preferences = bpy.context.preferences

    for cls in panels.classes:
        fake = type('P', (), {'layout': _Layout(calls)})()
        if hasattr(cls, 'draw_header'):
            cls.draw_header(fake, Ctx)
        cls.draw(fake, Ctx)
    for name in ('enabled', 'live_preview', 'backend', 'preset', 'lucent.bake_frame', 'lucent.bake_sequence'):
        assert name in calls, name
