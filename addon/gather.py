"""Blender scene -> plain arrays and dicts for one engine bake per object (no engine calls here).

Per enabled mesh object, each frame:
  * geometry: the evaluated mesh (modifiers, armature, shape keys) through the depsgraph, read with
    foreach_get into float32/int32 numpy, moved to world space with the evaluated object's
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

import hashlib
import json
import math
import time

import bpy
import numpy as np

from . import contract, emitters, materials, media, units, world

# The preview groups (writeback.GROUP per vertex, volume_texture.GROUP per pixel): the medium is
# found through them. Named here so that gather does not import the write-back side.
PREVIEW_GROUPS = ('Lucent Preview', 'Lucent Preview Grid')


class GatherError(ValueError):
    """The scene cannot be baked as it is (no lights, an empty mesh...): a message for the user."""


class GatherMemoryError(GatherError, MemoryError):
    """An object whose medium source would not fit the memory budget; refused before it was built."""


class NoLightsError(GatherError):
    """Nothing lights the objects to bake (the command line exits with its own code for it)."""


def unit_scale(scene):
    """Metres per scene unit."""
    s = float(scene.unit_settings.scale_length)
    return s if s > 0.0 and math.isfinite(s) else 1.0


def _transform(co, matrix, scale):
    m = np.array(matrix, dtype=np.float64)
    world = co.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    return (world * scale).astype(np.float32), float(np.linalg.det(m[:3, :3]))


def mesh_arrays(ob_eval, scale):
    """(vertices (V,3) float32 world metres, triangles (T,3) int32, material_index (T,) int32)
    of an evaluated mesh object, winding fixed for mirrored transforms."""
    me = ob_eval.to_mesh()
    try:
        me.calc_loop_triangles()
        nv, nt = len(me.vertices), len(me.loop_triangles)
        co = np.empty(nv * 3, np.float32)
        me.vertices.foreach_get('co', co)
        tri = np.empty(nt * 3, np.int32)
        me.loop_triangles.foreach_get('vertices', tri)
        mat = np.empty(nt, np.int32)
        me.loop_triangles.foreach_get('material_index', mat)
    finally:
        ob_eval.to_mesh_clear()
    verts, det = _transform(co.reshape(-1, 3), ob_eval.matrix_world, scale)
    tri = tri.reshape(-1, 3)
    if det < 0.0:
        tri = np.ascontiguousarray(tri[:, ::-1])
    return verts, tri, mat


# ---------------------------------------------------------------------------------------------
# Materials

def _socket_values(node):
    values, linked = {}, []
    for s in node.inputs:
        if not hasattr(s, 'default_value'):
            continue
        v = s.default_value
        try:
            v = tuple(v)
        except TypeError:
            v = float(v)
        # Sockets share names across versions; the first wins (the node has each name once).
        values.setdefault(s.name, v)
        if s.is_linked:
            linked.append(s.name)
    return values, linked


def _active_output(tree):
    outs = [n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputMaterial']
    for n in outs:
        if n.is_active_output and n.target in ('ALL', 'CYCLES'):
            return n
    for n in outs:
        if n.is_active_output:
            return n
    return outs[0] if outs else None


def find_subsurface_node(material):
    """('PRINCIPLED' | 'SSS', node) for the first subsurface-capable node feeding the active
    material output's Surface (through Mix/Add Shader and our preview group), or (None, None)."""
    if material is None or not material.use_nodes or material.node_tree is None:
        return None, None
    out = _active_output(material.node_tree)
    if out is None:
        return None, None
    seen = set()
    stack = [out.inputs['Surface']]
    while stack:
        sock = stack.pop()
        for link in sock.links:
            n = link.from_node
            if n.name in seen:
                continue
            seen.add(n.name)
            if n.bl_idname == 'ShaderNodeBsdfPrincipled':
                return 'PRINCIPLED', n
            if n.bl_idname == 'ShaderNodeSubsurfaceScattering':
                return 'SSS', n
            ours = n.bl_idname == 'ShaderNodeGroup' and n.node_tree is not None and n.node_tree.name in PREVIEW_GROUPS
            if n.bl_idname in ('ShaderNodeMixShader', 'ShaderNodeAddShader') or ours:
                stack.extend(s for s in reversed(n.inputs) if s.type == 'SHADER')
    return None, None


def material_medium(material, version, scale, density_scale=1.0):
    """(medium dict, notes) for one material slot."""
    name = material.name if material else ''
    kind, node = find_subsurface_node(material)
    if kind is None:
        medium = dict(materials.DEFAULT_MEDIUM)
        note = (f"material '{name}' has no Principled BSDF or Subsurface Scattering node: default medium"
                if material else "no material: default medium (1 cm mean free path)")
        notes = [note]
    else:
        values, linked = _socket_values(node)
        method = node.subsurface_method if kind == 'PRINCIPLED' else node.falloff
        medium, notes = materials.medium_from_node(kind, values, method, version, scale)
        notes = [f"material '{name}': {n}" for n in notes]
        used = {'Subsurface', 'Subsurface Weight', 'Subsurface Scale', 'Subsurface Radius', 'Subsurface Color',
                'Base Color', 'Subsurface IOR', 'IOR', 'Subsurface Anisotropy', 'Color', 'Scale', 'Radius',
                'Anisotropy'}
        tex = sorted(set(linked) & used)
        if tex:
            notes.append(f"material '{name}': linked inputs {', '.join(tex)} are not evaluated; their unlinked "
                         f"values are used")
    if density_scale != 1.0:
        medium['sigma_t'] = tuple(min(s * density_scale, materials.SIGMA_T_OPAQUE) for s in medium['sigma_t'])
    return medium, notes


def object_media(ob_eval, version, scale, density_scale=1.0):
    """(media list, notes): one medium per material slot (at least one)."""
    media, notes = [], []
    slots = list(ob_eval.material_slots)
    if not slots:
        m, n = material_medium(None, version, scale, density_scale)
        return [m], n
    for slot in slots:
        m, n = material_medium(slot.material, version, scale, density_scale)
        media.append(m)
        notes.extend(n)
    return media, notes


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
    view_layer = getattr(depsgraph, 'view_layer', None)
    obs = []
    for ob in scene.objects:
        if ob.type != 'LIGHT':
            continue
        why = skip_reason(ob, view_layer)
        if why is None:
            obs.append(ob)
        elif notes is not None:
            notes.append(f"light '{ob.name}' is {why}: skipped")
    return obs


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
    if s.use_world:
        wl, wn = world.lights(scene.world, s.world_lights)
        lights.extend(wl)
        notes.extend(wn)
    if s.use_emitters:
        el, en = emitter_lights(scene, depsgraph, s.emitter_lights, for_render)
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
    obs = []
    for ob in lucent_objects(scene):
        why = skip_reason(ob, view_layer)
        if why is None:
            obs.append(ob)
        elif notes is not None:
            notes.append(f"'{ob.name}' is {why}: skipped")
    return obs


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
    preview decide "unchanged" before paying for the medium."""
    h = hashlib.blake2b(digest_size=16)
    h.update(f"points:{job.num_points}".encode())
    for key in ('vertices', 'triangles', 'triangle_media'):
        a = getattr(job, key)
        if a is not None:
            h.update(key.encode())
            h.update(str(a.shape).encode())
            h.update(np.ascontiguousarray(a).tobytes())
    h.update(json.dumps([job.lights, job.media, settings.result_dict()], sort_keys=True, default=str).encode())
    if job.medium_key is not None:
        h.update(json.dumps(job.medium_key, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _host_sigma(media_list):
    return np.maximum(np.asarray(media_list[0]['sigma_t'], np.float64).reshape(-1)[:3] * np.ones(3), 1e-9)


def _medium(job, ob, depsgraph, settings, version):
    """job.medium: ob's medium source and inclusions as a MediumSpec (None when homogeneous)."""
    t0 = time.perf_counter()
    inclusions = media.inclusion_objects(ob)
    spec, notes, cached = media.describe(ob, depsgraph, job.vertices, job.unit_scale, settings.resolution,
                                         budget=settings.memory_budget)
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


def gather_object(ob, scene, depsgraph, lights=None, version=None, settings=None, for_render=False,
                  known_hash=None, hash_only=False):
    """Everything one bake of ob needs, as a contract.BakeJob. settings: ob's BakeSettings
    (default: bake_settings(scene, ob)). lights: the scene's light dicts (gathered once per frame by the caller, or
    here). known_hash: the input hash of the result ob already holds; if the inputs still hash to
    it, the job comes back unchanged=True with no points and no medium (the costly parts are
    skipped); hash_only does the same whatever the hash (cache playback needs only the key).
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
    verts, tris, mat_index = mesh_arrays(ob_eval, scale)
    if len(tris) == 0:
        raise GatherError(f"'{ob.name}' has no faces after its modifiers")
    bad = ~np.isfinite(verts).all(axis=1)
    if bad.any():
        raise GatherError(f"'{ob.name}': {int(bad.sum())} of its {len(verts)} vertices are NaN or infinite after its "
                          f"modifiers (the first is vertex {int(np.argmax(bad))})")
    if len(tris) < 4:  # a tetrahedron is the smallest closed mesh
        notes.append(f"'{ob.name}' has only {len(tris)} triangle(s), which enclose no volume: its result is the "
                     f"light through a thin sheet")
    media_list, mn = object_media(ob_eval, version, scale, ob.lucent.density_scale)
    notes.extend(mn)
    tri_media = None
    if len(media_list) > 1:
        tri_media = np.clip(mat_index, 0, len(media_list) - 1).astype(np.int32)
    job = contract.BakeJob(
        object=ob.name, mesh=ob.data.name, vertices=verts, triangles=tris, triangle_media=tri_media,
        media=media_list, lights=lights, notes=notes, num_points=len(verts), unit_scale=scale, settings=settings,
        medium_key=media.source_key(ob, depsgraph))
    job.hash = input_hash(job, settings)
    if hash_only or (known_hash is not None and job.hash == known_hash):
        job.unchanged = True
        return job
    try:
        _medium(job, ob, depsgraph, settings, version)
    except media.MediumBudgetError as e:
        raise GatherMemoryError(str(e)) from e
    except media.MediaError as e:
        raise GatherError(str(e)) from e
    job.points = verts
    return job
