"""Blender scene -> plain arrays and dicts for one engine bake per object (no engine calls here).

Per enabled mesh object, each frame:
  * geometry: the evaluated mesh (modifiers, armature, shape keys) through the depsgraph, read in
    place (no to_mesh copy) with foreach_get into buffers of each field's own type (uint32 for the
    unsigned vertex indices: a mismatched type takes Blender's per-item path, 5x slower), its loop
    triangles kept per topology (_loop_triangles), moved to world space with the evaluated object's
    matrix_world and to metres with the scene's unit scale. A negative determinant mirrors the
    mesh, which flips its triangles' winding; we reverse the winding back so that the engine sees
    outward-facing triangles.
  * sample points: the evaluated vertices, whatever the modifiers do to the topology (Subsurf,
    Mirror, Remesh, Geometry Nodes...). Per vertex the result is written onto that evaluated
    geometry (vertex_proxy.py), per pixel it is read from the grid (volume_texture.py): nothing is
    sampled at, or written to, the original mesh.
  * media: one per material slot, converted by materials.py; triangle_media from the loop
    triangles' material_index.
  * the medium source (media.py) and its inclusions, as a contract.MediumSpec of plain arrays.
  * lights: every visible light, converted by units.py.
The result is a contract.BakeJob; the engine is not called here (bridge.py does that).
"""

import json
import math
import time

import bpy
import numpy as np

from . import bridge, contract, emitters, material_tree, materials, media, units, world

# The preview groups (writeback.GROUP per vertex, volume_texture.GROUP per pixel): the medium is
# found through them (material_tree.py walks the shader tree).
PREVIEW_GROUPS = material_tree.PREVIEW_GROUPS


class GatherError(ValueError):
    """The scene cannot be baked as it is (no lights, an empty mesh...): a message for the user."""


class GatherMemoryError(GatherError, MemoryError):
    """An object whose medium source would not fit the memory budget; refused before it was built."""


class OpaqueObjectError(GatherError):
    """No material of the object scatters light inside (issue 12): it is skipped, not baked."""


class NoLightsError(GatherError):
    """Nothing lights the objects to bake (the command line exits with its own code for it)."""


def unit_scale(scene):
    """Metres per scene unit."""
    s = float(scene.unit_settings.scale_length)
    return s if s > 0.0 and math.isfinite(s) else 1.0


def _transform(co, matrix, scale, key=None):
    m = np.array(matrix, dtype=np.float64)
    # world_i = (((x R_i0 + y R_i1) + z R_i2) + t_i) * scale in float64, a column at a time: numpy's
    # matmul of (N,3) by 3x3 took 1.4 ms on the dragon's 100k vertices, the columns 0.7 ms, and both
    # give the same float32 bits (issue 16). Two float64 columns are kept per object (_scratch).
    n = len(co)
    acc = _scratch(key, 'acc64', n, np.float64)
    term = _scratch(key, 'term64', n, np.float64)
    world = np.empty((n, 3), np.float32)  # handed out: never a kept buffer
    for i in range(3):
        np.multiply(co[:, 0], m[i, 0], out=acc, dtype=np.float64)
        np.multiply(co[:, 1], m[i, 1], out=term, dtype=np.float64)
        acc += term
        np.multiply(co[:, 2], m[i, 2], out=term, dtype=np.float64)
        acc += term
        acc += m[i, 3]
        acc *= scale
        world[:, i] = acc
    return world, float(np.linalg.det(m[:3, :3]))


# object name -> (polygon sizes, loop vertex indices, triangles (T,3) int32, polygon of each triangle
# (T,) int64): the loop triangles of the last topology seen. Only meshes of triangles and quads are
# kept: their loop triangles follow from the loops alone, an n-gon's also from its vertex positions.
_TOPOLOGY = {}
_TOPOLOGY_KEEP = 64  # objects
# object name -> {name: ndarray}: the buffers a frame's reads go into, kept between frames. A fresh
# buffer of a few MB costs milliseconds of page faults on the VMs we measured (5-45 us a page; about
# 23 ms a frame for the dragon's three reads under load), a kept one none. Never handed out: the
# callers copy or derive from them.
_SCRATCH = {}


def _scratch(key, name, shape, dtype):
    """An uninitialised array of shape and dtype, kept under (key, name) when key is not None."""
    if key is None:
        return np.empty(shape, dtype)
    if key not in _SCRATCH and len(_SCRATCH) >= _TOPOLOGY_KEEP:
        _SCRATCH.pop(next(iter(_SCRATCH)))
    bufs = _SCRATCH.setdefault(key, {})
    b = bufs.get(name)
    if b is None or b.shape != tuple(np.atleast_1d(shape)) or b.dtype != dtype:
        b = bufs[name] = np.empty(shape, dtype)
    return b


def forget_topology():
    """Drops the kept loop triangles and read buffers (a new file)."""
    _TOPOLOGY.clear()
    _SCRATCH.clear()


def _loop_triangles(me, key):
    """(triangles (T,3) int32, polygon index per triangle (T,) int64) of mesh me, reused from the
    last call with the same key while the polygons and loops are the same."""
    sizes = _scratch(key, 'sizes', len(me.polygons), np.uint32)  # unsigned in RNA: int32 is 11x slower
    me.polygons.foreach_get('loop_total', sizes)
    loops = _scratch(key, 'loops', len(me.loops), np.uint32)
    me.loops.foreach_get('vertex_index', loops)
    kept = _TOPOLOGY.get(key)
    if kept is not None and np.array_equal(kept[0], sizes) and np.array_equal(kept[1], loops):
        return kept[2], kept[3]
    me.calc_loop_triangles()
    nt = len(me.loop_triangles)
    tri = np.empty(nt * 3, np.uint32)
    me.loop_triangles.foreach_get('vertices', tri)
    poly = np.empty(nt, np.uint32)
    me.loop_triangles.foreach_get('polygon_index', poly)
    tri, poly = tri.view(np.int32).reshape(-1, 3), poly.astype(np.int64)
    tri.flags.writeable = False  # kept for later frames: shared, never changed in place
    if key is not None and (sizes.size == 0 or int(sizes.max()) <= 4):
        if key not in _TOPOLOGY and len(_TOPOLOGY) >= _TOPOLOGY_KEEP:
            _TOPOLOGY.pop(next(iter(_TOPOLOGY)))
        _TOPOLOGY[key] = (sizes.copy(), loops.copy(), tri, poly)  # the scratch is overwritten next frame
    return tri, poly


def _read_mesh(me, key):
    co = _scratch(key, 'co', len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get('co', co)
    tri, poly = _loop_triangles(me, key)
    return co.reshape(-1, 3), tri, _polygon_materials(me)[poly]


def _polygon_materials(me):
    """material_index (P,) int32 of mesh me's polygons. Since Blender 3.4 it is the generic int
    attribute 'material_index', absent when every polygon uses slot 0; read that way it takes 0.4 ms
    on the dragon's 200k faces, through Polygon.material_index (a short in RNA, no fast path for any
    buffer type) 8 ms."""
    attr = me.attributes.get('material_index')
    out = np.zeros(len(me.polygons), np.int32)
    if attr is not None and attr.domain == 'FACE' and attr.data_type == 'INT':
        attr.data.foreach_get('value', out)
    elif attr is not None or bpy.app.version < (3, 4, 0):
        me.polygons.foreach_get('material_index', out)
    return out


def mesh_arrays(ob_eval, scale, topology_key=None):
    """(vertices (V,3) float32 world metres, triangles (T,3) int32, material_index (T,) int32)
    of an evaluated mesh object, winding fixed for mirrored transforms. The evaluated mesh is read
    where it is (ob_eval.data) outside Edit Mode, else through a temporary to_mesh copy.
    topology_key: a name under which the loop triangles are kept for the next call (_loop_triangles)."""
    if ob_eval.type == 'MESH' and ob_eval.mode != 'EDIT':
        co, tri, mat = _read_mesh(ob_eval.data, topology_key)
    else:
        try:
            co, tri, mat = _read_mesh(ob_eval.to_mesh(), None)
        finally:
            ob_eval.to_mesh_clear()
    verts, det = _transform(co, ob_eval.matrix_world, scale, topology_key)
    if det < 0.0:
        tri = np.ascontiguousarray(tri[:, ::-1])
    return verts, tri, mat


# ---------------------------------------------------------------------------------------------
# Materials

def _active_output(tree):
    return material_tree.active_output(tree)


def material_medium(material, version, scale, density_scale=1.0):
    """(medium dict, notes) for one material slot (material_tree.material_info)."""
    info = material_tree.material_info(material, version, scale, density_scale)
    return info['medium'], info['notes']


def object_media(ob_eval, version, scale, density_scale=1.0, infos=None):
    """(media list, notes): one medium per material slot (at least one). infos: a list that gets
    each slot's material_tree.material_info."""
    media, notes = [], []
    slots = [slot.material for slot in ob_eval.material_slots] or [None]
    for mat in slots:
        info = material_tree.material_info(mat, version, scale, density_scale)
        media.append(info['medium'])
        notes.extend(info['notes'])
        if infos is not None:
            infos.append(info)
    return media, notes


def scattering_weight(name, infos):
    """(weight, notes) the bake of object `name` is scaled by: the Mix Shader weight of its
    materials' subsurface part (Cycles scales the BSSRDF closure, hence all the light it carries,
    by it). Raises OpaqueObjectError when no slot scatters."""
    live = [i for i in infos if not i['opaque']]
    if not live:
        why = '; '.join(i['notes'][-1] for i in infos if i['notes'])
        raise OpaqueObjectError(f"'{name}' is opaque, not baked ({why})")
    weights = sorted({round(i['weight'], 6) for i in live})
    notes = []
    if len(weights) > 1:
        notes.append(f"'{name}': its materials mix their subsurface in at different weights "
                     f"({', '.join(f'{w:.3g}' for w in weights)}); the bake is scaled by the first slot's")
    return live[0]['weight'], notes


# ---------------------------------------------------------------------------------------------
# Lights

def skip_reason(ob, view_layer=None):
    """Why ob (a light, an emissive mesh or a Lucent object) does not count, or None: the one
    visibility rule of every entry point (Bake Frame, the live preview, Bake Sequence, the command
    line; docs/lights.md). ob counts when it shows both in the viewport and in the render: not
    hidden (the eye, the monitor icon, an excluded or hidden collection: Object.visible_get) and
    not disabled in renders (the camera icon of ob or of a collection it is in). A bake in the
    viewport and one on the farm then see the same lights and objects."""
    if ob.hide_render or any(c.hide_render for c in ob.users_collection):
        return "disabled in renders"
    if not ob.visible_get(view_layer=view_layer):
        return "hidden in the viewport"
    return None


def light_objects(scene, depsgraph, for_render=False, notes=None):
    """The scene's light objects that count (skip_reason), in scene order; notes gets one line
    per light left out. for_render is kept for the callers: the rule is the same."""
    lights = [ob for ob in scene.objects if ob.type == 'LIGHT']
    return _counted(lights, getattr(depsgraph, 'view_layer', None), notes, "light ")


def _counted(obs, view_layer, notes, what=""):
    """The objects of obs that count (skip_reason); notes gets "<what>'name' is <why>: skipped"
    for each one left out."""
    kept = []
    for ob in obs:
        why = skip_reason(ob, view_layer)
        if why is None:
            kept.append(ob)
        elif notes is not None:
            notes.append(f"{what}'{ob.name}' is {why}: skipped")
    return kept


def scene_lights(scene, depsgraph, for_render=False):
    """(list of engine light dicts, notes)."""
    scale = unit_scale(scene)
    lights, notes = [], []
    for ob in sorted(light_objects(scene, depsgraph, for_render, notes), key=lambda o: o.name):
        oe = ob.evaluated_get(depsgraph)
        ld = oe.data
        if ld.type not in units.ENERGY_TO_STRENGTH:
            notes.append(f"light '{ob.name}' of type {ld.type} is not supported")
            continue
        try:
            d, n = units.light_to_engine(
                ld.type, ld.energy, tuple(ld.color), [list(r) for r in oe.matrix_world], scale,
                spot_size=getattr(ld, 'spot_size', math.pi), spot_blend=getattr(ld, 'spot_blend', 0.0),
                area_shape=getattr(ld, 'shape', 'SQUARE'), area_size=getattr(ld, 'size', 1.0),
                area_size_y=getattr(ld, 'size_y', 1.0), name=ob.name)
        except units.LightError as e:
            notes.append(f"light '{ob.name}': {e}")
            continue
        if getattr(ld, 'use_nodes', False):
            notes.append(f"light '{ob.name}': its node tree is ignored (colour and energy are used)")
        notes.extend(f"light '{ob.name}': {x}" for x in n)
        if d['strength'] > 0.0 and max(d['color']) > 0.0:
            lights.append(d)
        else:
            notes.append(f"light '{ob.name}' has zero energy or a black colour: it adds no light")
    s = scene.lucent
    # When no lamp lights the objects, the world and the emissive meshes do, as they do in Cycles,
    # whether or not their switches are on. With lamps they are used only when switched on, because
    # each of their lights costs a shadow map (docs/lights.md).
    auto = not lights
    if s.use_world or auto:
        wl, wn = world.lights(scene.world, s.world_lights)
        if wl and not s.use_world:
            notes.append(f"no lamp lights the objects: the world lights them ({len(wl)} suns; "
                         f"Scene > Lucent > World Light)")
        lights.extend(wl)
        notes.extend(wn)
    if s.use_emitters or auto:
        el, en = emitter_lights(scene, depsgraph, s.emitter_lights, for_render)
        if el and not s.use_emitters:
            notes.append(f"no lamp lights the objects: emissive meshes light them ({len(el)} lights; "
                         f"Scene > Lucent > Emissive Meshes)")
        lights.extend(el)
        notes.extend(en)
    return lights, notes


def no_lights_message(notes):
    """The error when nothing lights the enabled objects: the lights' own notes (a zero-energy
    light, one hidden or disabled in renders) say why, where there are any."""
    if notes:
        return "nothing lights the enabled objects: " + "; ".join(notes)
    return "no visible lights in the scene: nothing lights the enabled objects"


def material_emission(material):
    """(3,) radiance that a material's surface emits (an Emission node's Color x Strength, or a
    Principled BSDF's Emission x Emission Strength, the first found from the active output through
    Mix and Add shaders), or None. Linked inputs use their unlinked values."""
    if material is None or not material.use_nodes or material.node_tree is None:
        return None
    out = _active_output(material.node_tree)
    stack = [out.inputs['Surface']] if out is not None else []
    seen = set()
    while stack:
        for link in stack.pop().links:
            n = link.from_node
            if n.name in seen:
                continue
            seen.add(n.name)
            if n.bl_idname == 'ShaderNodeEmission':
                c, k = n.inputs['Color'].default_value, n.inputs['Strength'].default_value
            elif n.bl_idname == 'ShaderNodeBsdfPrincipled' and 'Emission Strength' in n.inputs:
                key = 'Emission Color' if 'Emission Color' in n.inputs else 'Emission'
                c, k = n.inputs[key].default_value, n.inputs['Emission Strength'].default_value
            elif n.bl_idname in ('ShaderNodeMixShader', 'ShaderNodeAddShader'):
                stack.extend(sk for sk in n.inputs if sk.type == 'SHADER')
                continue
            else:
                continue
            L = np.maximum(np.asarray(c[:3], np.float64) * float(k), 0.0)
            return L if L.max() > 0.0 else None
    return None


def emitter_lights(scene, depsgraph, count, for_render=False):
    """(engine AREA light dicts, notes): every visible mesh without Lucent whose materials emit,
    as `count` lights per object of equal power (emitters.mesh_lights)."""
    scale = unit_scale(scene)
    lights, notes = [], []
    for ob in sorted(scene.objects, key=lambda o: o.name):
        if ob.type != 'MESH' or ob.lucent.enabled or skip_reason(ob, getattr(depsgraph, 'view_layer', None)):
            continue
        radiance = [material_emission(slot.material) for slot in ob.material_slots]
        if not any(r is not None for r in radiance):
            continue
        verts, tris, mat_index = mesh_arrays(ob.evaluated_get(depsgraph), scale)
        per_slot = np.array([r if r is not None else np.zeros(3) for r in radiance])
        L = per_slot[np.clip(mat_index, 0, len(per_slot) - 1)]
        lights.extend(emitters.mesh_lights(verts, tris, L, count, name=f"emitter '{ob.name}'"))
    return lights, notes


# ---------------------------------------------------------------------------------------------
# Objects

def lucent_objects(scene):
    """Mesh objects with Lucent enabled, in name order, shown or not (the preview's switches)."""
    return sorted((ob for ob in scene.objects if ob.type == 'MESH' and ob.lucent.enabled), key=lambda o: o.name)


def enabled_objects(scene, notes=None, view_layer=None):
    """The Lucent objects that are baked: lucent_objects that count (skip_reason). notes gets one
    line per object left out."""
    return _counted(lucent_objects(scene), view_layer, notes)


def bake_settings(scene, ob=None, prefs=None, overrides=None):
    """The contract.BakeSettings of ob: the scene's quality, the object's resolution override, the
    add-on preferences (threads, memory budget) and then overrides (None values ignored).
    Validated: raises contract.ContractError naming a bad field."""
    s = scene.lucent
    resolution = s.resolution
    if ob is not None and not ob.lucent.use_scene_quality:
        resolution = ob.lucent.resolution
    changes = {'resolution': resolution, 'rsm_factor': s.rsm_factor, 'connectivity': s.connectivity,
               'backend': s.backend, 'model': s.model}
    if prefs:
        changes['threads'] = int(prefs.get('threads', 0))
        if prefs.get('memory_budget_mb'):
            changes['memory_budget'] = int(prefs['memory_budget_mb']) << 20
    changes.update(overrides or {})
    return contract.DEFAULTS.replace(**changes).validate()


def input_hash(job, settings):
    """A digest of everything the bake depends on (for skip-when-unchanged and cache keys): the
    evaluated geometry, materials, lights, the medium source's inputs (media.source_key), the
    settings that change the result (BakeSettings.result_dict: not threads or the memory budget).
    The sample points are not hashed: they are the evaluated vertices, which are. That lets the live
    preview decide "unchanged" before paying for the medium.

    The digest is the engine's XXH3-128 (bridge.digest): the live preview hashes 3.6 MB of the
    dragon's geometry every frame, which blake2b took 3.3-4.4 ms to do and XXH3 does in 0.15 ms
    (issue 16). It needs stability across runs, not resistance to chosen collisions."""
    h = bridge.digest()
    h.update(f"points:{job.num_points}".encode())
    for key in ('vertices', 'triangles', 'triangle_media'):
        a = getattr(job, key)
        if a is not None:
            h.update(key.encode())
            h.update(f"{a.dtype.str}{a.shape}".encode())
            # The array's own bytes through the buffer protocol, no copy (tobytes() cost fresh pages).
            h.update(np.ascontiguousarray(a))
    h.update(json.dumps([job.lights, job.media, settings.result_dict()], sort_keys=True, default=str).encode())
    if job.medium_key is not None:
        h.update(json.dumps(job.medium_key, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _host_sigma(media_list):
    return np.maximum(np.asarray(media_list[0]['sigma_t'], np.float64).reshape(-1)[:3] * np.ones(3), 1e-9)


def _colour_levels(colour, spec, density_scale):
    """contract.BakeJob.colour_levels of media.describe's colour (material_field.medium_and_ratio)
    on the spec's field: the level media scaled as the host is, and the colour as the spec's kind
    of field (bridge.bake samples it at the points and voxels)."""
    level_media = [dict(m, sigma_t=tuple(min(x * density_scale, materials.SIGMA_T_OPAQUE) for x in m['sigma_t']))
                   for m in colour['media']]
    out = {'media': level_media, 'levels': np.asarray(colour['levels'], np.float64)}
    values = np.ascontiguousarray(colour['values'], np.float32)
    if spec.kind == 'VERTEX_FIELD':
        out['vertex'] = values
    else:
        out.update(grid=values, index_to_world=np.asarray(spec.index_to_world, np.float64))
    return out


def _medium(job, ob, depsgraph, settings, version, textured=None):
    """job.medium: ob's medium source and inclusions as a MediumSpec (None when homogeneous).
    textured: media.textured_material's info; its ratio field is the source and its host medium
    replaces job.media[0]."""
    t0 = time.perf_counter()
    inclusions = media.inclusion_objects(ob)
    material = None if textured is None else {'info': textured, 'version': version, 'model': settings.model}
    spec, notes, cached = media.describe(ob, depsgraph, job.vertices, job.unit_scale, settings.resolution,
                                         budget=settings.memory_budget, material=material)
    if material is not None:
        host = material['medium']
        k = ob.lucent.density_scale
        host['sigma_t'] = tuple(min(x * k, materials.SIGMA_T_OPAQUE) for x in host['sigma_t'])
        job.media[0] = host
        if material.get('colour') is not None:
            job.colour_levels = _colour_levels(material['colour'], spec, k)
    host = _host_sigma(job.media)
    for o in inclusions:
        Vi, Ti, _ = mesh_arrays(o.evaluated_get(depsgraph), job.unit_scale)
        if len(Ti) == 0:
            raise GatherError(f"inclusion '{o.name}' has no faces")
        medium, _ = material_medium(o.active_material, version, job.unit_scale, o.lucent.density_scale)
        ratio = np.asarray(medium['sigma_t'], np.float64).reshape(-1) * np.ones(3) / host
        spec.inclusions.append((Vi, Ti, ratio.astype(np.float32)))
        spec.inclusion_names.append(o.name)
    job.notes.extend(notes)
    job.medium = None if spec.kind == 'NONE' and not spec.inclusions else spec
    job.medium_cached = cached
    job.medium_source_ms = 1000.0 * (time.perf_counter() - t0)


def mean_chord(verts, tris):
    """4V/A of a triangle mesh (metres): verts (V,3), tris (T,3); 0 for no area. The volume is the
    divergence theorem's (signed, taken absolute), so a mesh that is not closed gives an estimate."""
    v = np.asarray(verts, np.float64)
    a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    volume = abs(np.einsum('ij,ij->i', a, np.cross(b, c)).sum()) / 6.0
    return float(4.0 * volume / area) if area > 0 else 0.0


def auto_settings(settings, media_list, verts, tris):
    """(settings, note): settings with the preset contract.auto_preset picks for these media and
    this mesh (contract.optical_size of its mean chord)."""
    x = contract.optical_size(media_list, mean_chord(verts, tris))
    name = contract.auto_preset(x)
    return (settings.replace(**contract.PRESETS[name]).validate(),
            f"auto quality: optical size {x:.2f}, {name.title()}")


def gather_object(ob, scene, depsgraph, lights=None, version=None, settings=None, for_render=False,
                  known_hash=None, hash_only=False, auto=False):
    """Everything one bake of ob needs, as a contract.BakeJob. settings: ob's BakeSettings
    (default: bake_settings(scene, ob)). lights: the scene's light dicts (gathered once per frame by the caller, or
    here). known_hash: the input hash of the result ob already holds; if the inputs still hash to
    it, the job comes back unchanged=True with no points and no medium (the costly parts are
    skipped); hash_only does the same whatever the hash (cache playback needs only the key).
    auto: replace the quality by auto_settings' (Auto Quality) once the media are known.
    Raises GatherError when there is nothing to bake or a medium source cannot be used."""
    if ob.type != 'MESH':
        raise GatherError(f"'{ob.name}' is not a mesh")
    version = tuple(bpy.app.version) if version is None else version
    settings = bake_settings(scene, ob) if settings is None else settings
    scale = unit_scale(scene)
    notes = []
    if lights is None:
        lights, ln = scene_lights(scene, depsgraph, for_render)
        notes.extend(ln)
    ob_eval = ob.evaluated_get(depsgraph)
    verts, tris, mat_index = mesh_arrays(ob_eval, scale, topology_key=ob.name)
    if len(tris) == 0:
        raise GatherError(f"'{ob.name}' has no faces after its modifiers")
    if not np.isfinite(verts).all():  # one flat pass (0.04 ms); the per-row form took 0.8 ms a frame
        bad = ~np.isfinite(verts).all(axis=1)
        raise GatherError(f"'{ob.name}': {int(bad.sum())} of its {len(verts)} vertices are NaN or infinite after its "
                          f"modifiers (the first is vertex {int(np.argmax(bad))})")
    if len(tris) < 4:  # a tetrahedron is the smallest closed mesh
        notes.append(f"'{ob.name}' has only {len(tris)} triangle(s), which enclose no volume: its result is the "
                     f"light through a thin sheet")
    infos = []
    media_list, mn = object_media(ob_eval, version, scale, ob.lucent.density_scale, infos)
    notes.extend(mn)
    weight, wn = scattering_weight(ob.name, infos)
    notes.extend(wn)
    if auto:
        settings, note = auto_settings(settings, media_list, verts, tris)
        notes.append(note)
    textured, tn = media.textured_material(ob, infos)
    notes.extend(tn)
    if weight < 1.0:  # the engine is linear in the lights: scaling them scales the bake
        lights = [dict(light, strength=light['strength'] * weight) for light in lights]
    tri_media = None
    if len(media_list) > 1:
        tri_media = np.clip(mat_index, 0, len(media_list) - 1).astype(np.int32)
    job = contract.BakeJob(
        object=ob.name, mesh=ob.data.name, vertices=verts, triangles=tris, triangle_media=tri_media,
        media=media_list, lights=lights, notes=notes, num_points=len(verts), unit_scale=scale, settings=settings,
        medium_key=media.source_key(ob, depsgraph, textured))
    job.hash = input_hash(job, settings)
    if hash_only or (known_hash is not None and job.hash == known_hash):
        job.unchanged = True
        return job
    try:
        _medium(job, ob, depsgraph, settings, version, textured)
    except media.MediumBudgetError as e:
        raise GatherMemoryError(str(e)) from e
    except media.MediaError as e:
        raise GatherError(str(e)) from e
    if settings.model == 'DIFFUSION':
        # Volume media decay as the transport equation does, not as diffusion (docs/model.md, "Volume media").
        for i, info in enumerate(infos[:len(job.media)]):
            if info['kind'] == 'VOLUME':
                job.media[i] = materials.diffusion_volume_medium(job.media[i], contract.WALK_CAP_FLOOR)
    job.points = verts
    return job
