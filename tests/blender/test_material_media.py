"""The medium comes from the material as the artist built it (issue 12; docs/media.md): opaque
materials are skipped with a message naming the object and the material, a Mix of an opaque and a
scattering shader bakes the scattering part at its factor, and textured subsurface inputs are
evaluated into the per-voxel medium."""

import bpy
import pytest
import numpy as np

from conftest import add_sphere, add_sun, bare_material, translucent_material


def _material(name, kind):
    """A material whose Surface is a single shader node of bl_idname kind; returns (material, node)."""
    m, out = bare_material(name)
    node = m.node_tree.nodes.new(kind)
    m.node_tree.links.new(node.outputs[0], out.inputs['Surface'])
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
    # No nodes (Cycles renders its diffuse colour). Enabling Lucent installs the preview, which
    # gives a material nodes, so this one is put in the slot afterwards.
    e = _object(None, 'E')
    e.material_slots[0].material = bpy.data.materials.new('legacy')
    assert not e.material_slots[0].material.use_nodes
    fr = _bake(scene)
    assert fr.status == {'A': 'skipped', 'B': 'skipped', 'C': 'skipped', 'D': 'baked', 'E': 'skipped'}, fr.status
    text = ' | '.join(fr.messages)
    for name, mat, what in (('A', 'chalk', "Diffuse BSDF"), ('B', 'lamp', "Emission"),
                            ('C', 'plastic', "no subsurface"), ('E', 'legacy', "does not use nodes")):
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


# ---------------------------------------------------------------------------------------------
# Textured subsurface inputs (shader_fields.py, material_field.py)

def _textured_wax(name='marble', wave_scale=3.0):
    """A Principled BSDF (subsurface 1) whose Subsurface Color is Object coordinates -> Mapping ->
    Wave -> Color Ramp, multiplied by a Noise on (unlinked, hence Generated) coordinates. Returns
    (material, the node that feeds Subsurface Color's output socket, the wave node)."""
    m = translucent_material(name, radius=(0.05, 0.03, 0.02))
    t = m.node_tree
    p = t.nodes['Principled BSDF']
    coord = t.nodes.new('ShaderNodeTexCoord')
    mapping = t.nodes.new('ShaderNodeMapping')
    mapping.inputs['Rotation'].default_value = (0.3, 0.2, 0.7)
    mapping.inputs['Scale'].default_value = (1.5, 0.7, 1.0)
    mapping.inputs['Location'].default_value = (0.1, 0.2, 0.3)
    wave = t.nodes.new('ShaderNodeTexWave')
    wave.inputs['Scale'].default_value = wave_scale
    wave.inputs['Distortion'].default_value = 4.0
    wave.inputs['Detail'].default_value = 3.0
    ramp = t.nodes.new('ShaderNodeValToRGB')
    ramp.color_ramp.elements[0].color = (0.9, 0.2, 0.1, 1.0)
    ramp.color_ramp.elements.new(0.4).color = (0.1, 0.6, 0.3, 1.0)
    noise = t.nodes.new('ShaderNodeTexNoise')
    noise.inputs['Scale'].default_value = 4.0
    mix = t.nodes.new('ShaderNodeMix')
    mix.data_type, mix.blend_type = 'RGBA', 'MULTIPLY'
    mix.inputs['Factor'].default_value = 0.6
    t.links.new(coord.outputs['Object'], mapping.inputs['Vector'])
    t.links.new(mapping.outputs['Vector'], wave.inputs['Vector'])
    t.links.new(wave.outputs['Fac'], ramp.inputs['Fac'])
    t.links.new(ramp.outputs['Color'], mix.inputs['A_Color'] if 'A_Color' in mix.inputs else mix.inputs[6])
    t.links.new(noise.outputs['Color'], mix.inputs[7])
    t.links.new(mix.outputs[2], p.inputs['Subsurface Color'])
    return m, mix.outputs[2], wave


def _cycles_emission(scene, ob, m, colour_socket, size=64):
    """Cycles' value of colour_socket at the pixel centres of an orthographic top view of the 2x2
    plane ob, rendered as emission (one sample, a 0.01 px box filter: the sample sits at the pixel
    centre). Returns (colours (size^2,3), object-space points (size^2,3))."""
    import os
    import tempfile
    t = m.node_tree
    em = t.nodes.new('ShaderNodeEmission')
    out = t.nodes['Material Output']
    shader = out.inputs['Surface'].links[0].from_socket
    t.links.new(colour_socket, em.inputs['Color'])
    t.links.new(em.outputs[0], out.inputs['Surface'])
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type, cam.data.ortho_scale, cam.location = 'ORTHO', 2.0, (0.0, 0.0, 3.0)
    r = scene.render
    r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage = 'CYCLES', size, size, 100
    c = scene.cycles
    c.samples, c.pixel_filter_type, c.filter_width, c.max_bounces, c.use_denoising = 1, 'BOX', 0.01, 0, False
    scene.world = None
    scene.view_settings.view_transform = 'Standard'
    r.image_settings.file_format, r.image_settings.color_depth = 'OPEN_EXR', '32'
    path = os.path.join(tempfile.mkdtemp(prefix='lucent_cycles_'), 'emission.exr')
    r.filepath = path
    try:
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(path)
        px = np.array(img.pixels[:], np.float32).reshape(size, size, 4)[:, :, :3]  # rows: y from the bottom
        bpy.data.images.remove(img)
    finally:
        if os.path.exists(path):
            os.remove(path)
        t.links.new(shader, out.inputs['Surface'])
        t.nodes.remove(em)
    u = (np.arange(size) + 0.5) / size
    U, V = np.meshgrid(u, u)
    pts = np.stack([2 * U - 1, 2 * V - 1, np.zeros_like(U)], -1).reshape(-1, 3).astype(np.float32)
    return px.reshape(-1, 3), pts


def test_textured_input_is_what_cycles_evaluates(scene):
    """The claim shader_fields.py rests on: the Geometry Nodes rebuild of a shader sub-tree gives
    Cycles' value at the same point (Object and Generated coordinates, Mapping, Wave, Color Ramp,
    Mix, Noise)."""
    from lucent import shader_fields
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    ob = bpy.context.active_object
    m, colour, _ = _textured_wax()
    ob.data.materials.append(m)
    cycles, pts = _cycles_emission(scene, ob, m, colour)
    vals, notes = shader_fields.evaluate_inputs('PRINCIPLED', m.node_tree.nodes['Principled BSDF'], ob.data, pts,
                                                "material 'marble'")
    assert notes == []
    ours = vals['Subsurface Color']
    assert cycles.std(0).min() > 0.1  # a textured field, not a constant
    d = np.abs(ours - cycles)
    # Measured: mean 1.7e-4, max 7.8e-4 (the 0.01 px filter still moves the sample a little).
    assert d.mean() < 1e-3 and d.max() < 5e-3, (d.mean(), d.max())


def _bake_sphere(scene, m, resolution=24):
    from lucent import bridge, gather
    ob = bpy.data.objects.get('marble') or _object(m, 'marble')
    dg = bpy.context.evaluated_depsgraph_get()
    settings = gather.bake_settings(scene, ob).replace(resolution=resolution, return_volume=True)
    job = gather.gather_object(ob, scene, dg, settings=settings)
    return job, bridge.bake(job, settings)


def test_texture_change_changes_the_bake(scene):
    """A textured Subsurface Color is baked at colour levels (docs/media.md, "Textured colour"): the
    radiance varies over the surface and inside with the texture, and a texture edit re-bakes."""
    from lucent import material_field
    add_sun(energy=10.0)
    m, _, wave = _textured_wax()
    job, res = _bake_sphere(scene, m)
    assert job.medium is not None and job.medium.kind == 'REST_FIELD'
    assert any("Subsurface Color evaluated from textures" in n and "levels" in n for n in job.notes), job.notes
    cl = job.colour_levels
    assert cl is not None and len(cl['media']) == material_field.LEVELS and cl['grid'].std() > 0.02
    assert res['times']['total_ms'] > 0
    mask = res['grid'].solid | res['grid'].surface
    vol = res['volume'][mask]
    assert np.isfinite(vol).all() and vol.std() > 0.02 * vol.mean()
    wave.inputs['Scale'].default_value = 7.0
    job2, res2 = _bake_sphere(scene, m)
    assert job2.hash != job.hash  # the live preview re-bakes a texture edit
    assert np.abs(job2.colour_levels['grid'] - cl['grid']).max() > 0.05
    assert np.abs(res2['radiance'] - res['radiance']).max() > 1e-3 * res['radiance'].max()
    assert np.abs(res2['volume'][mask] - vol).max() > 1e-3 * vol.max()


def test_unsupported_node_gives_its_message(scene):
    add_sun(energy=10.0)
    m = translucent_material('skin')
    t = m.node_tree
    p = t.nodes['Principled BSDF']
    hsv = t.nodes.new('ShaderNodeHueSaturation')  # no Geometry Nodes counterpart in 3.4
    noise = t.nodes.new('ShaderNodeTexNoise')
    t.links.new(noise.outputs['Color'], hsv.inputs['Color'])
    t.links.new(hsv.outputs['Color'], p.inputs['Subsurface Color'])
    coord = t.nodes.new('ShaderNodeTexCoord')
    noise2 = t.nodes.new('ShaderNodeTexNoise')
    t.links.new(coord.outputs['Camera'], noise2.inputs['Vector'])
    t.links.new(noise2.outputs['Fac'], p.inputs['Subsurface Radius'])
    job, res = _bake_sphere(scene, m)
    text = ' | '.join(job.notes)
    assert (f"node '{hsv.name}' ({hsv.bl_label}) is not evaluated; 'Principled BSDF' > Subsurface Color takes its "
            f"unlinked value") in text, text
    assert (f"node '{coord.name}' (Texture Coordinate) (Camera coordinates) is not evaluated; '{noise2.name}' > "
            f"Vector takes its unlinked value") in text, text
    assert np.isfinite(res['radiance']).all()


def test_image_texture_by_uv_is_evaluated_on_the_surface(scene):
    """A skin's Subsurface Color from an Image Texture by UV (its default coordinates): evaluated at
    the vertices through the UV map and carried inward (a VERTEX_FIELD); another image re-bakes."""
    add_sun(energy=10.0)

    def image(name, left, right):
        img = bpy.data.images.new(name, 8, 8, float_buffer=True)
        px = np.zeros((8, 8, 4), np.float32)
        px[:, :4] = left
        px[:, 4:] = right
        img.pixels[:] = px.ravel()
        return img
    m = translucent_material('skin')
    t = m.node_tree
    tex = t.nodes.new('ShaderNodeTexImage')
    tex.image = image('freckles', (0.9, 0.6, 0.5, 1.0), (0.3, 0.1, 0.1, 1.0))
    tex.interpolation = 'Closest'
    t.links.new(tex.outputs['Color'], t.nodes['Principled BSDF'].inputs['Subsurface Color'])
    job, res = _bake_sphere(scene, m)
    assert job.medium is not None and job.medium.kind == 'VERTEX_FIELD', job.notes
    assert any("evaluated from textures at the" in n for n in job.notes), job.notes
    ob = bpy.data.objects['marble']
    uv = np.empty(len(ob.data.loops) * 2, np.float32)
    ob.data.uv_layers.active.data.foreach_get('uv', uv)
    vi = np.empty(len(ob.data.loops), np.int32)
    ob.data.loops.foreach_get('vertex_index', vi)
    u = np.zeros(len(ob.data.vertices))
    np.add.at(u, vi, uv[0::2])
    u /= np.bincount(vi, minlength=len(u))
    r = job.colour_levels['vertex'][:, 0]  # each vertex's colour (linear: the image is float)
    left, right = r[u < 0.4], r[u > 0.6]
    np.testing.assert_allclose(left, 0.9, atol=1e-4)
    np.testing.assert_allclose(right, 0.3, atol=1e-4)
    tex.image = image('freckles2', (0.3, 0.1, 0.1, 1.0), (0.9, 0.6, 0.5, 1.0))
    job2, res2 = _bake_sphere(scene, m)
    assert job2.hash != job.hash
    r2 = job2.colour_levels['vertex'][:, 0]
    assert (r2[u < 0.4].mean() - r2[u > 0.6].mean()) * (left.mean() - right.mean()) < 0.0  # the sides swap
    assert np.abs(res2['radiance'] - res['radiance']).max() > 1e-3 * res['radiance'].max()


def test_each_point_shows_the_homogeneous_bake_of_its_own_colour(scene):
    """Cycles' walk keeps the Subsurface Color of the point it starts from, so a point of colour c
    shows the homogeneous material of colour c: two image halves of two colours bake, on each half,
    what the untextured material of that half's colour bakes (the levels span exactly the two)."""
    add_sun(energy=10.0)
    colours = ((0.9, 0.6, 0.5), (0.4, 0.25, 0.2))
    img = bpy.data.images.new('halves', 8, 8, float_buffer=True)
    px = np.ones((8, 8, 4), np.float32)
    px[:, :4, :3], px[:, 4:, :3] = colours
    img.pixels[:] = px.ravel()
    m = translucent_material('skin')
    t = m.node_tree
    tex = t.nodes.new('ShaderNodeTexImage')
    tex.image, tex.interpolation = img, 'Closest'
    t.links.new(tex.outputs['Color'], t.nodes['Principled BSDF'].inputs['Subsurface Color'])
    job, res = _bake_sphere(scene, m)
    cl = job.colour_levels
    np.testing.assert_allclose(cl['levels'][0], colours[1], atol=1e-4)
    np.testing.assert_allclose(cl['levels'][-1], colours[0], atol=1e-4)
    for colour in colours:
        t.links.remove(t.nodes['Principled BSDF'].inputs['Subsurface Color'].links[0])
        t.nodes['Principled BSDF'].inputs['Subsurface Color'].default_value = colour + (1.0,)
        flat_job, flat = _bake_sphere(scene, m)
        assert flat_job.colour_levels is None and flat_job.medium is None
        here = np.all(np.abs(cl['vertex'] - colour) < 1e-4, axis=1)
        assert here.sum() > 10
        np.testing.assert_allclose(res['radiance'][here], flat['radiance'][here], rtol=1e-3, atol=1e-6)
        t.links.new(tex.outputs['Color'], t.nodes['Principled BSDF'].inputs['Subsurface Color'])


# ---------------------------------------------------------------------------------------------
# Volume shaders as media

def _volume_material(name='fog', textured=False):
    """Principled Volume on the Volume output, Surface unlinked; textured: Density from Noise (Object
    coordinates) -> Color Ramp (veins: 0.2 .. 6)."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    t = m.node_tree
    t.nodes.remove(t.nodes['Principled BSDF'])
    out = t.nodes['Material Output']
    pv = t.nodes.new('ShaderNodeVolumePrincipled')
    pv.inputs['Density'].default_value = 40.0
    pv.inputs['Color'].default_value = (0.9, 0.7, 0.5, 1.0)
    pv.inputs['Anisotropy'].default_value = 0.2
    t.links.new(pv.outputs['Volume'], out.inputs['Volume'])
    noise = None
    if textured:
        coord = t.nodes.new('ShaderNodeTexCoord')
        noise = t.nodes.new('ShaderNodeTexNoise')
        noise.inputs['Scale'].default_value = 30.0
        ramp = t.nodes.new('ShaderNodeValToRGB')
        ramp.color_ramp.elements[0].position, ramp.color_ramp.elements[0].color = 0.4, (0.005, 0.005, 0.005, 1)
        ramp.color_ramp.elements[1].position, ramp.color_ramp.elements[1].color = 0.6, (0.15, 0.15, 0.15, 1)
        math = t.nodes.new('ShaderNodeMath')
        math.operation, math.inputs[1].default_value = 'MULTIPLY', 400.0
        t.links.new(coord.outputs['Object'], noise.inputs['Vector'])
        t.links.new(noise.outputs['Fac'], ramp.inputs['Fac'])
        t.links.new(ramp.outputs['Color'], math.inputs[0])
        t.links.new(math.outputs[0], pv.inputs['Density'])
    return m, pv, noise


@pytest.mark.parametrize('model', ['PAPER', 'DIFFUSION'])
def test_volume_shader_is_the_medium(scene, model):
    """Cycles' conversion; under the diffusion model each albedo becomes the one whose diffusion
    decays at the transport rate (docs/model.md, "Volume media"), sigma_t, g and ior kept."""
    from lucent import contract, materials
    add_sun(energy=10.0)
    scene.lucent.model = model
    m, pv, _ = _volume_material()
    job, res = _bake_sphere(scene, m)
    expected, _ = materials.volume_medium({'kind': 'PRINCIPLED_VOLUME', 'name': pv.name,
                                           'inputs': {'Density': 40.0, 'Color': (0.9, 0.7, 0.5),
                                                      'Absorption Color': (0.0, 0.0, 0.0), 'Anisotropy': 0.2}})
    np.testing.assert_allclose(expected['albedo'], (0.9, 0.7, 0.5), rtol=1e-6)
    if model == 'DIFFUSION':
        expected = materials.diffusion_volume_medium(expected, contract.WALK_CAP_FLOOR)
        assert all(a > b for a, b in zip(expected['albedo'], (0.9, 0.7, 0.5)))
    med = job.media[0]
    np.testing.assert_allclose(med['sigma_t'], expected['sigma_t'], rtol=1e-6)
    np.testing.assert_allclose(med['albedo'], expected['albedo'], rtol=1e-6)
    assert med['anisotropy'] == pytest.approx(0.2) and med['ior'] == 1.0
    assert not any('default medium' in n for n in job.notes), job.notes
    assert res['radiance'].max() > 0.0


def test_volume_behind_an_opaque_surface_is_skipped(scene):
    add_sun(energy=10.0)
    m, _, _ = _volume_material()
    t = m.node_tree
    dif = t.nodes.new('ShaderNodeBsdfDiffuse')
    t.links.new(dif.outputs[0], t.nodes['Material Output'].inputs['Surface'])
    _object(m, 'A')
    fr = _bake(scene)
    assert fr.status == {'A': 'skipped'}
    assert any("its Volume is behind a surface that does not let light in" in msg for msg in fr.messages), \
        fr.messages


def test_volume_behind_glass_or_transparent_surface(scene):
    """A volume under a Glass BSDF bakes with the glass's IOR at its boundary; under a Transparent
    BSDF with ior 1."""
    add_sun(energy=10.0)
    for kind, ior in (('ShaderNodeBsdfGlass', 1.33), ('ShaderNodeBsdfTransparent', 1.0)):
        m, _, _ = _volume_material(f'jelly {kind}')
        t = m.node_tree
        surface = t.nodes.new(kind)
        if 'IOR' in surface.inputs:
            surface.inputs['IOR'].default_value = ior
        t.links.new(surface.outputs[0], t.nodes['Material Output'].inputs['Surface'])
        ob = bpy.data.objects.get('marble')
        if ob is not None:
            bpy.data.objects.remove(ob)
        job, res = _bake_sphere(scene, m)
        assert job.media[0]['ior'] == pytest.approx(ior) and job.media[0]['sigma_t'][0] > 0.0, job.media
        assert res['radiance'].max() > 0.0


def test_textured_volume_density_changes_the_bake(scene):
    add_sun(energy=10.0)
    m, _, noise = _volume_material('veins', textured=True)
    job, res = _bake_sphere(scene, m)
    assert job.medium is not None and job.medium.kind == 'REST_FIELD', job.notes
    mask = res['grid'].solid | res['grid'].surface
    inside = res['density'][mask]
    assert inside.std() > 0.2 * inside.mean()  # veins
    assert np.allclose(inside[:, 0], inside[:, 2])  # a density texture scales every channel alike
    noise.inputs['Scale'].default_value = 12.0
    job2, res2 = _bake_sphere(scene, m)
    assert job2.hash != job.hash
    assert np.abs(res2['density'][mask] - inside).max() > 0.1 * inside.mean()


def _through_volume(scene, inputs, size=8):
    """Cycles' mean pixel of a white emitter seen through a 1 m cube of Principled Volume (inputs),
    orthographic, no bounces."""
    import os
    import tempfile
    for o in list(scene.objects):
        bpy.data.objects.remove(o)
    m, pv, _ = _volume_material('smoke')
    for k, v in inputs.items():
        pv.inputs[k].default_value = v
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    bpy.context.active_object.data.materials.append(m)
    bpy.ops.mesh.primitive_plane_add(size=0.5, location=(0.0, 0.0, -1.5))
    glow, _ = _material('glow', 'ShaderNodeEmission')
    bpy.context.active_object.data.materials.append(glow)
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type, cam.data.ortho_scale, cam.location = 'ORTHO', 0.3, (0.0, 0.0, 3.0)
    r, c = scene.render, scene.cycles
    r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage = 'CYCLES', size, size, 100
    c.samples, c.max_bounces, c.volume_bounces, c.use_denoising = 16, 0, 0, False
    scene.world = None
    r.image_settings.file_format, r.image_settings.color_depth = 'OPEN_EXR', '32'
    r.filepath = os.path.join(tempfile.mkdtemp(prefix='lucent_cycles_'), 'smoke.exr')
    try:
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(r.filepath)
        px = np.array(img.pixels[:], np.float64).reshape(-1, 4)[:, :3]
        bpy.data.images.remove(img)
    finally:
        if os.path.exists(r.filepath):
            os.remove(r.filepath)
    return px.mean(0), pv.name


def test_volume_extinction_is_what_cycles_attenuates(scene):
    """Cycles' transmittance through 1 m of Principled Volume is exp(-sigma_t) with
    materials.volume_medium's sigma_t. Pure absorption (black Color) checks the absorption term,
    with the square root Cycles takes of the Absorption Color: measured equal to 1e-6 in sigma_t.
    With a scattering Color, light from the emitter scattered into the camera ray (direct light at
    the first event, which no bounce limit removes) brightens the pixels by about 1 %."""
    from lucent import materials
    for inputs, rtol in (({'Density': 0.8, 'Color': (0.0, 0.0, 0.0, 1.0), 'Absorption Color': (0.25, 0.5, 0.04, 1.0)},
                          1e-4),
                         ({'Density': 0.8, 'Color': (0.3, 0.1, 0.0, 1.0), 'Absorption Color': (0.0, 0.0, 0.0, 1.0)},
                          0.03)):
        pixel, name = _through_volume(scene, inputs)
        med, _ = materials.volume_medium({'kind': 'PRINCIPLED_VOLUME', 'name': name, 'inputs': inputs})
        np.testing.assert_allclose(-np.log(pixel), med['sigma_t'], rtol=rtol)  # 1 m of path, unit scale 1


def test_a_failing_rebuild_falls_back_and_cleans_up(scene, monkeypatch):
    """Whatever goes wrong while an input is rebuilt (here: a node the rebuild cannot create), the
    input takes its unlinked value with a note, the bake goes on, and no temporary group is left."""
    from lucent import media, shader_fields
    add_sun(energy=10.0)
    m, _, _ = _textured_wax()
    media.clear_cache()  # the same material's lattice may be cached by an earlier test
    temporary = lambda: {g.name for g in bpy.data.node_groups if g.name.startswith('.lucent')}  # noqa: E731
    assert temporary() == set()

    def broken(self, n, sock):
        raise RuntimeError("no such node here")
    monkeypatch.setattr(shader_fields._Translator, '_output', broken)
    job, res = _bake_sphere(scene, m)
    assert any("Subsurface Color could not be evaluated (RuntimeError: no such node here)" in n for n in job.notes), \
        job.notes
    assert temporary() == set()
    assert np.isfinite(res['radiance']).all()


def test_per_pixel_frames_sample_no_points_and_keep_their_grid(scene):
    """Per pixel the write-back reads the radiance grid alone, so the frame asks the engine for no
    sample points (pipeline.gather_frame): the result has none, its grid is the one a bake with the
    points gives, and a textured colour (several colour levels, bridge._bake_levels) combines its
    grid without them. Per vertex the points are still every evaluated vertex."""
    from lucent import bridge, gather, pipeline
    add_sun(energy=10.0)
    m, _, _ = _textured_wax()
    ob = _object(m, 'marble')
    scene.lucent.surface = 'PIXEL'
    scene.lucent.preset = 'DRAFT'
    if not pipeline.per_pixel(scene):
        pytest.skip('the engine module has no grid texture functions')
    fr = _bake(scene)
    assert fr.status == {'marble': 'baked'}, (fr.status, fr.messages)
    res = fr.results['marble']
    assert res['radiance'].shape[0] == 0 and res['volume'].ndim == 4
    # The same frame's job with the points: the grid is the same to the bit.
    dg = bpy.context.evaluated_depsgraph_get()
    settings = gather.bake_settings(scene, ob).replace(return_volume=True)
    job = gather.gather_object(ob, scene, dg, settings=settings)
    assert job.colour_levels is not None and len(job.points) == len(ob.data.vertices)
    full = bridge.bake(job, settings)
    assert full['radiance'].shape[0] == len(job.points)
    np.testing.assert_array_equal(full['volume'], res['volume'])
    scene.lucent.surface = 'VERTEX'
    fr = _bake(scene)
    assert fr.results['marble']['radiance'].shape[0] == len(ob.data.vertices)
