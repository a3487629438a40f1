"""Issue 13: enum identifiers in upper case, and the load_post migration of files saved with the
older layout of Lucent's data (handlers.DATA_VERSION)."""

import json

import bpy

from conftest import add_sphere, translucent_material


def _legacy_inline_preview(material):
    """The preview as data version 0 wired it: the group inline before the material's own output."""
    from lucent import writeback
    tree = material.node_tree
    out, bsdf = tree.nodes['Material Output'], tree.nodes['Principled BSDF']
    node = tree.nodes.new('ShaderNodeGroup')
    node.node_tree = writeback.preview_group()
    node.name = node.label = 'Lucent Preview'
    tree.links.new(bsdf.outputs['BSDF'], node.inputs['Shader'])
    tree.links.new(node.outputs['Shader'], out.inputs['Surface'])


def test_enum_identifiers_are_upper_case(lucent):
    from lucent import properties
    S = properties.LucentSceneSettings.bl_rna.properties
    for name in ('backend', 'model', 'surface', 'preset'):
        ids = [i.identifier for i in S[name].enum_items]
        assert ids == [i.upper() for i in ids], name


def test_old_file_is_migrated_on_load(lucent, tmp_path):
    # Not on conftest's `scene`: opening the file replaces the scene that fixture holds.
    from lucent import handlers, playback
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    m = translucent_material('old')
    ob = add_sphere(material=m)
    ob.lucent["enabled"] = True  # raw: as the old file holds it, without installing today's preview
    _legacy_inline_preview(m)
    scene.lucent['backend'] = 1  # what a file saved with backend 'gpu' holds: the item's index
    scene.lucent['model'] = 0    # 'paper'
    scene[playback.OVERRIDES_KEY] = json.dumps({'backend': 'gpu', 'resolution': 40})
    blend = str(tmp_path / 'old.blend')
    # Saving stamps the current version (save_pre); an old file has none: save one without it.
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    assert scene.lucent.data_version == handlers.DATA_VERSION  # stamped, and migrated, on save
    bpy.app.handlers.save_pre.remove(handlers.on_load_post)
    try:
        scene.lucent.data_version = 0
        m2 = translucent_material('old2')
        ob2 = add_sphere(location=(1, 0, 0), material=m2)
        ob2.lucent["enabled"] = True
        _legacy_inline_preview(m2)
        bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    finally:
        bpy.app.handlers.save_pre.append(handlers.on_load_post)
    bpy.ops.wm.open_mainfile(filepath=blend)
    sc = bpy.context.scene
    assert sc.lucent.data_version == handlers.DATA_VERSION
    assert (sc.lucent.backend, sc.lucent.model) == ('GPU', 'PAPER')
    assert json.loads(sc[playback.OVERRIDES_KEY]) == {'backend': 'GPU', 'resolution': 40}
    tree = bpy.data.materials['old2'].node_tree
    own = tree.nodes['Material Output']
    assert own.inputs['Surface'].links[0].from_node.name == 'Principled BSDF'  # Cycles: its own shader
    assert tree.nodes['Lucent Output'].inputs['Surface'].links[0].from_node.name == 'Lucent Preview'
    assert len([n for n in tree.nodes if n.name.startswith('Lucent Preview')]) == 1
