"""Heterogeneous media sources (issue 5): Blender data -> a per-voxel density multiplier on the
bake's own grid, passed to the engine as job['density'] (docs/media.md).

Sources (Object > Lucent > Medium, `ob.lucent.medium_source`):
  * VOLUME: a float (or vector) grid of a Volume object, read natively with OpenVDB (Blender 3.4 has
    no Python voxel access): the file itself, or for an evaluated Volume (Mesh to Volume, other
    modifiers, packed data) `grids.save()` to a temporary file first. Sampled at each voxel's rest-pose
    material point, through inv(mesh.matrix_world) @ volume.matrix_world @ the grid's transform, so
    a Volume object parented to the mesh follows its object motion and the rest pose follows its
    deformation.
  * FIELD: a Geometry Nodes group whose first non-geometry output is the density (float, or a
    vector/colour for RGB). It is evaluated once on a lattice over the rest mesh (Position = the
    mesh's rest-pose Object coordinates, in Blender units: the same as Texture Coordinate > Object
    in a Cycles volume shader on the undeformed mesh), cached, and trilinearly sampled at each
    voxel's material point every frame.
  * ATTRIBUTE: a point-domain float or colour attribute of the mesh ("painted"), carried inward:
    surface voxels take the barycentric value of their nearest triangle, interior voxels that of
    their nearest surface voxel. It rides on the deformed mesh, so it follows deformation by itself.
  * ARRAY: a numpy array registered from Python with set_array() (world metres grid).
Inclusions (`ob.lucent.medium_inclusions`, a collection of closed meshes, evaluated so they deform
with their own modifiers): voxelized on the bake grid; inside them the density is the ratio of the
inclusion material's extinction to the host's (per channel), i.e. another material.

Rest pose: the original mesh's undeformed vertices (the shape keys' reference key if any), in
object space, placed with the object's current matrix_world. Every medium voxel maps through its
nearest deformed surface triangle's affine frame (edges + unit normal) to a rest point
(lucent_native.material_coords), then back to rest object space, so veins move with the surface.

Cost: the sampled density is cached by a digest of every input (geometry, rest pose, grid and the
source's settings and data); FIELD also caches its rest-space lattice, which does not change while
the deformation plays. job['medium_source_ms'] is this module's time per object and frame, and
job['medium_cached'] says whether the cache answered.
"""

import hashlib
import json
import os
import tempfile
import time
from collections import OrderedDict

import bpy
import numpy as np

SOURCES = (
    ('NONE', "Homogeneous", "One medium per material slot, no density field"),
    ('VOLUME', "Volume Object", "A grid of a Volume object (imported VDB or Mesh to Volume), in its object space"),
    ('FIELD', "Geometry Nodes Field", "A node group's field at the rest-pose Object coordinates"),
    ('ATTRIBUTE', "Painted Attribute", "A point attribute of the mesh, carried inward from the surface"),
    ('ARRAY', "Python Array", "A numpy array given with lucent.media.set_array()"),
)

FIELD_ATTRIBUTE = 'lucent_field'
_CACHE_SIZE = 8
_cache = OrderedDict()        # digest -> density array (on the bake grid)
_field_cache = OrderedDict()  # digest -> (lattice data, index_to_object (4,4))
_arrays = {}                  # object name -> (array, origin, voxel_size)


class MediaError(ValueError):
    """A medium source cannot be used as set up: a message for the user."""


def clear_cache():
    _cache.clear()
    _field_cache.clear()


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


def _digest(*parts):
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(str(p.shape).encode())
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _matrix(m):
    return np.array([list(r) for r in m], np.float64)


# ---------------------------------------------------------------------------------------------
# Signatures: cheap descriptions of each source's inputs (for gather.input_hash and the cache).

def _tree_signature(tree, seen=None):
    seen = set() if seen is None else seen
    if tree is None or tree.name in seen:
        return None
    seen.add(tree.name)
    nodes = []
    for n in sorted(tree.nodes, key=lambda n: n.name):
        vals = []
        for s in n.inputs:
            v = getattr(s, 'default_value', None)
            try:
                v = list(v)
            except TypeError:
                pass
            vals.append((s.identifier, v))
        props = {p.identifier: str(getattr(n, p.identifier)) for p in n.bl_rna.properties
                 if p.type == 'ENUM' and not p.is_readonly}
        sub = _tree_signature(n.node_tree, seen) if getattr(n, 'node_tree', None) is not None else None
        nodes.append((n.name, n.bl_idname, vals, props, sub))
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links)
    return [nodes, links]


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


def _inclusion_objects(ob):
    coll = ob.lucent.medium_inclusions
    if coll is None:
        return []
    return sorted((o for o in coll.all_objects if o.type == 'MESH' and o != ob), key=lambda o: o.name)


def source_key(ob, depsgraph):
    """A JSON-able description of ob's medium sources (None when homogeneous), for the bake's input
    hash: changing a source re-bakes even if the mesh did not move."""
    s = ob.lucent
    key = {'source': s.medium_source, 'strength': s.medium_strength}
    if s.medium_source == 'VOLUME':
        vol = s.medium_volume
        if vol is not None:
            ve = vol.evaluated_get(depsgraph)
            key['volume'] = [vol.name, vol.data.filepath, s.medium_grid, _matrix(ve.matrix_world).tolist(),
                             [m.name for m in vol.modifiers], bpy.context.scene.frame_current
                             if vol.data.is_sequence or vol.modifiers else 0]
    elif s.medium_source == 'FIELD':
        key['field'] = _tree_signature(s.medium_field)
    elif s.medium_source == 'ATTRIBUTE':
        key['attribute'] = s.medium_attribute
        a = ob.data.attributes.get(s.medium_attribute)
        if a is not None and a.domain == 'POINT':
            key['attribute_data'] = _digest(_read_attribute(a, len(ob.data.vertices))[0])
    elif s.medium_source == 'ARRAY':
        arr = _arrays.get(ob.name)
        key['array'] = None if arr is None else _digest(arr[0], arr[1], arr[2])
    inc = _inclusion_objects(ob)
    if inc:
        key['inclusions'] = [(o.name, _matrix(o.evaluated_get(depsgraph).matrix_world).tolist(),
                              [m.name for m in o.modifiers],
                              o.active_material.name if o.active_material else '') for o in inc]
    if s.medium_source == 'NONE' and not inc:
        return None
    return key


# ---------------------------------------------------------------------------------------------
# Sources

def _read_attribute(attr, n):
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
        return _read_attribute(attr, num_vertices)
    finally:
        oe.to_mesh_clear()


def volume_grid(vol, depsgraph, grid_name):
    """read_vdb() of a Volume object's grid: (dict from lucent_native.read_vdb, notes). The file
    is read directly when the object has no modifiers and its data is an unpacked single file;
    otherwise the evaluated grids are saved to a temporary file first."""
    from . import bridge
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
                raise MediaError(f"Volume '{vol.name}': its grids could not be loaded ({grids.error_message or 'no data'})")
            if len(grids) == 0:
                raise MediaError(f"Volume '{vol.name}' has no grids")
            fd, tmp = tempfile.mkstemp(suffix='.vdb', prefix='lucent_')
            os.close(fd)
            if not grids.save(tmp):
                raise MediaError(f"Volume '{vol.name}': saving its evaluated grids failed ({grids.error_message})")
            path = tmp
        try:
            return ln.read_vdb(path, grid_name or '')
        except (ValueError, OSError) as e:
            raise MediaError(f"Volume '{vol.name}': {e}") from e
    finally:
        if tmp and os.path.exists(tmp):
            os.remove(tmp)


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
    if user_group is None or user_group.bl_idname != 'GeometryNodeTree':
        raise MediaError("the Geometry Nodes Field source needs a Geometry Nodes group")
    outs = [s for s in user_group.outputs if s.bl_socket_idname != 'NodeSocketGeometry']
    if not outs:
        raise MediaError(f"node group '{user_group.name}' has no field output (add a Float output named Density)")
    channels = 1 if outs[0].bl_socket_idname in ('NodeSocketFloat', 'NodeSocketFloatFactor', 'NodeSocketInt') else 3
    pts = np.ascontiguousarray(points, np.float32).reshape(-1, 3)
    me = bpy.data.meshes.new('.lucent_field_points')
    me.vertices.add(len(pts))
    me.vertices.foreach_set('co', pts.ravel())
    me.update()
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
            if attr is None or len(em.vertices) != len(pts):
                raise MediaError(f"node group '{user_group.name}' did not produce a value per point "
                                 f"(it must not change the geometry)")
            vals, _ = _read_attribute(attr, len(pts))
        finally:
            oe.to_mesh_clear()
    finally:
        bpy.data.objects.remove(ob)
        bpy.data.meshes.remove(me)
        bpy.data.node_groups.remove(tree)
    if not np.isfinite(vals).all():
        raise MediaError(f"node group '{user_group.name}' produced NaN or infinite values")
    return vals, channels


def field_lattice(user_group, rest, resolution):
    """(data (nx,ny,nz[,3]), index_to_object (4,4)): the field on a lattice of points over the
    rest mesh's bounds (two samples of margin), cached by the group's signature and the rest pose."""
    key = _digest('field', _tree_signature(user_group), rest, int(resolution))
    hit = _field_cache.get(key)
    if hit is not None:
        _field_cache.move_to_end(key)
        return hit, True
    lo, hi = rest.min(0).astype(np.float64), rest.max(0).astype(np.float64)
    h = float((hi - lo).max()) / max(int(resolution), 4)
    if not h > 0:
        raise MediaError("the rest mesh has no extent")
    # Two samples of margin on every side: margin voxels of the bake grid (outside the mesh) map
    # to rest points up to about a voxel and a half outside the rest bounds.
    lo -= 2 * h
    dims = np.maximum(np.floor((hi + 2 * h - lo) / h + 1e-6).astype(int) + 1, 2)
    axes = [lo[a] + np.arange(dims[a]) * h for a in range(3)]  # lattice points = sample positions
    P = np.stack(np.meshgrid(*axes, indexing='ij'), -1).reshape(-1, 3)
    vals, ch = evaluate_field(user_group, P)
    data = vals.reshape(tuple(dims) + ((3,) if ch == 3 else ()))
    M = np.diag([h, h, h, 1.0])
    M[:3, 3] = lo
    out = (np.ascontiguousarray(data, np.float32), M)
    _put(_field_cache, key, out)
    return out, False


# ---------------------------------------------------------------------------------------------
# The density of one job

def _host_sigma(job):
    return np.maximum(np.asarray(job['media'][0]['sigma_t'], np.float64).reshape(-1)[:3] * np.ones(3), 1e-9)


def density_for(job, ob, depsgraph, settings):
    """Density (nx,ny,nz[,3]) float32 on the bake's grid, and the grid, for a gathered job
    (gather.gather_object's dict). Returns (None, None, notes) for a homogeneous object."""
    from . import bridge, gather
    s = ob.lucent
    notes = []
    inc = _inclusion_objects(ob)
    if s.medium_source == 'NONE' and not inc:
        return None, None, notes
    ln = bridge.native()
    V, T = job['vertices'], job['triangles']
    kw = {}
    if settings.get('memory_budget'):
        kw['memory_budget'] = float(settings['memory_budget'])
    resolution = int(settings.get('resolution', 64))
    rest = None
    if s.medium_source in ('VOLUME', 'FIELD'):
        rest = rest_vertices(ob)
        if len(rest) != len(V):
            # Topology-changing modifiers: no one-to-one rest pose; use the evaluated mesh in object
            # space (the field then swims with deformation).
            inv = np.linalg.inv(_matrix(ob.matrix_world))
            scale = float(job.get('unit_scale', 1.0))
            rest = ((V.astype(np.float64) / scale) @ inv[:3, :3].T + inv[:3, 3]).astype(np.float32)
            notes.append(f"'{ob.name}': its modifiers change the vertex count, so the medium follows the evaluated "
                         f"shape, not the rest pose")
    # The grid is a function of (V, T, resolution), so the key needs no voxelization: a hit costs
    # only the digest.
    key = _digest('density', V, T, rest if rest is not None else 0, resolution,
                  source_key(ob, depsgraph), _matrix(ob.matrix_world).tolist(), list(_host_sigma(job)))
    hit = _cache.get(key)
    if hit is not None:
        _cache.move_to_end(key)
        return hit[0], hit[1], notes + ['cached']
    g = ln.voxelize(V, T, resolution=resolution, **kw)
    mask = g.solid | g.surface
    shape = g.shape
    dens = None
    if s.medium_source in ('VOLUME', 'FIELD'):
        # The rest pose placed with the object's current transform (world metres, as V): the frames
        # then differ by the deformation only, and the result goes back to rest object space.
        M = _matrix(ob.matrix_world)
        scale = float(job.get('unit_scale', 1.0))
        rest_world = ((rest.astype(np.float64) @ M[:3, :3].T + M[:3, 3]) * scale).astype(np.float32)
        coords = ln.material_coords(V, T, rest_world, g.origin, g.voxel_size, mask)['coords']
        Minv = np.linalg.inv(M)
        pts = (coords[mask].astype(np.float64) / scale) @ Minv[:3, :3].T + Minv[:3, 3]
        if s.medium_source == 'VOLUME':
            if s.medium_volume is None or s.medium_volume.type != 'VOLUME':
                raise MediaError(f"'{ob.name}': choose a Volume object for the Volume source")
            vol = s.medium_volume
            grid = volume_grid(vol, depsgraph, s.medium_grid)
            to_obj = (np.linalg.inv(_matrix(ob.matrix_world)) @ _matrix(vol.evaluated_get(depsgraph).matrix_world)
                      @ grid['index_to_local'])
            vals = ln.sample_grid(grid['data'], to_obj, pts, background=float(grid['background']))
        else:
            (data, M), _ = field_lattice(s.medium_field, rest, int(settings.get('resolution', 64)))
            vals = ln.sample_grid(data, M, pts, background=0.0)
        C = 1 if vals.ndim == 1 else 3
        dens = np.ones(shape + ((3,) if C == 3 else ()), np.float32)
        dens[mask] = vals
    elif s.medium_source == 'ATTRIBUTE':
        vals, C = attribute_values(ob, depsgraph, s.medium_attribute, len(V))
        dens = ln.carry_vertex_field(V, T, vals, g.origin, g.voxel_size, mask, outside=1.0)
    elif s.medium_source == 'ARRAY':
        arr = _arrays.get(ob.name)
        if arr is None:
            raise MediaError(f"'{ob.name}': no array was given (lucent.media.set_array('{ob.name}', ...))")
        a, origin, h = arr
        # A world grid: sample it at the bake grid's voxel centres (the engine would do the same).
        M = np.diag([h, h, h, 1.0])
        M[:3, 3] = origin + 0.5 * h
        idx = np.argwhere(mask)
        vals = ln.sample_grid(a[..., 0] if a.ndim == 4 and a.shape[3] == 1 else a, M,
                              g.origin + (idx + 0.5) * g.voxel_size, background=1.0)
        dens = np.ones(shape + (vals.shape[1:] if vals.ndim == 2 else ()), np.float32)
        dens[mask] = vals
    if dens is None:
        dens = np.ones(shape, np.float32)
    dens = np.maximum(dens, 0.0) * np.float32(s.medium_strength)
    if inc:
        host = _host_sigma(job)
        scale = float(job.get('unit_scale', 1.0))
        for o in inc:
            oe = o.evaluated_get(depsgraph)
            Vi, Ti, _ = gather.mesh_arrays(oe, scale)
            if len(Ti) == 0:
                raise MediaError(f"inclusion '{o.name}' has no faces")
            try:
                gi = ln.voxelize_on(Vi, Ti, g.origin, g.voxel_size, shape, require_closed=True)
            except ValueError as e:
                raise MediaError(f"inclusion '{o.name}': {e}") from e
            medium, _ = gather.material_medium(o.active_material, tuple(bpy.app.version), scale,
                                               o.lucent.density_scale)
            ratio = (np.asarray(medium['sigma_t'], np.float64).reshape(-1) * np.ones(3) / host).astype(np.float32)
            if dens.ndim == 3:
                dens = np.repeat(dens[..., None], 3, axis=3)
            dens[gi.solid & mask] = ratio
    dens = np.ascontiguousarray(dens, np.float32)
    _put(_cache, key, (dens, g))
    return dens, g, notes


def apply(job, ob, depsgraph, settings):
    """Adds the density of ob's medium sources to a gathered job (in place): 'density',
    'density_origin', 'density_voxel_size', plus 'medium_source_ms' and 'medium_cached'. Raises
    MediaError for a source that cannot be used. gather.gather_object calls it (and turns
    MediaError into GatherError), so every bake path (operator, live preview, sequence, CLI) has it."""
    t0 = time.perf_counter()
    from . import bridge
    try:
        dens, g, notes = density_for(job, ob, depsgraph, settings)
    except (bridge.BridgeError, OSError) as e:
        raise MediaError(f"'{ob.name}': {e}") from e
    except ValueError as e:
        if isinstance(e, MediaError):
            raise
        raise MediaError(f"'{ob.name}': {e}") from e
    job['medium_cached'] = 'cached' in notes
    job['notes'].extend(n for n in notes if n != 'cached')
    if dens is not None:
        job['density'] = dens
        job['density_origin'] = np.asarray(g.origin, np.float64)
        job['density_voxel_size'] = float(g.voxel_size)
    job['medium_source_ms'] = 1000.0 * (time.perf_counter() - t0)
    return job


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
