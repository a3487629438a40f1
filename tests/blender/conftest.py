"""Fixtures for tests that run inside headless Blender (tests/blender/run.py).

`lucent`: the add-on enabled once per session through addon_utils (as an artist's install does).
`scene`: an empty scene for each test (objects, meshes, lights, materials removed; Lucent settings
reset), so tests can share one Blender process."""

import os
import sys

import pytest

bpy = pytest.importorskip("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="session")
def lucent():
    import addon_utils
    path = os.environ.get("LUCENT_ADDON_PATH", os.path.join(ROOT, "build", "addon"))
    if not os.path.isdir(os.path.join(path, "lucent")):
        pytest.fail(f"{path}/lucent is missing: run 'make build' first")
    if path not in sys.path:
        sys.path.insert(0, path)
    mod = addon_utils.enable("lucent", default_set=True, handle_error=None)
    assert mod is not None, "addon_utils.enable('lucent') failed"
    yield mod
    # test_register checks unregistering; leave it enabled for the rest of the session otherwise.


def _clear():
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.lights, bpy.data.materials, bpy.data.cameras,
                 bpy.data.armatures, bpy.data.node_groups, bpy.data.images, bpy.data.actions):
        for idb in list(coll):
            coll.remove(idb)


@pytest.fixture
def scene(lucent):
    from lucent import handlers
    _clear()
    sc = bpy.context.scene
    sc.unit_settings.scale_length = 1.0
    sc.frame_set(1)
    sc.render.engine = 'BLENDER_EEVEE'
    if hasattr(sc, "lucent"):
        sc.lucent["live_preview"] = False  # raw write: no update callback
        sc.lucent["cycles"] = False  # Cycles renders its own output unless a test asks for Lucent in it
        sc.lucent.preset = 'DRAFT'
        sc.lucent.auto_quality = False
        # The tests written for the point attribute keep it; test_pixel_preview.py sets 'PIXEL'.
        sc.lucent.surface = 'VERTEX'
    handlers.reset()
    yield sc
    if hasattr(sc, "lucent"):
        sc.lucent["live_preview"] = False
    handlers.reset()
    _clear()


def add_sun(name="sun", energy=10.0, rotation=(0.0, 0.0, 0.0)):
    ld = bpy.data.lights.new(name, 'SUN')
    ld.energy = energy
    ob = bpy.data.objects.new(name, ld)
    bpy.context.scene.collection.objects.link(ob)
    ob.rotation_euler = rotation
    return ob


def bare_material(name):
    """A node material holding only its Material Output; returns (material, output node)."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    t = m.node_tree
    for n in list(t.nodes):
        if n.bl_idname != 'ShaderNodeOutputMaterial':
            t.nodes.remove(n)
    return m, t.nodes['Material Output']


def translucent_material(name="wax", radius=(0.03, 0.015, 0.008), subsurface=1.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    p = m.node_tree.nodes['Principled BSDF']
    p.inputs['Subsurface'].default_value = subsurface
    p.inputs['Subsurface Radius'].default_value = radius
    return m


def add_sphere(radius=0.05, location=(0.0, 0.0, 0.0), material=None, segments=16, rings=8):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=location, segments=segments, ring_count=rings)
    ob = bpy.context.active_object
    if material is not None:
        ob.data.materials.append(material)
    return ob
