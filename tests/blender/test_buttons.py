"""Issue 13: the preview's buttons and switches do what they say, apply as they change and leave
Blender as they found it; the operators that edit data have UNDO; the menus reach them."""

import bpy
import pytest

from conftest import add_sphere, add_sun, translucent_material


def _links(tree):
    return sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                  for l in tree.links)


def _state(m):
    return _links(m.node_tree), sorted(n.name for n in m.node_tree.nodes), m.use_sss_translucency


def test_enable_checkbox_installs_and_removes_the_preview(scene):
    m = translucent_material('wax')
    m.use_sss_translucency = True  # EEVEE's own translucency: off while Lucent shows, then back
    ob = add_sphere(material=m)
    bare = add_sphere(location=(1.0, 0.0, 0.0))  # no material: the preview adds one, and takes it away
    before, n_materials = _state(m), len(bpy.data.materials)
    ob.lucent.enabled = bare.lucent.enabled = True
    assert 'Lucent Preview' in m.node_tree.nodes and 'Lucent Output' in m.node_tree.nodes
    assert not m.use_sss_translucency
    assert len(bare.material_slots) == 1 and len(bpy.data.materials) == n_materials + 1
    ob.lucent.enabled = bare.lucent.enabled = False
    assert _state(m) == before
    assert len(bare.material_slots) == 0 and len(bpy.data.materials) == n_materials


def test_preview_settings_apply_live(scene):
    ob = add_sphere(material=translucent_material())
    ob.lucent.enabled = True
    tree = ob.material_slots[0].material.node_tree
    node = tree.nodes['Lucent Preview']
    scene.lucent.intensity = 3.5
    assert node.inputs['Strength'].default_value == pytest.approx(3.5)
    scene.lucent.surface = 'PIXEL'
    assert node.node_tree.name == 'Lucent Preview Grid'
    scene.lucent.surface = 'VERTEX'
    assert node.node_tree.name == 'Lucent Preview'
    scene.lucent.cycles = True
    assert tree.nodes['Lucent Output Cycles'].target == 'CYCLES'
    scene.lucent.cycles = False
    assert 'Lucent Output Cycles' not in tree.nodes


def test_bake_frame_shows_its_result(scene):
    from lucent import writeback
    ob = add_sphere(material=translucent_material())
    ob.lucent.enabled = True
    add_sun()
    assert bpy.ops.lucent.preview_disable() == {'FINISHED'}
    assert not writeback.material_has_preview(ob.material_slots[0].material)
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    assert writeback.material_has_preview(ob.material_slots[0].material)
    assert writeback.read_radiance(ob).max() > 0.0


def test_every_operator_that_edits_data_has_undo(lucent):
    from lucent import operators, sequence
    read_only = {'lucent.cache_check'}  # visits frames and restores the current one
    for cls in operators.classes + sequence.classes:
        if cls.bl_idname not in read_only:
            assert {'REGISTER', 'UNDO'} <= set(cls.bl_options), cls.bl_idname


def test_bake_sequence_defaults_to_the_scene_range(scene, tmp_path):
    from lucent import cache
    ob = add_sphere(material=translucent_material())
    ob.lucent.enabled = True
    add_sun()
    scene.frame_start, scene.frame_end = 3, 5
    assert bpy.ops.lucent.bake_sequence(cache_folder=str(tmp_path)) == {'FINISHED'}
    assert cache.cached_frames(str(tmp_path)) == [3, 4, 5]
    # The options the dialog (invoke_props_dialog) and the redo panel show.
    props = {p.identifier for p in bpy.ops.lucent.bake_sequence.get_rna_type().properties}
    assert {'frame_start', 'frame_end', 'cache_folder', 'export_vdb', 'export_exr'} <= props


class _Menu:
    def __init__(self):
        self.calls = []
        self.layout = self

    def operator(self, idname, **kw):
        mod, op = idname.split('.')
        assert hasattr(getattr(bpy.ops, mod), op), idname
        self.calls.append(idname)

    def menu(self, idname, **kw):
        self.calls.append(idname)

    def separator(self):
        pass


def test_menu_entries_reach_the_operators(lucent):
    from lucent import menus
    assert bpy.types.LUCENT_MT_object.is_registered
    object_menu, render_menu = _Menu(), _Menu()
    for fn in bpy.types.VIEW3D_MT_object._dyn_ui_initialize():
        if getattr(fn, '__module__', '').startswith('lucent'):
            fn(object_menu, bpy.context)
    for fn in bpy.types.TOPBAR_MT_render._dyn_ui_initialize():
        if getattr(fn, '__module__', '').startswith('lucent'):
            fn(render_menu, bpy.context)
    assert object_menu.calls == ['LUCENT_MT_object']
    assert render_menu.calls == ['lucent.bake_frame', 'lucent.bake_sequence']
    sub = _Menu()
    menus.LUCENT_MT_object.draw(sub, bpy.context)
    assert {'lucent.bake_frame', 'lucent.bake_sequence', 'lucent.preview_enable', 'lucent.preview_disable'} <= set(
        sub.calls)


def test_bl_info_points_to_the_docs(lucent):
    info = lucent.bl_info
    assert info['doc_url'].startswith('https://') and info['tracker_url'].startswith('https://')
