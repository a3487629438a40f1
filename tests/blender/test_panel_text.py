"""Issue 13: the panels say in their own text what is wrong: the GPU backend's renderer, with a
warning on a software renderer, and what is missing, and why, when the engine does not load."""

import bpy


class _Labels:
    def __init__(self):
        self.texts = []

    def box(self):
        return self

    def label(self, text='', icon='NONE'):
        self.texts.append((text, icon))


def test_gpu_backend_names_its_renderer_and_warns_on_software(lucent, monkeypatch):
    from lucent import panels
    monkeypatch.setattr(panels, '_gpu', {})
    ok, renderer = panels.gpu_renderer()
    print(f"RESULT GPU backend renderer: {renderer!r}")
    layout = _Labels()
    panels.draw_gpu(layout)
    text = " ".join(t for t, _ in layout.texts)
    if not ok:
        assert "GPU backend unavailable" in text
        return
    assert renderer[:20] in text
    assert panels.is_software(renderer) == ("Use the CPU backend" in text)
    # The warning is the renderer's, not this machine's: a software name warns, a hardware one does not.
    monkeypatch.setattr(panels, '_gpu', {'info': (True, 'llvmpipe (LLVM 15.0.6, 256 bits)')})
    layout = _Labels()
    panels.draw_gpu(layout)
    assert "Use the CPU backend" in " ".join(t for t, _ in layout.texts)
    monkeypatch.setattr(panels, '_gpu', {'info': (True, 'NVIDIA GeForce RTX 3060/PCIe/SSE2')})
    layout = _Labels()
    panels.draw_gpu(layout)
    assert "software" not in " ".join(t for t, _ in layout.texts)


def test_engine_missing_says_what_and_why(lucent, monkeypatch):
    import importlib

    from lucent import bridge, panels

    def fail(name, package=None):
        raise ImportError("libopenvdb.so.10.0: cannot open shared object file")
    monkeypatch.setattr(bridge, "_MODULE", None)
    monkeypatch.setattr(importlib, "import_module", fail)
    ok, why = bridge.available()
    assert not ok
    layout = _Labels()
    panels.draw_engine_missing(layout, why)
    text = " ".join(t for t, _ in layout.texts)
    assert layout.texts[0] == ("The Lucent engine is missing", 'ERROR')
    assert "libopenvdb.so.10.0" in text and "make build" in text and "see the console" not in text
    # The Scene panel draws it in its own text.
    calls = _Labels()
    calls.prop = calls.operator = lambda *a, **k: None
    calls.row = calls.column = lambda **k: calls
    calls.use_property_split = calls.active = True
    fake = type('P', (), {'layout': calls})()
    panels.LUCENT_PT_scene.draw(fake, bpy.context)
    assert calls.texts[0] == ("The Lucent engine is missing", 'ERROR')
