"""The demo scene, from Blender's built-ins only (`make demo`, `cli.py --demo`).

Suzanne, subdivided once, with a marble-like Principled material (warm white, subsurface radius
larger in red as in marble's measured scattering), back-lit by a sun behind her and slightly above,
bending through an animated Simple Deform modifier over 24 frames, a camera in front, a dark world,
and the add-on's preview node group (material + baked radiance as emission) on Suzanne.
The deform modifier keeps the vertex count, so the baked per-vertex radiance maps one to one.

render_sheet() is `make demo`'s picture (docs/images/demo_contact_sheet.png): a row of frames with
Lucent in EEVEE, the same frames with EEVEE's own Subsurface Translucency (the preview off), and a
Cycles still of the middle frame in the last row, each stamped with what it is and its render
time (Blender's own stamp), the Lucent row also with the frame's bake time.
"""

import math
import os
import time

import bpy
from mathutils import Vector

from . import fields, playback, writeback

SHEET_COLUMNS = 6
CYCLES_SAMPLES = 16  # the Cycles still: low samples, no denoising, so `make demo` stays short on 2 cores

FRAMES = 24
# Radius (m) times Subsurface: scattering distances of about 0.30, 0.17 and 0.09 m on a 2.7 m wide
# head, so EEVEE's own screen-space subsurface blurs only a little while the calibrated model
# (docs/model.md) lets red light through the thin parts: ears, jaw, silhouette. Marble veins come
# from a Geometry Nodes field in the rest pose (addon/fields.py, media.py), so they bend with her.
SUBSURFACE = 0.6
RADIUS = (0.5, 0.28, 0.15)


def _clear(scene):
    for ob in list(scene.objects):
        bpy.data.objects.remove(ob, do_unlink=True)


def build_scene(context=None, frames=FRAMES, preview=True):
    """Builds the demo into the current scene (replacing its objects); returns the scene."""
    context = context or bpy.context
    scene = context.scene
    _clear(scene)
    scene.frame_start, scene.frame_end = 1, frames
    scene.frame_set(1)

    bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0.0, 0.0, 0.0))
    suz = context.active_object
    suz.name = "Suzanne"
    sub = suz.modifiers.new("Subdivision", "SUBSURF")
    sub.levels = sub.render_levels = 1
    bpy.ops.object.modifier_apply(modifier=sub.name)  # bake at the subdivided vertices
    bpy.ops.object.shade_smooth()

    mat = bpy.data.materials.new("Lucent Marble")
    mat.use_nodes = True
    p = mat.node_tree.nodes["Principled BSDF"]
    p.inputs["Base Color"].default_value = (0.90, 0.87, 0.80, 1.0)
    if "Subsurface Weight" in p.inputs:  # 4.x: weight and scale are separate inputs
        p.inputs["Subsurface Weight"].default_value = 1.0
        p.inputs["Subsurface Scale"].default_value = SUBSURFACE
    else:
        p.inputs["Subsurface"].default_value = SUBSURFACE
        p.inputs["Subsurface Color"].default_value = (0.92, 0.86, 0.76, 1.0)
    p.inputs["Subsurface Radius"].default_value = RADIUS
    p.inputs["Roughness"].default_value = 0.35
    p.inputs["IOR"].default_value = 1.45
    suz.data.materials.append(mat)

    bend = suz.modifiers.new("Bend", "SIMPLE_DEFORM")
    bend.deform_method = "BEND"
    bend.deform_axis = "X"
    for f, deg in ((1, -35.0), (frames // 2, 35.0), (frames, -35.0)):
        bend.angle = math.radians(deg)
        bend.keyframe_insert("angle", frame=f)
    for fc in (suz.animation_data.action.fcurves if suz.animation_data and suz.animation_data.action else []):
        for k in fc.keyframe_points:
            k.interpolation = "SINE"

    sun_data = bpy.data.lights.new("Back Sun", "SUN")
    sun_data.energy = 12.0
    sun_data.angle = math.radians(2.0)
    sun = bpy.data.objects.new("Back Sun", sun_data)
    scene.collection.objects.link(sun)
    # The sun travels along its -Z; rotating -Z by -78 deg about X points it at -Y and a little
    # down: from behind Suzanne (who faces -Y) toward the camera, and from her left. It is the only
    # light, so everything bright on her face came through her. The world gives EEVEE a dim fill
    # (Lucent does not bake the world).
    sun.rotation_euler = (math.radians(-78.0), 0.0, math.radians(25.0))

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 70.0
    cam = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(cam)
    # Three-quarter view from her right: the face, and the lit rim on the far side of the head.
    cam.location = Vector((3.2, -7.0, 0.9))
    cam.rotation_euler = (-cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam

    # A dim sky that is lighter above than below, so EEVEE's ambient shading shows her shape (the
    # world is not baked by Lucent: all the glow comes from the sun).
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    wt = world.node_tree
    bg = wt.nodes.get("Background") or wt.nodes.new("ShaderNodeBackground")
    coord = wt.nodes.new("ShaderNodeTexCoord")
    sep = wt.nodes.new("ShaderNodeSeparateXYZ")
    ramp = wt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = 0.3
    ramp.color_ramp.elements[0].color = (0.01, 0.011, 0.014, 1.0)
    ramp.color_ramp.elements[1].position = 0.85
    ramp.color_ramp.elements[1].color = (0.40, 0.46, 0.58, 1.0)
    wt.links.new(coord.outputs["Generated"], sep.inputs["Vector"])
    wt.links.new(sep.outputs["Z"], ramp.inputs["Fac"])
    wt.links.new(ramp.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 1.0

    scene.render.engine = "BLENDER_EEVEE"
    scene.eevee.taa_render_samples = 8
    scene.eevee.use_gtao = True  # ambient occlusion: eye sockets and folds read in the dim light
    scene.eevee.gtao_distance = 0.4
    scene.view_settings.view_transform = "Filmic"
    scene.view_settings.look = "Medium High Contrast"

    fields.setup_marble_demo(suz)  # enables Lucent on her with a marble-vein density field
    suz.lucent.enabled = True
    if preview:
        # The add-on's preview node group: the material's shader plus the baked attribute as emission.
        writeback.preview_enable(suz)
    context.view_layer.objects.active = suz
    return scene


def _stamp(scene, note):
    """Blender's render stamp with a note and the render time only."""
    r = scene.render
    for name in dir(r):
        if name.startswith('use_stamp_'):
            setattr(r, name, False)
    r.use_stamp = r.use_stamp_note = r.use_stamp_render_time = r.use_stamp_frame = True
    r.stamp_note_text = note
    r.stamp_font_size = 22


def _render(scene, path):
    t = time.perf_counter()
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return round((time.perf_counter() - t) * 1e3, 1)


def _pick(frames, n=SHEET_COLUMNS):
    """Up to n frames spread evenly over frames (the first and the last included)."""
    if len(frames) <= n:
        return list(frames)
    return [frames[round(i * (len(frames) - 1) / (n - 1))] for i in range(n)]


def render_sheet(context, scene, frames, out, size=512, sheet=None, records=(), tile=None):
    """Renders the comparison into out/render and tiles out/contact_sheet.png (and sheet, tiles
    shrunk by 2). records: the sequence bake's per-frame records (their 'total_ms' is stamped on
    the Lucent row). tile: batch.contact_sheet. Returns the timings, as batch.render_frames does,
    plus the other rows' times."""
    folder = os.path.join(out, "render")
    os.makedirs(folder, exist_ok=True)
    r = scene.render
    r.resolution_x = r.resolution_y = size
    r.resolution_percentage = 100
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    r.use_lock_interface = True  # handlers write mesh data while rendering (bpy.app.handlers docs)
    bake_ms = {rec["frame"]: rec.get("total_ms", 0.0) for rec in records}
    cols = _pick(list(frames))
    still = cols[len(cols) // 2]
    suz = scene.objects["Suzanne"]
    mats = [slot.material for slot in suz.material_slots if slot.material is not None]
    times = {"lucent_eevee_ms": [], "eevee_sss_ms": [], "cycles_ms": None}
    rows = [[], [], []]
    r.engine = "BLENDER_EEVEE"
    for f in cols:
        scene.frame_set(f)
        _stamp(scene, f"Lucent in EEVEE, bake {bake_ms.get(f, 0.0):.0f} ms")
        path = os.path.join(folder, f"frame_{f:04d}.png")
        times["lucent_eevee_ms"].append(_render(scene, path))
        rows[0].append(path)
    playback_report = dict(playback._state["last_report"])
    # Cycles with the preview on renders its own subsurface (material_outputs.py): the reference.
    r.engine = "CYCLES"
    scene.cycles.samples = CYCLES_SAMPLES
    scene.cycles.use_denoising = False
    scene.cycles.device = "CPU"
    scene.frame_set(still)
    _stamp(scene, f"Cycles subsurface, {CYCLES_SAMPLES} spp")
    path = os.path.join(folder, f"cycles_{still:04d}.png")
    times["cycles_ms"] = _render(scene, path)
    rows[2] = [path]  # the sheet's last row: the still first, the rest black
    # EEVEE's own translucency: the preview off, the material's Subsurface Translucency on.
    writeback.preview_disable(suz)
    for m in mats:
        m.use_sss_translucency = True
    r.engine = "BLENDER_EEVEE"
    for f in cols:
        scene.frame_set(f)
        _stamp(scene, "EEVEE Subsurface Translucency")
        path = os.path.join(folder, f"eevee_sss_{f:04d}.png")
        times["eevee_sss_ms"].append(_render(scene, path))
        rows[1].append(path)
    for m in mats:
        m.use_sss_translucency = False
    writeback.preview_enable(suz, scene.lucent.intensity, scene.lucent.surface)
    r.use_stamp = False
    t = time.perf_counter()
    paths = rows[0] + rows[1] + rows[2]
    sheet_path = os.path.join(out, "contact_sheet.png")
    tile(paths, sheet_path, columns=len(cols))
    if sheet:
        os.makedirs(os.path.dirname(os.path.abspath(sheet)), exist_ok=True)
        tile(paths, sheet, columns=len(cols), scale=2)
    return {"frames_ms": times["lucent_eevee_ms"], "sheet": sheet_path, "columns": cols, "cycles_frame": still,
            "cycles_samples": CYCLES_SAMPLES, "size": size, "bake_ms": [bake_ms.get(f) for f in cols], **times,
            "sheet_ms": round((time.perf_counter() - t) * 1e3, 1), "playback": playback_report}
