"""Blender-side field evaluation for the medium sources (media.py) and the demo: a Geometry Nodes
field group evaluated at given points, point attributes read as arrays, and the marble-vein field
that the demo and the Cycles reference (bench/fidelity/hetero_scenes.py) share. No sibling imports,
so the benchmarks can load this file on its own."""

import bpy
import numpy as np

FIELD_ATTRIBUTE = 'lucent_field'


class MediaError(ValueError):
    """A medium source cannot be used as set up: a message for the user."""


def read_attribute(attr, n):
    """(values (n,) or (n,3) float32, channels) of a point attribute."""
    if attr.data_type == 'FLOAT':
        v = np.empty(n, np.float32)
        attr.data.foreach_get('value', v)
        return v, 1
    if attr.data_type in ('FLOAT_COLOR', 'BYTE_COLOR'):
        v = np.empty(n * 4, np.float32)
        attr.data.foreach_get('color', v)
        return np.ascontiguousarray(v.reshape(-1, 4)[:, :3]), 3
    if attr.data_type == 'FLOAT_VECTOR':
        v = np.empty(n * 3, np.float32)
        attr.data.foreach_get('vector', v)
        return v.reshape(-1, 3), 3
    if attr.data_type in ('INT', 'BOOLEAN', 'INT8'):
        v = np.empty(n, np.int32 if attr.data_type != 'BOOLEAN' else bool)
        attr.data.foreach_get('value', v)
        return v.astype(np.float32), 1
    raise MediaError(f"attribute '{attr.name}' has type {attr.data_type}; use a float, colour or vector attribute")


def _field_tree(user_group, channels):
    """A wrapper Geometry Nodes tree: Geometry -> Store Named Attribute(lucent_field, POINT,
    value = the user group's first non-geometry output) -> Geometry."""
    tree = bpy.data.node_groups.new('.lucent_field_eval', 'GeometryNodeTree')
    tree.inputs.new('NodeSocketGeometry', 'Geometry')
    tree.outputs.new('NodeSocketGeometry', 'Geometry')
    gin = tree.nodes.new('NodeGroupInput')
    gout = tree.nodes.new('NodeGroupOutput')
    grp = tree.nodes.new('GeometryNodeGroup')
    grp.node_tree = user_group
    store = tree.nodes.new('GeometryNodeStoreNamedAttribute')
    store.data_type = 'FLOAT' if channels == 1 else 'FLOAT_VECTOR'
    store.domain = 'POINT'
    store.inputs['Name'].default_value = FIELD_ATTRIBUTE
    want = 'VALUE' if channels == 1 else 'VECTOR'
    value_in = next(s for s in store.inputs if s.name == 'Value' and s.type == want and s.enabled)
    out = next(s for s in grp.outputs if s.type != 'GEOMETRY')
    tree.links.new(gin.outputs[0], store.inputs['Geometry'])
    tree.links.new(out, value_in)
    tree.links.new(store.outputs['Geometry'], gout.inputs[0])
    return tree


def evaluate_field(user_group, points):
    """Evaluates a Geometry Nodes field group at points (N,3) (Position = these points): returns
    (values (N,) or (N,3) float32, channels). Builds a temporary point mesh and object with a
    Geometry Nodes modifier, evaluates it in a private view layer depsgraph, then removes them."""
    _check_group(user_group)
    pts = np.ascontiguousarray(points, np.float32).reshape(-1, 3)
    me = bpy.data.meshes.new('.lucent_field_points')
    me.vertices.add(len(pts))
    me.vertices.foreach_set('co', pts.ravel())
    me.update()
    return _evaluate(user_group, me)


def evaluate_field_on_mesh(user_group, mesh):
    """Evaluates a field group on a copy of mesh (its vertices, with its UV maps and attributes, so
    a group may read them by name): (values per vertex (V,) or (V,3) float32, channels). Values on
    faces or corners (a UV map) reach the vertices as Geometry Nodes interpolates them (the mean of
    the corners)."""
    _check_group(user_group)
    return _evaluate(user_group, mesh.copy())


def _check_group(user_group):
    if user_group is None or user_group.bl_idname != 'GeometryNodeTree':
        raise MediaError("the Geometry Nodes Field source needs a Geometry Nodes group")
    if not [s for s in user_group.outputs if s.bl_socket_idname != 'NodeSocketGeometry']:
        raise MediaError(f"node group '{user_group.name}' has no field output (add a Float output named Density)")


def _evaluate(user_group, me):
    """The field of user_group stored on every vertex of me (a mesh this call owns and removes)."""
    outs = [s for s in user_group.outputs if s.bl_socket_idname != 'NodeSocketGeometry']
    channels = 1 if outs[0].bl_socket_idname in ('NodeSocketFloat', 'NodeSocketFloatFactor', 'NodeSocketInt') else 3
    n = len(me.vertices)
    ob = bpy.data.objects.new('.lucent_field_points', me)
    scene = bpy.context.scene
    scene.collection.objects.link(ob)
    tree = _field_tree(user_group, channels)
    try:
        mod = ob.modifiers.new('Lucent Field', 'NODES')
        mod.node_group = tree
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        oe = ob.evaluated_get(dg)
        em = oe.to_mesh()
        try:
            attr = em.attributes.get(FIELD_ATTRIBUTE)
            if attr is None or len(em.vertices) != n:
                raise MediaError(f"node group '{user_group.name}' did not produce a value per point "
                                 f"(it must not change the geometry)")
            vals, _ = read_attribute(attr, n)
        finally:
            oe.to_mesh_clear()
    finally:
        bpy.data.objects.remove(ob)
        bpy.data.meshes.remove(me)
        bpy.data.node_groups.remove(tree)
    if not np.isfinite(vals).all():
        raise MediaError(f"node group '{user_group.name}' produced NaN or infinite values")
    return vals, channels


# ---------------------------------------------------------------------------------------------
# Demo and reference helpers: a marble-vein field shared by the demo and the Cycles reference.

def marble_field_group(name="Lucent Marble Veins", scale=2.0, distortion=6.0, low=0.3, high=3.0):
    """A Geometry Nodes field group: Position -> Wave Texture (bands along X, distorted) -> Map
    Range [0,1] -> [low, high] -> Density. marble_shader_nodes() builds the same chain in a shader."""
    tree = bpy.data.node_groups.get(name)
    if tree is not None:
        return tree
    tree = bpy.data.node_groups.new(name, 'GeometryNodeTree')
    tree.outputs.new('NodeSocketFloat', 'Density')
    pos = tree.nodes.new('GeometryNodeInputPosition')
    wave = tree.nodes.new('ShaderNodeTexWave')
    _set_wave(wave, scale, distortion)
    rng = tree.nodes.new('ShaderNodeMapRange')
    rng.inputs['To Min'].default_value = low
    rng.inputs['To Max'].default_value = high
    out = tree.nodes.new('NodeGroupOutput')
    tree.links.new(pos.outputs['Position'], wave.inputs['Vector'])
    tree.links.new(wave.outputs['Fac'], rng.inputs['Value'])
    tree.links.new(rng.outputs['Result'], out.inputs['Density'])
    return tree


def _set_wave(wave, scale, distortion):
    wave.wave_type = 'BANDS'
    wave.bands_direction = 'X'
    wave.wave_profile = 'SIN'
    wave.inputs['Scale'].default_value = scale
    wave.inputs['Distortion'].default_value = distortion
    wave.inputs['Detail'].default_value = 2.0


def marble_shader_nodes(tree, coord_socket, scale=2.0, distortion=6.0, low=0.3, high=3.0):
    """The same chain in a shader tree from coord_socket (Texture Coordinate > Object): returns the
    Map Range 'Result' socket (the density multiplier)."""
    wave = tree.nodes.new('ShaderNodeTexWave')
    _set_wave(wave, scale, distortion)
    rng = tree.nodes.new('ShaderNodeMapRange')
    rng.inputs['To Min'].default_value = low
    rng.inputs['To Max'].default_value = high
    tree.links.new(coord_socket, wave.inputs['Vector'])
    tree.links.new(wave.outputs['Fac'], rng.inputs['Value'])
    return rng.outputs['Result']


def setup_marble_demo(ob):
    """For `make demo`: gives ob (e.g. the demo Suzanne, deformed by an armature or a Simple Deform
    bend) a marble-vein Geometry Nodes field as its medium source. Returns the field group."""
    group = marble_field_group()
    ob.lucent.enabled = True
    ob.lucent.medium_source = 'FIELD'
    ob.lucent.medium_field = group
    return group
