"""Heterogeneous media sources (issue 5; docs/media.md): Blender data -> a contract.MediumSpec,
plain arrays that the engine evaluates on the bake's own grid (bridge.py passes it as
ln.MediumSource). Nothing here voxelizes or samples: the engine does that once per frame.

Sources (Object > Lucent > Medium, `ob.lucent.medium_source`):
  * VOLUME: a float (or vector) grid of a Volume object, read natively with OpenVDB (Blender 3.4 has
    no Python voxel access): the file itself, or for an evaluated Volume (Mesh to Volume, other
    modifiers, packed data) `grids.save()` to a temporary file first. A REST_FIELD: the engine
    samples it at each voxel's rest-pose material point, through inv(mesh.matrix_world) @
    volume.matrix_world @ the grid's transform, so a Volume object parented to the mesh follows
    its object motion and the rest pose follows its deformation.
  * FIELD: a Geometry Nodes group whose first non-geometry output is the density (float, or a
    vector/colour for RGB). It is evaluated once on a lattice over the rest mesh (Position = the
    mesh's rest-pose Object coordinates, in Blender units: the same as Texture Coordinate > Object
    in a Cycles volume shader on the undeformed mesh) and cached; a REST_FIELD like VOLUME.
  * ATTRIBUTE: a point-domain float or colour attribute of the mesh ("painted"), a VERTEX_FIELD
    that the engine carries inward: surface voxels take the barycentric value of their nearest
    triangle, interior voxels that of their nearest surface voxel. It rides on the deformed mesh.
  * ARRAY: a numpy array registered from Python with set_array() (a WORLD_GRID in world metres).
Inclusions (`ob.lucent.medium_inclusions`, a collection of closed meshes, evaluated so they deform
with their own modifiers) are read by gather.py into the spec: inside them the density is the
ratio of the inclusion material's extinction to the host's (per channel), i.e. another material.

Rest pose: the original mesh's undeformed vertices (the shape keys' reference key if any), in
object space, placed with the object's current matrix_world and scaled to metres. The engine maps
every medium voxel through its nearest deformed surface triangle's affine frame (edges + unit
normal) to a rest point, so veins move with the surface.

Cost: the slow reads (a field lattice evaluated by Geometry Nodes, a VDB grid read) are cached by a
digest of their inputs, so an unchanged source costs a digest per frame. BakeJob.medium_source_ms
is this module's time per object and frame, BakeJob.medium_cached whether the cache answered.
"""

import os
import tempfile
from collections import OrderedDict

import bpy
import numpy as np

from . import bridge, contract, fields, material_field, material_tree, memory, shader_fields, signatures
from .fields import MediaError


class MediumBudgetError(MediaError, MemoryError):
    """A medium source over the bake's memory budget, refused before it was built (issue 17)."""


_CACHE_SIZE = 8
_cache = OrderedDict()  # digest -> a source's data (field lattice, VDB grid), in its own space
_arrays = {}            # object name -> (array, origin, voxel_size)


def clear_cache():
    _cache.clear()


def set_array(object_name, array, origin, voxel_size):
    """Source ARRAY: array (nx,ny,nz) or (nx,ny,nz,3), >= 0, on a world-space grid in metres whose
    voxel (0,0,0) has its corner at origin. Pass array=None to remove it."""
    if array is None:
        _arrays.pop(object_name, None)
        return
    a = np.ascontiguousarray(array, dtype=np.float32)
    if a.ndim not in (3, 4) or (a.ndim == 4 and a.shape[3] not in (1, 3)):
        raise MediaError("a density array must have shape (nx,ny,nz) or (nx,ny,nz,3)")
    _arrays[object_name] = (a, np.asarray(origin, np.float64).reshape(3), float(voxel_size))


def _put(cache, key, value):
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)


def _matrix(m):
    return np.array([list(r) for r in m], np.float64)


# ---------------------------------------------------------------------------------------------
# Signatures: cheap descriptions of each source's inputs (for gather.input_hash and the cache).

def rest_vertices(ob):
    """(V,3) float32 rest-pose positions of ob's original mesh, object space (Blender units)."""
    me = ob.data
    co = np.empty(len(me.vertices) * 3, np.float32)
    keys = me.shape_keys
    if keys is not None and keys.reference_key is not None:
        keys.reference_key.data.foreach_get('co', co)
    else:
        me.vertices.foreach_get('co', co)
    return co.reshape(-1, 3)


def inclusion_objects(ob):
    """The closed meshes of ob's inclusion collection, in name order (ob itself left out)."""
    coll = ob.lucent.medium_inclusions
    if coll is None:
        return []
    return sorted((o for o in coll.all_objects if o.type == 'MESH' and o != ob), key=lambda o: o.name)


def source_key(ob, depsgraph, textured=None):
    """A JSON-able description of ob's medium sources (None when homogeneous), for the bake's input
    hash: changing a source re-bakes even if the mesh did not move. textured: the info of
    textured_material(), whose node tree is part of the key (a texture edit re-bakes)."""
    s = ob.lucent
    key = {'source': s.medium_source, 'strength': s.medium_strength}
    if textured is not None:
        key['material'] = material_key(textured)
    if s.medium_source == 'VOLUME':
        vol = s.medium_volume
        if vol is not None:
            ve = vol.evaluated_get(depsgraph)
            key['volume'] = [vol.name, vol.data.filepath, s.medium_grid, _matrix(ve.matrix_world).tolist(),
                             [m.name for m in vol.modifiers], bpy.context.scene.frame_current
                             if vol.data.is_sequence or vol.modifiers else 0]
    elif s.medium_source == 'FIELD':
        key['field'] = signatures.tree_signature(s.medium_field)
    elif s.medium_source == 'ATTRIBUTE':
        key['attribute'] = s.medium_attribute
        a = ob.data.attributes.get(s.medium_attribute)
        if a is not None and a.domain == 'POINT':
            key['attribute_data'] = signatures.digest(fields.read_attribute(a, len(ob.data.vertices))[0])
    elif s.medium_source == 'ARRAY':
        arr = _arrays.get(ob.name)
        key['array'] = None if arr is None else signatures.digest(arr[0], arr[1], arr[2])
    inc = inclusion_objects(ob)
    if inc:
        key['inclusions'] = [(o.name, _matrix(o.evaluated_get(depsgraph).matrix_world).tolist(),
                              [m.name for m in o.modifiers],
                              o.active_material.name if o.active_material else '') for o in inc]
    if s.medium_source == 'NONE' and not inc and textured is None:
        return None
    return key



# ---------------------------------------------------------------------------------------------
# Sources

def attribute_values(ob, depsgraph, name, num_vertices):
    """Per-vertex values of point attribute `name` on ob's evaluated mesh (num_vertices rows)."""
    if not name:
        raise MediaError(f"'{ob.name}': the Painted Attribute source needs an attribute name")
    oe = ob.evaluated_get(depsgraph)
    me = oe.to_mesh()
    try:
        attr = me.attributes.get(name)
        if attr is None:
            have = sorted(a.name for a in me.attributes if a.domain == 'POINT' and not a.name.startswith('.'))
            raise MediaError(f"'{ob.name}' has no attribute '{name}' (point attributes: {', '.join(have) or 'none'})")
        if attr.domain != 'POINT':
            raise MediaError(f"'{ob.name}': attribute '{name}' is on the {attr.domain} domain; paint it on points "
                             f"(vertices), e.g. Color Attribute > Vertex")
        if len(me.vertices) != num_vertices:
            raise MediaError(f"'{ob.name}': the evaluated mesh has {len(me.vertices)} vertices, the baked one "
                             f"{num_vertices}")
        return fields.read_attribute(attr, num_vertices)
    finally:
        oe.to_mesh_clear()


def volume_grid(vol, depsgraph, grid_name, budget=None):
    """read_vdb() of a Volume object's grid: the dict from lucent_native.read_vdb. The file
    is read directly when the object has no modifiers and its data is an unpacked single file;
    otherwise the evaluated grids are saved to a temporary file first."""
    ln = bridge.native()
    data = vol.data
    path = bpy.path.abspath(data.filepath) if data.filepath else ''
    direct = (path and os.path.isfile(path) and not vol.modifiers and data.packed_file is None
              and not data.is_sequence)
    tmp = None
    try:
        if not direct:
            ve = vol.evaluated_get(depsgraph)
            grids = ve.data.grids
            if not grids.load():
                raise MediaError(f"Volume '{vol.name}': its grids could not be loaded "
                                 f"({grids.error_message or 'no data'})")
            if len(grids) == 0:
                raise MediaError(f"Volume '{vol.name}' has no grids")
            fd, tmp = tempfile.mkstemp(suffix='.vdb', prefix='lucent_')
            os.close(fd)
            if not grids.save(tmp):
                raise MediaError(f"Volume '{vol.name}': saving its evaluated grids failed ({grids.error_message})")
            path = tmp
        try:
            # The engine refuses a grid over max_bytes before it allocates (its own budget check).
            max_bytes = None if budget is None else float(memory.effective_budget(budget))
            return ln.read_vdb(path, grid_name or '', max_bytes=max_bytes)
        except MemoryError as e:
            raise MediumBudgetError(f"Volume '{vol.name}': {e}") from e
        except (ValueError, OSError) as e:
            raise MediaError(f"Volume '{vol.name}': {e}") from e
    finally:
        if tmp and os.path.exists(tmp):
            os.remove(tmp)


def _cached(key, make):
    """(make() or the cached value for key, whether the cache answered)."""
    hit = _cache.get(key)
    if hit is not None:
        _cache.move_to_end(key)
        return hit, True
    value = make()
    _put(_cache, key, value)
    return value, False


# Peak bytes per lattice point while the field is evaluated: the float64 meshgrid and its stack
# (48), the float32 points (12), Blender's point mesh, its Geometry Nodes evaluation and the to_mesh
# copy (positions and the field attribute), the values read back and the grid (24). Measured on
# the demo's marble field: 99 and 106 bytes of peak RSS growth per point at resolutions 96 and 192
# (0.46 M and 3.4 M points); 160 leaves room for Blender's allocator.
LATTICE_BYTES_PER_POINT = 160


def lattice_points(rest, resolution, budget=None):
    """(points (N,3) float32, dims (3,), index_to_object (4,4)): a lattice over the rest mesh's
    bounds (object space, Blender units) with spacing extent / resolution and two samples of margin,
    the points in C order of dims. budget: bytes; raises memory.BudgetError for a lattice whose
    evaluation would need more (LATTICE_BYTES_PER_POINT) before anything is built."""
    lo, hi = rest.min(0).astype(np.float64), rest.max(0).astype(np.float64)
    h = float((hi - lo).max()) / max(int(resolution), 4)
    if not h > 0:
        raise MediaError("the rest mesh has no extent")
    # Two samples of margin on every side: margin voxels of the bake grid (outside the mesh)
    # map to rest points up to about a voxel and a half outside the rest bounds.
    lo -= 2 * h
    dims = np.maximum(np.floor((hi + 2 * h - lo) / h + 1e-6).astype(int) + 1, 2)
    if budget is not None:
        memory.check(float(np.prod(dims.astype(np.float64))) * LATTICE_BYTES_PER_POINT, budget,
                     f"the field lattice of {' x '.join(map(str, dims))} points")
    axes = [lo[a] + np.arange(dims[a]) * h for a in range(3)]  # lattice points = sample positions
    P = np.stack(np.meshgrid(*axes, indexing='ij'), -1).reshape(-1, 3).astype(np.float32)
    M = np.diag([h, h, h, 1.0])
    M[:3, 3] = lo
    return P, dims, M


def field_lattice(user_group, rest, resolution, budget=None):
    """((data (nx,ny,nz[,3]) float32, index_to_object (4,4)), cached): the field on a lattice of
    points over the rest mesh's bounds (two samples of margin), cached by the group's signature,
    the rest pose and the resolution (the lattice spacing is the rest extent / resolution).
    budget: bytes; a lattice whose evaluation would need more (memory.check) raises
    memory.BudgetError before anything is built."""
    def make():
        P, dims, M = lattice_points(rest, resolution, budget)
        vals, ch = fields.evaluate_field(user_group, P)
        data = vals.reshape(tuple(dims) + ((3,) if ch == 3 else ()))
        return np.ascontiguousarray(data, np.float32), M
    return _cached(signatures.digest('field', signatures.tree_signature(user_group), rest, int(resolution)), make)


def textured_material(ob, infos):
    """(info, notes): the material_tree.material_info of ob's material whose subsurface inputs are
    linked to textures, to be evaluated into the medium (issue 12), or None. Evaluated when the
    object has that one material and no other medium source; otherwise notes say the unlinked
    values are used."""
    tex = [i for i in infos if i['kind'] and shader_fields.linked_inputs(i['kind'], i['node'])]
    if not tex:
        return None, []
    info = tex[0]
    names = ', '.join(shader_fields.linked_inputs(info['kind'], info['node']))
    why = None
    if len(infos) > 1:
        why = "textured inputs are evaluated on objects with one material only"
    elif ob.lucent.medium_source != 'NONE':
        why = f"the object's medium source ({ob.lucent.medium_source}) is used instead"
    if why:
        return None, [f"material '{info['material'].name}': linked inputs {names} are not evaluated ({why}); "
                      f"their unlinked values are used"]
    return info, []


def material_key(info):
    """What a textured material's field depends on (for media.source_key): its node tree and the
    mesh's texture space (Generated coordinates)."""
    mat = info['material']
    return [mat.name, info['node'].name, signatures.tree_signature(mat.node_tree)]


def _material_medium(kind, node, values, n, version, unit_scale, model):
    """(host medium, conversion notes, ratio (n,3), colour levels or None (material_field.medium_and_ratio))
    from n points' evaluated input values."""
    inputs, _ = material_tree.socket_values(node)
    inputs.update(values)
    floor = 0.0 if model == 'PAPER' else float(bridge.native().calibrated_params()['absorption_floor'])
    if kind == 'VOLUME':
        return material_field.volume_medium_and_ratio(inputs, n, unit_scale, model, floor) + (None,)
    method = node.subsurface_method if kind == 'PRINCIPLED' else node.falloff
    sss = material_field.subsurface_arrays(kind, inputs, method, version, n)
    return material_field.medium_and_ratio(sss, version, unit_scale, model, floor)


def material_lattice(ob, info, rest, resolution, version, unit_scale, model, budget=None):
    """(((ratio (nx,ny,nz,3) float32, index_to_object (4,4)), host medium, notes), cached): the
    textured inputs of info's node evaluated on the rest lattice (shader_fields.py), converted
    point by point to the attenuation ratio over the host medium (material_field.py)."""
    mat, node, kind = info['material'], info['node'], info['kind']
    me = ob.data

    def make():
        P, dims, M = lattice_points(rest, resolution, budget)
        where = f"material '{mat.name}'"
        values, notes = shader_fields.evaluate_inputs(kind, node, me, P, where)
        host, conv, ratio, colour = _material_medium(kind, node, values, len(P), version, unit_scale, model)
        if values:
            notes.append(f"{where}: {', '.join(values)} evaluated from textures on a "
                         f"{' x '.join(map(str, dims))} rest-pose lattice ({_kept(colour)})")
        notes += [f"{where}: {n}" for n in conv]
        if colour is not None:
            colour = dict(colour, values=colour['values'].reshape(tuple(dims) + (3,)))
        return (ratio.reshape(tuple(dims) + (3,)), M), host, notes, colour
    key = signatures.digest('material', material_key(info), rest, int(resolution), list(version), unit_scale, model,
                            list(me.texspace_location), list(me.texspace_size))
    return _cached(key, make)


def _kept(colour):
    if colour is None:
        return "albedo and g stay those of the mean"
    return f"the colour baked at {len(colour['levels'])} levels, g that of the mean"


def material_vertex_values(ob, info, version, unit_scale, model):
    """(ratio (V,3) float32 per vertex of ob's mesh, host medium, notes, colour levels or None): the textured inputs
    evaluated on the mesh itself (UV maps, attributes: shader_fields.needs_surface), for the
    engine to carry inward from the surface like a painted attribute. Not cached: UV and
    attribute edits are not in the node tree's signature."""
    mat, node, kind = info['material'], info['node'], info['kind']
    where = f"material '{mat.name}'"
    values, notes = shader_fields.evaluate_inputs(kind, node, ob.data, None, where)
    host, conv, ratio, colour = _material_medium(kind, node, values, len(ob.data.vertices), version, unit_scale,
                                                 model)
    if values:
        notes.append(f"{where}: {', '.join(values)} evaluated from textures at the {len(ob.data.vertices)} vertices "
                     f"(UV and attributes: the mean of each vertex's corners), carried inward ({_kept(colour)})")
    return ratio, host, notes + [f"{where}: {n}" for n in conv], colour


def _volume_key(vol, depsgraph, grid_name):
    data = vol.data
    path = bpy.path.abspath(data.filepath) if data.filepath else ''
    stamp = os.path.getmtime(path) if path and os.path.isfile(path) else None
    animated = data.is_sequence or bool(vol.modifiers)
    return signatures.digest('volume', vol.name, path, stamp, grid_name, [m.name for m in vol.modifiers],
                   bpy.context.scene.frame_current if animated else 0, data.packed_file is not None)


def _scale_matrix(scale):
    return np.diag([scale, scale, scale, 1.0])


def describe(ob, depsgraph, vertices, unit_scale, resolution, budget=None, material=None):
    """(MediumSpec, notes, cached) of ob's medium source for a bake of the evaluated mesh
    vertices (V,3) float32 world metres; kind 'NONE' for a homogeneous object (gather.py adds
    the inclusions). resolution: the bake's, which sets a FIELD lattice's spacing. budget: the
    bake's memory budget in bytes, which the lattice and the VDB read are checked against before
    they allocate. Raises MediaError for a source that cannot be used, MediumBudgetError (a
    MediaError and a MemoryError) for one over the budget. material: {'info': textured_material()'s
    info, 'version', 'model'} when ob's material has textured inputs (its source is then NONE): the
    spec is their ratio field, and describe sets material['medium'] to the host medium the ratios
    refer to and material['colour'] to the colour levels of a textured colour (None without one;
    material_field.medium_and_ratio)."""
    try:
        return _describe(ob, depsgraph, vertices, unit_scale, resolution, budget, material)
    except MediaError:
        raise
    except memory.BudgetError as e:
        raise MediumBudgetError(f"'{ob.name}': {e}") from e
    except (bridge.BridgeError, OSError, ValueError) as e:
        raise MediaError(f"'{ob.name}': {e}") from e


def _describe(ob, depsgraph, V, scale, resolution, budget, material=None):
    s = ob.lucent
    notes = []
    spec = contract.MediumSpec(strength=float(s.medium_strength))
    if s.medium_source == 'NONE' and material is None:
        return spec, notes, False
    M = _matrix(ob.matrix_world)
    if s.medium_source == 'NONE' and shader_fields.needs_surface(material['info']['kind'], material['info']['node']):
        if len(ob.data.vertices) == len(V):
            ratio, host, more, colour = material_vertex_values(ob, material['info'], material['version'], scale,
                                                               material['model'])
            material['medium'] = dict(host)
            material['colour'] = colour
            spec.kind, spec.strength = 'VERTEX_FIELD', 1.0
            spec.values = ratio
            return spec, notes + more, False
        notes.append(f"'{ob.name}': its modifiers change the vertex count, so UV and attribute textures are not "
                     f"evaluated")
    if s.medium_source in ('VOLUME', 'FIELD', 'NONE'):
        rest = rest_vertices(ob)
        if len(rest) == len(V):
            # The rest pose placed with the object's current transform (world metres, as V): the
            # frames then differ by the deformation only.
            rest_world = ((rest.astype(np.float64) @ M[:3, :3].T + M[:3, 3]) * scale).astype(np.float32)
        else:
            # Topology-changing modifiers: no one-to-one rest pose; use the evaluated mesh (the
            # field then swims with deformation), in object space for the lattice.
            inv = np.linalg.inv(M)
            rest = ((V.astype(np.float64) / scale) @ inv[:3, :3].T + inv[:3, 3]).astype(np.float32)
            rest_world = np.ascontiguousarray(V, np.float32)
            notes.append(f"'{ob.name}': its modifiers change the vertex count, so the medium follows the evaluated "
                         f"shape, not the rest pose")
        spec.kind = 'REST_FIELD'
        spec.rest_vertices = rest_world
        if s.medium_source == 'VOLUME':
            vol = s.medium_volume
            if vol is None or vol.type != 'VOLUME':
                raise MediaError(f"'{ob.name}': choose a Volume object for the Volume source")
            grid, cached = _cached(_volume_key(vol, depsgraph, s.medium_grid),
                                   lambda: volume_grid(vol, depsgraph, s.medium_grid, budget))
            spec.data = grid['data']
            # Grid index -> the Volume's object space -> world -> metres. The rest world space is
            # the mesh's current placement, so a Volume parented to the mesh moves with it.
            spec.index_to_world = (_scale_matrix(scale) @ _matrix(vol.evaluated_get(depsgraph).matrix_world)
                                   @ np.asarray(grid['index_to_local'], np.float64))
            spec.background = float(grid['background'])
        elif s.medium_source == 'NONE':  # the material's textured inputs (textured_material)
            ((data, lattice), host, more, colour), cached = material_lattice(
                ob, material['info'], rest, resolution, material['version'], scale, material['model'], budget)
            material['medium'] = dict(host)
            material['colour'] = colour
            notes += more
            spec.strength = 1.0  # Medium Strength scales a medium source, not the material
            spec.data = data
            spec.index_to_world = _scale_matrix(scale) @ M @ lattice
            spec.background = 1.0
        else:
            (data, lattice), cached = field_lattice(s.medium_field, rest, resolution, budget)
            spec.data = data
            spec.index_to_world = _scale_matrix(scale) @ M @ lattice
            spec.background = 0.0
        return spec, notes, cached
    if s.medium_source == 'ATTRIBUTE':
        vals, _ = attribute_values(ob, depsgraph, s.medium_attribute, len(V))
        spec.kind = 'VERTEX_FIELD'
        spec.values = np.ascontiguousarray(vals, np.float32)
        return spec, notes, False
    if s.medium_source == 'ARRAY':
        arr = _arrays.get(ob.name)
        if arr is None:
            raise MediaError(f"'{ob.name}': no array was given (lucent.media.set_array('{ob.name}', ...))")
        a, origin, h = arr
        # Sample (i,j,k) sits at the centre of voxel (i,j,k) of the array's grid.
        T = np.diag([h, h, h, 1.0])
        T[:3, 3] = origin + 0.5 * h
        spec.kind = 'WORLD_GRID'
        spec.data = a[..., 0] if a.ndim == 4 and a.shape[3] == 1 else a
        spec.index_to_world = T
        spec.background = 1.0
        return spec, notes, False
    raise MediaError(f"'{ob.name}': unknown medium source {s.medium_source!r}")
