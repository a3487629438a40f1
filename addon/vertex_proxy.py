"""Surface per vertex on the evaluated geometry (issue 10): the point attribute 'lucent_radiance' is
written by a Geometry Nodes modifier, never into the user's mesh.

Each object gets
  * a proxy: a mesh object 'Lucent Proxy <object>' linked to no collection (so it is never drawn
    or rendered), whose loose vertices are the bake's sample points (the evaluated vertices, in
    the object's local space, scene units) and which holds the radiance as the POINT FLOAT_COLOR
    attribute 'lucent_radiance';
  * the modifier 'Lucent Radiance', last in the stack, running the shared group GROUP with the
    proxy as its input: it stores the attribute on the geometry that the modifiers above it make.

The group copies by index (Sample Index) when the evaluated geometry has as many points as the
proxy: the bake sampled exactly those vertices, so the copy is exact whatever the stack did to the
topology (Subdivision, Remesh, Geometry Nodes fracture). When the count differs (the topology
changed since the bake and nothing rebaked it), each point takes its nearest proxy point (Sample
Nearest) instead of a value of an unrelated index. Linked duplicates have one modifier and one
proxy each, so each shows its own light even though they share mesh and material.
"""

import bpy
import numpy as np

from . import volume_texture

ATTRIBUTE = 'lucent_radiance'
GROUP = 'Lucent Per Vertex'
MODIFIER = 'Lucent Radiance'
PROXY_PREFIX = 'Lucent Proxy '
KEY_PROXY = 'lucent_proxy'  # the proxy object's custom property: the name of the object it serves


def _socket(sockets, identifier):
    # Nodes with one socket per data type share the name ('Value'): look up by identifier.
    return next(s for s in sockets if s.identifier == identifier)


def group():
    """The shared Geometry Nodes group: Geometry, Proxy (object) -> Geometry with the attribute."""
    g = bpy.data.node_groups.get(GROUP)
    if g is not None and g.bl_idname == 'GeometryNodeTree':
        return g
    g = bpy.data.node_groups.new(GROUP, 'GeometryNodeTree')
    volume_texture.new_socket(g, 'INPUT', 'NodeSocketGeometry', 'Geometry')
    volume_texture.new_socket(g, 'INPUT', 'NodeSocketObject', 'Proxy')
    volume_texture.new_socket(g, 'OUTPUT', 'NodeSocketGeometry', 'Geometry')
    n, link = g.nodes, g.links.new
    gi, go = n.new('NodeGroupInput'), n.new('NodeGroupOutput')
    info = n.new('GeometryNodeObjectInfo')
    info.transform_space = 'ORIGINAL'  # the proxy's points are already in the object's local space
    radiance = n.new('GeometryNodeInputNamedAttribute')
    radiance.data_type = 'FLOAT_COLOR'
    radiance.inputs['Name'].default_value = ATTRIBUTE
    by_index, at_nearest = n.new('GeometryNodeSampleIndex'), n.new('GeometryNodeSampleIndex')
    nearest = n.new('GeometryNodeSampleNearest')
    nearest.domain = 'POINT'
    proxy_size, own_size = n.new('GeometryNodeAttributeDomainSize'), n.new('GeometryNodeAttributeDomainSize')
    same = n.new('FunctionNodeCompare')
    same.data_type, same.operation = 'INT', 'EQUAL'
    switch = n.new('GeometryNodeSwitch')
    switch.input_type = 'RGBA'
    store = n.new('GeometryNodeStoreNamedAttribute')
    store.data_type, store.domain = 'FLOAT_COLOR', 'POINT'
    store.inputs['Name'].default_value = ATTRIBUTE
    link(gi.outputs['Proxy'], info.inputs['Object'])
    proxy = info.outputs['Geometry']
    for s in (by_index, at_nearest):
        s.data_type, s.domain = 'FLOAT_COLOR', 'POINT'
        link(proxy, s.inputs['Geometry'])
        link(_socket(radiance.outputs, 'Attribute_Color'), _socket(s.inputs, 'Value_Color'))
    link(n.new('GeometryNodeInputIndex').outputs['Index'], by_index.inputs['Index'])
    link(proxy, nearest.inputs['Geometry'])
    link(n.new('GeometryNodeInputPosition').outputs['Position'], nearest.inputs['Sample Position'])
    link(nearest.outputs['Index'], at_nearest.inputs['Index'])
    link(proxy, proxy_size.inputs['Geometry'])
    link(gi.outputs['Geometry'], own_size.inputs['Geometry'])
    link(proxy_size.outputs['Point Count'], _socket(same.inputs, 'A_INT'))
    link(own_size.outputs['Point Count'], _socket(same.inputs, 'B_INT'))
    link(same.outputs['Result'], switch.inputs['Switch'])
    link(_socket(at_nearest.outputs, 'Value_Color'), _socket(switch.inputs, 'False_004'))
    link(_socket(by_index.outputs, 'Value_Color'), _socket(switch.inputs, 'True_004'))
    link(gi.outputs['Geometry'], store.inputs['Geometry'])
    link(_socket(switch.outputs, 'Output_004'), _socket(store.inputs, 'Value_Color'))
    link(store.outputs['Geometry'], go.inputs['Geometry'])
    for i, node in enumerate(g.nodes):
        node.location = (200 * (i % 6), -200 * (i // 6))
    return g


def _proxy_input(mod):
    """The identifier of the modifier's Proxy input (Blender keys modifier inputs by identifier)."""
    sockets = mod.node_group.interface.items_tree if hasattr(mod.node_group, 'interface') else mod.node_group.inputs
    return next(s.identifier for s in sockets if s.name == 'Proxy')


def modifier(ob):
    mod = ob.modifiers.get(MODIFIER)
    return mod if mod is not None and mod.type == 'NODES' else None


def proxy(ob):
    """ob's proxy object, or None."""
    mod = modifier(ob)
    if mod is None or mod.node_group is None:
        return None
    return mod.get(_proxy_input(mod))


def _ensure(ob):
    """ob's proxy (made on first use) with the modifier last in ob's stack pointing at it."""
    mod = modifier(ob)
    if mod is None:
        mod = ob.modifiers.new(MODIFIER, 'NODES')
    if mod.node_group is None or mod.node_group.name != GROUP:
        mod.node_group = group()
    if ob.modifiers[-1] != mod:  # the user added modifiers after ours: ours reads their result
        with bpy.context.temp_override(object=ob):
            bpy.ops.object.modifier_move_to_index(modifier=mod.name, index=len(ob.modifiers) - 1)
    key = _proxy_input(mod)
    px = mod.get(key)
    if px is None or px.get(KEY_PROXY) != ob.name:
        px = bpy.data.objects.new(PROXY_PREFIX + ob.name, bpy.data.meshes.new(PROXY_PREFIX + ob.name))
        px[KEY_PROXY] = ob.name
        mod[key] = px
    return px


def write(ob, radiance, points):
    """Replaces ob's proxy with the radiance (N,3) at points (N,3) (ob's local space, scene units);
    both already validated by the caller. Returns the proxy's attribute."""
    px = _ensure(ob)
    me = px.data
    n = len(radiance)
    if len(me.vertices) != n:
        me.clear_geometry()
        me.vertices.add(n)
    me.vertices.foreach_set('co', np.ascontiguousarray(points, np.float32).ravel())
    rgba = np.ones((n, 4), np.float32)
    rgba[:, :3] = radiance
    attr = me.attributes.get(ATTRIBUTE)
    if attr is None or attr.domain != 'POINT' or attr.data_type != 'FLOAT_COLOR':
        if attr is not None:
            me.attributes.remove(attr)
        attr = me.attributes.new(ATTRIBUTE, 'FLOAT_COLOR', 'POINT')
    attr.data.foreach_set('color', rgba.ravel())
    me.update()
    px.update_tag()
    ob.update_tag()  # the modifier's input changed: re-evaluate ob
    return attr


def read(ob):
    """(N,3) float32 of what ob's proxy holds, or None."""
    px = proxy(ob)
    attr = px.data.attributes.get(ATTRIBUTE) if px is not None else None
    if attr is None:
        return None
    buf = np.empty(len(px.data.vertices) * 4, np.float32)
    attr.data.foreach_get('color', buf)
    return buf.reshape(-1, 4)[:, :3].copy()


def remove(ob):
    """Removes ob's modifier and proxy (the user's mesh was never touched)."""
    px = proxy(ob)
    mod = modifier(ob)
    if mod is not None:
        ob.modifiers.remove(mod)
    if px is not None and px.get(KEY_PROXY) == ob.name:
        me = px.data
        bpy.data.objects.remove(px)
        if me is not None and me.users == 0:
            bpy.data.meshes.remove(me)
