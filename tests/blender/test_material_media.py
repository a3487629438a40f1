"""The medium comes from the material as the artist built it (issue 12; docs/media.md): opaque
materials are skipped with a message naming the object and the material, a Mix of an opaque and a
scattering shader bakes the scattering part at its factor, and textured subsurface inputs are
evaluated into the per-voxel medium."""

import bpy
import numpy as np

from conftest import add_sphere, add_sun, translucent_material


def _material(name, kind):
    """A material whose Surface is a single shader node of bl_idname kind; returns (material, node)."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    t = m.node_tree
    for n in list(t.nodes):
        if n.bl_idname != 'ShaderNodeOutputMaterial':
            t.nodes.remove(n)
    node = t.nodes.new(kind)
    t.links.new(node.outputs[0], t.nodes['Material Output'].inputs['Surface'])
    return m, node


def _bake(scene):
    from lucent import pipeline
    return pipeline.bake_frame(scene, bpy.context.evaluated_depsgraph_get())


def _object(material, name):
    ob = add_sphere(radius=0.05, material=material)
    ob.name = name
    ob.lucent.enabled = True
    return ob


def test_opaque_materials_are_skipped_with_a_message(scene):
    add_sun(energy=10.0)
    diffuse, _ = _material('chalk', 'ShaderNodeBsdfDiffuse')
    emission, _ = _material('lamp', 'ShaderNodeEmission')
    plastic = translucent_material('plastic', subsurface=0.0)  # Principled with no subsurface
    wax = translucent_material('wax')
    for m, name in ((diffuse, 'A'), (emission, 'B'), (plastic, 'C'), (wax, 'D')):
        _object(m, name)
    fr = _bake(scene)
    assert fr.status == {'A': 'skipped', 'B': 'skipped', 'C': 'skipped', 'D': 'baked'}, fr.status
    text = ' | '.join(fr.messages)
    for name, mat, what in (('A', 'chalk', "Diffuse BSDF"), ('B', 'lamp', "Emission"),
                            ('C', 'plastic', "no subsurface")):
        line = next(m for m in fr.messages if m.startswith(f"'{name}' is opaque"))
        assert f"material '{mat}'" in line and what in line, text
    assert 'D' in fr.results and 'A' not in fr.results


def test_operator_finishes_with_only_opaque_objects(scene):
    add_sun(energy=10.0)
    m, _ = _material('chalk', 'ShaderNodeBsdfDiffuse')
    _object(m, 'A')
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}  # nothing failed: there was nothing to bake


def test_preview_stand_in_material_is_not_opaque(scene):
    """An object without material bakes with the default medium; the material the preview adds to
    it (a default Principled, no subsurface) must not make the next bake skip it."""
    add_sun(energy=10.0)
    ob = _object(None, 'bare')
    assert _bake(scene).status == {'bare': 'baked'}
    assert ob.material_slots and ob.material_slots[0].material is not None  # the preview's stand-in
    assert _bake(scene).status == {'bare': 'baked'}


def test_mix_bakes_the_scattering_part_at_its_factor(scene):
    add_sun(energy=10.0)
    pure = translucent_material('wax')
    mixed = translucent_material('mixed wax')
    t = mixed.node_tree
    p = t.nodes['Principled BSDF']
    dif = t.nodes.new('ShaderNodeBsdfDiffuse')
    mix = t.nodes.new('ShaderNodeMixShader')
    mix.inputs['Fac'].default_value = 0.25  # a quarter subsurface (second input), the rest diffuse
    t.links.new(dif.outputs[0], mix.inputs[1])
    t.links.new(p.outputs[0], mix.inputs[2])
    t.links.new(mix.outputs[0], t.nodes['Material Output'].inputs['Surface'])
    _object(pure, 'pure')
    _object(mixed, 'mixed')  # in the same place: each object bakes alone, on the same grid
    fr = _bake(scene)
    assert fr.status == {'pure': 'baked', 'mixed': 'baked'}, fr.status
    assert any("weight 0.25" in m for m in fr.messages), fr.messages
    a, b = fr.results['pure']['radiance'], fr.results['mixed']['radiance']
    assert a.max() > 0.0
    # The same sphere and light (the sun is directional): the mixed one is a quarter as bright.
    np.testing.assert_allclose(b, 0.25 * a, rtol=1e-4, atol=1e-6 * float(a.max()))
