"""Lucent's data on Blender IDs: Scene.lucent (frame settings, live preview, last timings) and
Object.lucent (enable, quality). Registered by __init__.py; nothing here computes.

The bake settings' defaults, ranges and presets are contract.py's, with contract.py's upper-case
identifiers (connectivity as a string, as enum identifiers must be); gather.bake_settings turns
them back. Blender stores an enum in a .blend by its index, not its identifier, so renaming the
identifiers (they were lower case before data version 1) keeps every saved choice; handlers.py's
load_post stamps and migrates older files (handlers.DATA_VERSION).

The preview's settings apply as they change: Object > Lucent's checkbox installs and removes the
preview, Preview Intensity, Surface and Lucent in Cycles update every material that shows it."""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from . import contract, handlers

D = contract.DEFAULTS
RESOLUTION_MIN, RESOLUTION_MAX = contract.LIMITS['resolution']
RSM_MIN, RSM_MAX = contract.LIMITS['rsm_factor']


def _ui_values(values):
    """Contract values -> this module's property values."""
    out = dict(values)
    if 'connectivity' in out:
        out['connectivity'] = str(out['connectivity'])
    return out


# The quality presets: contract.PRESETS in the UI's spelling.
PRESETS = {name: _ui_values(values) for name, values in contract.PRESETS.items()}


def _apply_preset(self, context):
    name = self.preset
    values = PRESETS.get(name)
    if values is None:
        return
    for key, value in values.items():
        if getattr(self, key) != value:
            setattr(self, key, value)
    # Each value set above ran _mark_custom while the others still held the old preset's values,
    # which marked the settings custom: the preset holds now, so name it again (raw, no update).
    self['preset'] = self.bl_rna.properties['preset'].enum_items[name].value


def _mark_custom(self, context):
    # Editing a preset's value by hand makes the settings custom; compare so the preset's own update
    # (which sets these values) does not flip it back.
    values = PRESETS.get(self.preset)
    if values is not None and any(getattr(self, k) != v for k, v in values.items()):
        self['preset'] = 3  # index of CUSTOM, set without calling _apply_preset


def _live_preview_update(self, context):
    handlers.live_preview_changed(self.id_data, self.live_preview)


def _preview_update(self, context):
    handlers.preview_settings_changed(self.id_data)


def _enabled_update(self, context):
    handlers.object_enabled_changed(self.id_data, context.scene if context else None)


class LucentSceneSettings(bpy.types.PropertyGroup):
    live_preview: BoolProperty(
        name="Live Preview",
        description="Rebake enabled objects when the frame or their inputs change, and show the result "
                    "as emission in their materials (locks the interface while rendering)",
        default=False, update=_live_preview_update)
    backend: EnumProperty(
        name="Backend",
        description="Where the engine runs the bake: every stage (voxelize, RSM, seeds, solve, radiance, sampling)",
        items=[('CPU', "CPU", "Multi-threaded C++ solver"),
               ('GPU', "GPU", "GLSL compute in the engine's own GL context (falls back with an error if unavailable)")],
        default=D.backend)
    preset: EnumProperty(
        name="Quality",
        description="Trade speed for accuracy: grid resolution, RSM density and graph connectivity",
        items=[('DRAFT', "Draft", "32 voxels, 1 RSM texel per voxel, 6-connected: fastest"),
               ('PREVIEW', "Preview", "64 voxels, 2 RSM texels per voxel, 18-connected"),
               ('FINAL', "Final", "128 voxels, 2 RSM texels per voxel, 18-connected: most accurate"),
               ('CUSTOM', "Custom", "The values below as set by hand")],
        default='PREVIEW', update=_apply_preset)
    resolution: IntProperty(
        name="Resolution", description="Voxels along the longest side of each object's grid",
        default=D.resolution, min=RESOLUTION_MIN, max=RESOLUTION_MAX, soft_max=256, update=_mark_custom)
    rsm_factor: IntProperty(
        name="RSM Factor", description="Reflective shadow map texels per voxel along each axis",
        default=D.rsm_factor, min=RSM_MIN, max=RSM_MAX, soft_max=4, update=_mark_custom)
    connectivity: EnumProperty(
        name="Connectivity", description="Neighbours of each voxel in the shortest-path graph",
        items=[('6', "6", "Faces only: fastest, paths follow the axes"),
               ('18', "18", "Faces and edges"),
               ('26', "26", "Faces, edges and corners: the paper's graph")],
        default=str(D.connectivity), update=_mark_custom)
    model: EnumProperty(
        name="Model", description="Radiance model of the engine",
        items=[('PAPER', "Paper", "Ozawa et al. 2016 Eqs. 1-3 as published"),
               ('CALIBRATED', "Calibrated", "Edge cost and normalization fitted to Cycles (docs/model.md)"),
               ('DIFFUSION', "Diffusion", "Steady diffusion with the partial-current boundary, solved by multigrid: "
                                          "light spreads sideways and leaks out at the surface (docs/model.md)")],
        default=D.model, update=_mark_custom)
    use_world: BoolProperty(
        name="World Light", description="Light the objects with the world (colour, HDRI, sky) as suns sampled "
                                        "from it by median cut (docs/lights.md)",
        default=False)
    world_lights: IntProperty(
        name="World Suns", description="Suns the world is sampled into (8 for drafts, 32 for previews, 128 "
                                       "for finals); each costs one shadow map", default=32, min=1, max=256)
    use_emitters: BoolProperty(
        name="Emissive Meshes", description="Meshes whose materials emit (Emission shader, Principled emission) "
                                            "light the objects as area lights", default=False)
    emitter_lights: IntProperty(
        name="Lights per Emitter", description="Area lights of equal power each emissive mesh is split into",
        default=8, min=1, max=256)
    playback_draft: BoolProperty(
        name="Draft During Playback", description="While the animation plays, the live preview bakes with the "
                                                  "Draft quality so playback stays interactive; the next edit or "
                                                  "frame change after it stops rebakes at the chosen quality",
        default=True)
    intensity: FloatProperty(
        name="Preview Intensity", description="Multiplier of the baked radiance in the preview shader",
        default=1.0, min=0.0, soft_max=10.0, update=_preview_update)
    cycles: BoolProperty(
        name="Lucent in Cycles", description="Cycles renders Lucent's light too, in place of the material's own "
                                             "output (off: Cycles renders its own subsurface and EEVEE shows "
                                             "Lucent, so neither counts the light twice)",
        default=False, update=_preview_update)
    surface: EnumProperty(
        name="Surface", description="How the preview shows the radiance on the surface",
        items=[('PIXEL', "Per Pixel", "Sample the radiance grid at every shading point (a texture of z-slices "
                                      "read by the preview node group): independent of the mesh's vertices and "
                                      "modifiers, and playable without the add-on after Bake Sequence"),
               ('VERTEX', "Per Vertex", "Write the radiance as a point attribute of the mesh (lucent_radiance) "
                                        "and interpolate it between vertices")],
        default='PIXEL', update=_preview_update)
    debounce: FloatProperty(
        name="Debounce", description="Seconds to wait after an edit before the live preview rebakes",
        default=0.2, min=0.0, max=5.0, subtype='TIME_ABSOLUTE', unit='TIME_ABSOLUTE')
    use_cache: BoolProperty(
        name="Play Cache", description="On frame change, load radiance baked by Bake Sequence from the cache "
                                       "folder instead of recomputing it",
        default=True)
    cache_use_scene_range: BoolProperty(
        name="Scene Range", description="The cache covers the scene's frame range (off: Start and End below)",
        default=True)
    cache_frame_start: IntProperty(name="Start", description="First frame of the cache", default=1, min=0)
    cache_frame_end: IntProperty(name="End", description="Last frame of the cache", default=250, min=0)
    data_version: IntProperty(
        name="Data Version", description="Layout of Lucent's data in this file (handlers.DATA_VERSION)", default=0)
    last_message: StringProperty(
        name="Last Result", description="What the last bake did, or why it failed", default="")
    last_frame: IntProperty(name="Last Frame", description="Frame of the last bake", default=0)
    # Times of the last frame's bake, summed over objects (milliseconds per stage).
    time_voxelize: FloatProperty(name="Voxelize", description="Solid voxelization of the mesh (ms)", default=0.0)
    time_medium: FloatProperty(name="Medium", description="Per-voxel extinction from materials and density (ms)",
                               default=0.0)
    time_rsm: FloatProperty(name="RSM", description="Reflective shadow maps of all lights (ms)", default=0.0)
    time_inject: FloatProperty(name="Inject", description="Seeding lit voxels with n0 = -ln(Ft P) (ms)", default=0.0)
    time_solve: FloatProperty(name="Solve", description="Multi-source shortest optical paths (ms)", default=0.0)
    time_radiance: FloatProperty(name="Radiance", description="L = Ft exp(-n) per voxel (ms)", default=0.0)
    time_sample: FloatProperty(name="Sample", description="Sampling the volume at the vertices (ms)", default=0.0)
    time_total: FloatProperty(name="Total", description="The whole engine call (ms)", default=0.0)
    time_medium_source: FloatProperty(
        name="Medium Sources",
        description="Describing the medium sources in the add-on: field lattices, VDB reads (ms)", default=0.0)
    time_addon: FloatProperty(name="Add-on", description="Gathering and writing back in Blender (ms)", default=0.0)


class LucentObjectSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(
        name="Enable Lucent", description="Bake translucency for this mesh object and show it in its materials "
                                          "(off: the preview is removed and the materials are as they were)",
        default=False, update=_enabled_update)
    use_scene_quality: BoolProperty(
        name="Scene Quality", description="Use the scene's quality preset; off: use this object's resolution",
        default=True)
    resolution: IntProperty(
        name="Resolution", description="Voxels along this object's longest side (when not using the scene quality)",
        default=D.resolution, min=RESOLUTION_MIN, max=RESOLUTION_MAX, soft_max=256)
    density_scale: FloatProperty(
        name="Density", description="Multiplier of the material's extinction for this object",
        default=1.0, min=0.0, soft_max=10.0)
    # Heterogeneous media (issue 5; addon/media.py, docs/media.md).
    medium_source: EnumProperty(
        name="Medium", description="Where this object's per-voxel density comes from",
        items=[('NONE', "Homogeneous", "One medium per material slot, no density field"),
               ('VOLUME', "Volume Object", "A grid of a Volume object, sampled at the rest-pose material point"),
               ('FIELD', "Geometry Nodes Field", "A node group's field at the rest-pose Object coordinates"),
               ('ATTRIBUTE', "Painted Attribute", "A point attribute of the mesh, carried inward from the surface"),
               ('ARRAY', "Python Array", "A numpy array given with lucent.media.set_array()")],
        default='NONE')
    medium_volume: PointerProperty(
        name="Volume", type=bpy.types.Object, poll=lambda self, ob: ob.type == 'VOLUME',
        description="Volume object (imported VDB or Mesh to Volume); parent it to this mesh to follow its motion")
    medium_grid: StringProperty(
        name="Grid", description="Grid of the Volume to read (empty: the first float grid)", default="density")
    medium_field: PointerProperty(
        name="Field", type=bpy.types.NodeTree, poll=lambda self, t: t.bl_idname == 'GeometryNodeTree',
        description="Geometry Nodes group whose first output is the density (Position = rest Object coordinates)")
    medium_attribute: StringProperty(
        name="Attribute", description="Point attribute (float or colour) painted on the mesh", default="")
    medium_inclusions: PointerProperty(
        name="Inclusions", type=bpy.types.Collection,
        description="Closed meshes marking regions of another material (their material's extinction)")
    medium_strength: FloatProperty(
        name="Strength", description="Multiplier of the source's density", default=1.0, min=0.0, soft_max=10.0)
    last_message: StringProperty(
        name="Status", description="Result or warning of this object's last bake", default="")


classes = (LucentSceneSettings, LucentObjectSettings)


def register_pointers():
    bpy.types.Scene.lucent = PointerProperty(type=LucentSceneSettings, name="Lucent",
                                             description="Lucent translucency settings of the scene")
    bpy.types.Object.lucent = PointerProperty(type=LucentObjectSettings, name="Lucent",
                                              description="Lucent translucency settings of the object")


def unregister_pointers():
    for owner in (bpy.types.Object, bpy.types.Scene):
        if hasattr(owner, 'lucent'):
            del owner.lucent
