"""Engine results -> Blender data: the point attribute and the preview node group.

  * write_radiance: the POINT-domain FLOAT_COLOR attribute 'lucent_radiance' on the object's
    evaluated geometry (a Geometry Nodes modifier copies it from a per-object proxy:
    vertex_proxy.py), linear, in the units of an Emission shader of strength 1. The user's mesh is
    never written. Called only after every object of the frame baked, so a failed or cancelled
    bake writes nothing.
  * preview_enable / preview_disable: a 'Lucent Preview' group node (the material's shader plus
    Lucent's light as emission: per pixel from the radiance grid, surface 'PIXEL', volume_texture.py's
    group, or from the attribute, surface 'VERTEX') on Lucent's own Material Outputs, one per engine
    that shows it (material_outputs.py). Disabling removes them: the material is left as it was.
"""

import bpy
import numpy as np

from . import material_outputs, preview_sequence, vertex_proxy, volume_texture

ATTRIBUTE = vertex_proxy.ATTRIBUTE
GROUP = 'Lucent Preview'
NODE_NAME = material_outputs.NODE_NAME
KEY_ADDED_MATERIAL = 'lucent_added_material'


class WritebackError(ValueError):
    """The result does not fit the evaluated mesh (a changed vertex count): nothing was written."""


def evaluated_positions(ob, depsgraph=None):
    """(V,3) float32 local positions (scene units) of ob's evaluated vertices."""
    ob_eval = ob.evaluated_get(depsgraph or bpy.context.evaluated_depsgraph_get())
    me = ob_eval.to_mesh()
    try:
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get('co', co)
    finally:
        ob_eval.to_mesh_clear()
    return co.reshape(-1, 3)


def write_radiance(ob, radiance, depsgraph=None):
    """radiance: (N,3) or (N,4) float at ob's N evaluated vertices (what gather samples). Replaces
    ob's proxy (vertex_proxy.py); ob's mesh is not touched. Raises WritebackError, writing nothing,
    when N is not the evaluated vertex count or a value is not finite."""
    r = np.asarray(radiance, dtype=np.float32)
    points = evaluated_positions(ob, depsgraph)
    n = len(points)
    if r.ndim != 2 or r.shape[0] != n or r.shape[1] not in (3, 4):
        raise WritebackError(f"'{ob.name}' evaluates to {n} vertices but the result has shape {r.shape}; "
                             f"not written")
    if not np.isfinite(r).all():
        raise WritebackError(f"the bake of '{ob.name}' returned non-finite values; not written")
    return vertex_proxy.write(ob, np.maximum(r[:, :3], 0.0), points)


def read_radiance(ob):
    """(N,3) float32 of what ob's proxy holds, or None."""
    return vertex_proxy.read(ob)


def remove_radiance(ob):
    vertex_proxy.remove(ob)


# ---------------------------------------------------------------------------------------------
# Preview node group

def preview_group():
    """The shared 'Lucent Preview' node group: Shader in -> Shader + Emission(attribute * Strength)."""
    g = bpy.data.node_groups.get(GROUP)
    if g is not None and g.bl_idname == 'ShaderNodeTree':
        return g
    g = bpy.data.node_groups.new(GROUP, 'ShaderNodeTree')
    volume_texture.new_socket(g, 'INPUT', 'NodeSocketShader', 'Shader')
    s = volume_texture.new_socket(g, 'INPUT', 'NodeSocketFloat', 'Strength')
    s.default_value = 1.0
    s.min_value = 0.0
    volume_texture.new_socket(g, 'OUTPUT', 'NodeSocketShader', 'Shader')
    n = g.nodes
    gi = n.new('NodeGroupInput')
    gi.location = (-500, 0)
    go = n.new('NodeGroupOutput')
    go.location = (300, 0)
    attr = n.new('ShaderNodeAttribute')
    attr.attribute_type = 'GEOMETRY'
    attr.attribute_name = ATTRIBUTE
    attr.location = (-300, -150)
    em = n.new('ShaderNodeEmission')
    em.location = (-100, -150)
    add = n.new('ShaderNodeAddShader')
    add.location = (100, 0)
    g.links.new(attr.outputs['Color'], em.inputs['Color'])
    g.links.new(gi.outputs['Strength'], em.inputs['Strength'])
    g.links.new(gi.outputs['Shader'], add.inputs[0])
    g.links.new(em.outputs['Emission'], add.inputs[1])
    g.links.new(add.outputs['Shader'], go.inputs['Shader'])
    return g


def material_has_preview(material):
    return bool(material and material.node_tree and material.node_tree.nodes.get(NODE_NAME))


def _group(surface):
    if surface == 'PIXEL':  # keeps reading the live image where the live preview shows it
        return volume_texture.preview_group(preview_sequence.group_image())
    return preview_group()


def preview_enable_material(material, strength=1.0, surface='VERTEX', cycles=False):
    """Install the group of surface ('PIXEL' or 'VERTEX') in one material, on Lucent's own outputs
    (material_outputs.py; idempotent, switches the group when the surface changed). cycles: Cycles
    shows Lucent too. Returns True if it changed the material."""
    if material is None:
        return False
    return material_outputs.install(material, _group(surface), strength, cycles)


def preview_disable_material(material):
    """Remove the group and Lucent's outputs. Returns True if it changed the material."""
    return material_outputs.uninstall(material)


def _cycles(ob):
    """Scene > Lucent > Lucent in Cycles of ob's scene (the first with the setting)."""
    return any(getattr(getattr(sc, 'lucent', None), 'cycles', False) for sc in ob.users_scene[:1])


def preview_enable(ob, strength=1.0, surface='VERTEX', cycles=None):
    """Insert the preview (surface 'PIXEL' or 'VERTEX') into every material of ob (adds one
    material if it has none). PIXEL also adds the AOV 'lucent' to the view layers of ob's scenes.
    cycles: Cycles shows Lucent too (None: the scene's setting)."""
    changed = False
    cycles = _cycles(ob) if cycles is None else cycles
    if not ob.material_slots or all(s.material is None for s in ob.material_slots):
        mat = bpy.data.materials.new(f"{ob.name} Lucent")
        mat.use_nodes = True
        mat[KEY_ADDED_MATERIAL] = True
        if ob.material_slots:
            ob.material_slots[0].material = mat
        else:
            ob.data.materials.append(mat)
        ob[KEY_ADDED_MATERIAL] = mat.name
        changed = True
    for slot in ob.material_slots:
        changed |= preview_enable_material(slot.material, strength, surface, cycles)
    if surface == 'PIXEL':
        for scene in ob.users_scene:
            for view_layer in scene.view_layers:
                volume_texture.ensure_aov(view_layer)
    return changed


def preview_disable(ob):
    """Remove the preview from ob's materials and the material it added, if any."""
    changed = False
    for slot in ob.material_slots:
        changed |= preview_disable_material(slot.material)
    added = ob.get(KEY_ADDED_MATERIAL)
    if added:
        mat = bpy.data.materials.get(added)
        if mat is not None and mat.get(KEY_ADDED_MATERIAL):
            # Remove the slot we added (Mesh.materials.pop leaves the object's slot count stale).
            for i in reversed(range(len(ob.material_slots))):
                if ob.material_slots[i].material == mat:
                    ob.active_material_index = i
                    with bpy.context.temp_override(object=ob):
                        bpy.ops.object.material_slot_remove()
            if mat.users == 0:
                bpy.data.materials.remove(mat)
        del ob[KEY_ADDED_MATERIAL]
        changed = True
    return changed


def remove_preview_group():
    for name in (GROUP, volume_texture.GROUP):
        g = bpy.data.node_groups.get(name)
        if g is not None and g.users == 0:
            bpy.data.node_groups.remove(g)
