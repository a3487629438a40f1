"""The radiance grid as a texture, sampled per shading point (issue 10; write-back side).

The engine's radiance grid (nx,ny,nz,C), padded outward from the medium (lucent_native.pad_grid),
is packed into a 2D atlas of z-slices (lucent_native.slice_atlas: tile (k % columns, k // columns)
holds slice k, with a 1-texel border that repeats the edge). Every object's atlas is a block of one
scene-wide image, IMAGE. The 'Lucent Preview Grid' node group reads it per shading point, in EEVEE
and in Cycles:

  Texture Coordinate (Object) -> Vector Transform (object -> world, point) = p, scene units
  g = (p - origin) / voxel - 1/2      continuous voxel coordinate, voxel centres at integers
  q = clamp(g, 0, dims - 1)           clamp-to-edge: the padded grid already holds the surface value
  slices k0 = floor(q.z), k1 = min(k0 + 1, nz - 1), t = q.z - k0
  per slice: bilinear from 4 Closest lookups (texel centres, so neither engine filters) and a lerp
  value = lerp(slice k0, slice k1, t)                                   trilinear, as grid.h samples

Closest lookups with the bilinear weights in nodes, not the Image Texture's Linear mode: EEVEE's
Linear adds mipmaps and anisotropic filtering, which average across tile borders and pick a coarse
mip level wherever the lookup jumps from one tile to the next (a seam at every slice). Closest
reads one texel in both engines (Cycles: floor(u * width); GPU: nearest), so the sum in the node
tree is the same trilinear value everywhere, at 8 texture reads per shading point.

Where the object's grid sits is read from its custom properties by Attribute nodes of type OBJECT,
so linked duplicates that share mesh and material each find their own block (PROP_* below; all in
scene units and normalized image coordinates, written by set_placement and keyed per frame for a
baked sequence). An object without them has voxel size 0 and shows no emission.

The group writes the emission (value * Strength) to the colour AOV 'lucent' (Shader AOV Output) as
well, so a render holds Lucent's light alone as the pass 'lucent'; ensure_aov adds it to a view layer.
Live preview: upload() swaps the image's pixels (Image.pixels.foreach_set). Baked sequence:
use_sequence() turns the image into an OpenEXR image sequence, which Blender plays and renders
without the add-on.
"""

import os
import re
import time

import bpy
import numpy as np

GROUP = 'Lucent Preview Grid'
IMAGE = 'Lucent Radiance'
AOV = 'lucent'

# Object custom properties (float arrays of 3 unless said otherwise).
PROP_ORIGIN = 'lucent_grid_origin'  # world position of voxel (0,0,0)'s outer corner, scene units
PROP_VOXEL = 'lucent_grid_voxel'  # voxel edge length, scene units (a float; 0 = no grid)
PROP_DIMS = 'lucent_grid_dims'  # nx, ny, nz
PROP_UV0 = 'lucent_grid_uv0'  # (u, v) of voxel (0,0)'s texel centre in slice 0's tile, then columns
PROP_TILE_UV = 'lucent_grid_tile_uv'  # one tile's size in (u, v): (tile_width / W, tile_height / H, 0)
PROP_TEXEL_UV = 'lucent_grid_texel_uv'  # one texel in (u, v): (1 / W, 1 / H, 0)
PROPS = (PROP_ORIGIN, PROP_VOXEL, PROP_DIMS, PROP_UV0, PROP_TILE_UV, PROP_TEXEL_UV)


class VolumeTextureError(ValueError):
    """An atlas or placement that does not fit (wrong shape, non-finite values): nothing was written."""


# ---------------------------------------------------------------------------------------------
# Placement: where one object's grid lies in the world and in the scene atlas

def placement(origin, voxel_size, dims, layout, block_offset, image_size, unit_scale=1.0):
    """The property values (dict PROP_* -> value) for one object's grid.

    origin (3,) and voxel_size: the engine's grid, metres; dims (nx, ny, nz); layout: the slice
    atlas (dict with border, tile_width, tile_height, columns, as lucent_native.slice_atlas gives);
    block_offset (x0, y0): the texel of the block's lower-left corner in the scene image;
    image_size (W, H); unit_scale: metres per scene unit."""
    s = float(unit_scale)
    w, h = (float(x) for x in image_size)
    b = float(layout['border'])
    x0, y0 = (float(x) for x in block_offset)
    if not (s > 0 and w > 0 and h > 0 and float(voxel_size) > 0):
        raise VolumeTextureError('placement needs a positive voxel size, unit scale and image size')
    return {
        PROP_ORIGIN: tuple(float(o) / s for o in origin),
        PROP_VOXEL: float(voxel_size) / s,
        PROP_DIMS: tuple(float(n) for n in dims),
        PROP_UV0: ((x0 + b + 0.5) / w, (y0 + b + 0.5) / h, float(layout['columns'])),
        PROP_TILE_UV: (float(layout['tile_width']) / w, float(layout['tile_height']) / h, 0.0),
        PROP_TEXEL_UV: (1.0 / w, 1.0 / h, 0.0),
    }


def set_placement(ob, values, frame=None):
    """Writes the PROP_* values on ob; with a frame, keys them there (constant interpolation), so a
    sequence's placement follows the frame without the add-on."""
    for key in PROPS:
        ob[key] = values[key]
    if frame is None:
        return
    for key in PROPS:
        ob.keyframe_insert(f'["{key}"]', frame=frame)
    action = ob.animation_data.action if ob.animation_data else None
    if action is None:
        return
    for fc in action.fcurves:
        if fc.data_path.startswith('["lucent_grid_'):
            for kp in fc.keyframe_points:
                kp.interpolation = 'CONSTANT'


def hide_grid(ob):
    """Shows no grid on ob for the current frame (a voxel size of 0: the group emits nothing), its
    placement and keys kept. The voxel size's key curve is muted, or frame_set's evaluation after
    the frame_change_post handlers would key it back; preview_sequence.show_sequence unmutes it at
    the next frame that shows the sequence."""
    ad = ob.animation_data
    if ad and ad.action:
        for fc in ad.action.fcurves:
            if fc.data_path == f'["{PROP_VOXEL}"]' and not fc.mute:
                fc.mute = True
    if ob.get(PROP_VOXEL, 0.0) != 0.0:
        ob[PROP_VOXEL] = 0.0


def clear_placement(ob):
    for key in PROPS:
        if key in ob:
            del ob[key]
    ad = ob.animation_data
    if ad and ad.action:
        for fc in [f for f in ad.action.fcurves if f.data_path.startswith('["lucent_grid_')]:
            ad.action.fcurves.remove(fc)


def pack_blocks(sizes):
    """Shelf packing of per-object atlases into one image. sizes: [(width, height)] in texels.
    Returns ([(x0, y0)] per block, (W, H)). Blocks are placed tallest first in rows of at most
    max(widest block, sqrt(total area)) texels; the order of equal blocks is their input order."""
    if not sizes:
        return [], (1, 1)
    widths = [int(w) for w, _ in sizes]
    heights = [int(h) for _, h in sizes]
    limit = max(max(widths), int(np.ceil(np.sqrt(sum(w * h for w, h in zip(widths, heights))))))
    order = sorted(range(len(sizes)), key=lambda i: (-heights[i], i))
    offsets = [None] * len(sizes)
    x = y = shelf = width = 0
    for i in order:
        if x > 0 and x + widths[i] > limit:
            y += shelf
            x = shelf = 0
        offsets[i] = (x, y)
        x += widths[i]
        shelf = max(shelf, heights[i])
        width = max(width, x)
    return offsets, (width, y + shelf)


def compose(blocks):
    """blocks: [(H_i, W_i, 4) float32 atlases]. Returns (scene image (H, W, 4), offsets, (W, H));
    texels outside every block are 0 with alpha 1."""
    arrays = [np.asarray(b, np.float32) for b in blocks]
    for a in arrays:
        if a.ndim != 3 or a.shape[2] != 4:
            raise VolumeTextureError(f'an atlas block must be (H, W, 4), got {a.shape}')
    offsets, (w, h) = pack_blocks([(a.shape[1], a.shape[0]) for a in arrays])
    if len(arrays) == 1:  # one object: its atlas is the image (no copy)
        return arrays[0], offsets, (w, h)
    out = np.zeros((h, w, 4), np.float32)
    out[..., 3] = 1.0
    for a, (x0, y0) in zip(arrays, offsets):
        out[y0:y0 + a.shape[0], x0:x0 + a.shape[1]] = a
    return out, offsets, (w, h)


# ---------------------------------------------------------------------------------------------
# The image: in memory for the live preview, an OpenEXR sequence for a baked one

def atlas_image(name=IMAGE):
    img = bpy.data.images.get(name)
    if img is None:
        img = bpy.data.images.new(name, 4, 4, alpha=True, float_buffer=True, is_data=True)
    _as_data(img)
    return img


def _as_data(img):
    # Radiance in emission-shader units: no colour transform and no premultiplication. Only set
    # when different: a new colour space regenerates a generated image, which drops its pixels.
    if img.colorspace_settings.name != 'Non-Color':
        img.colorspace_settings.name = 'Non-Color'
    if img.alpha_mode != 'CHANNEL_PACKED':
        img.alpha_mode = 'CHANNEL_PACKED'


def upload(rgba, image=None):
    """rgba: (H, W, 4) float32 texels, row 0 at the bottom. Swaps the image's pixels in memory
    (resizing it when the atlas size changed) and returns the image."""
    a = np.ascontiguousarray(rgba, dtype=np.float32)
    if a.ndim != 3 or a.shape[2] != 4 or a.shape[0] < 1 or a.shape[1] < 1:
        raise VolumeTextureError(f'the atlas must be (H, W, 4), got {a.shape}')
    if not np.isfinite(a).all():
        raise VolumeTextureError('the atlas has non-finite values; not uploaded')
    img = image or atlas_image()
    if img.source != 'GENERATED':
        img.source = 'GENERATED'
        img.filepath = ''
    h, w = a.shape[:2]
    if tuple(img.size) != (w, h):
        img.scale(w, h)
    # A regenerated image (a colour-space change, a file reload) comes back at this size.
    if (img.generated_width, img.generated_height) != (w, h):
        img.generated_width, img.generated_height = w, h
    img.pixels.foreach_set(a.ravel())
    img.update()
    return img


def use_sequence(filepath, frame_start, frame_count, image=None):
    """Reads the atlas from an OpenEXR image sequence: filepath names the file of frame_start
    (e.g. '//lucent/radiance_0001.exr'; the digits are the frame). Every Image Texture node of the
    group plays it from frame_start for frame_count frames."""
    img = image or atlas_image()
    img.source = 'SEQUENCE'
    img.filepath = filepath
    _as_data(img)
    group = preview_group(img)
    for node in group.nodes:
        if node.bl_idname == 'ShaderNodeTexImage':
            node.image_user.frame_start = int(frame_start)
            node.image_user.frame_offset = int(frame_start) - 1
            node.image_user.frame_duration = int(frame_count)
            node.image_user.use_auto_refresh = True
            node.image_user.use_cyclic = False
    return img


def sequence_frame_file(frame, image=None):
    """The absolute path of frame's file in the atlas image sequence, or None when the image is
    not a sequence. The sequence's files are numbered by scene frame (use_sequence's offset)."""
    img = image or bpy.data.images.get(IMAGE)
    if img is None or img.source != 'SEQUENCE' or not img.filepath:
        return None
    path = bpy.path.abspath(img.filepath)
    m = re.search(r'(\d+)(\.[^./\\]+)$', path)
    if m is None:
        return None
    return path[:m.start(1)] + f'{frame:0{len(m.group(1))}d}' + m.group(2)


def sequence_report(objects, frame):
    """{object name: 'hit' | 'missing'}: whether the atlas sequence shows ob's grid at frame (the
    frame's file exists and ob has its placement); {} when no sequence is playing."""
    path = sequence_frame_file(frame)
    if path is None:
        return {}
    there = os.path.isfile(path)
    return {ob.name: 'hit' if there and ob.get(PROP_VOXEL, 0) > 0 else 'missing' for ob in objects}


def ensure_aov(view_layer):
    """Adds the colour AOV 'lucent' to view_layer (idempotent); returns it."""
    for aov in view_layer.aovs:
        if aov.name == AOV:
            aov.type = 'COLOR'
            return aov
    aov = view_layer.aovs.add()
    aov.name = AOV
    aov.type = 'COLOR'
    return aov


# ---------------------------------------------------------------------------------------------
# One frame's write-back: every object's grid into the scene atlas

def grid_entry(ob, result):
    """The write_grids entry of one engine result (a bake with return_volume): the radiance
    volume, the medium mask (solid | surface, as the engine sampled it) and the grid's placement."""
    g = result['grid']
    return {'object': ob, 'volume': result['volume'], 'mask': np.logical_or(g.solid, g.surface),
            'origin': np.asarray(g.origin, np.float64), 'voxel_size': float(g.voxel_size)}


# The live preview rebakes only the objects that changed; the others keep their blocks in the
# scene atlas. {object name: (object, packed block, layout, dims, origin metres, voxel metres)}.
_kept = {}


def forget_grids():
    """Drops the kept blocks (a new file, the preview switched off)."""
    _kept.clear()


def write_grids(entries, pad, pack, unit_scale=1.0, frame=None, exr_path=None, write_exr=None, image=None,
                keep=True):
    """Writes one frame's grids and returns the time each step took (ms).

    entries: [{'object', 'volume' (nx,ny,nz[,C]) radiance, 'mask' (nx,ny,nz) medium flags,
    'origin' (3,) metres, 'voxel_size' metres}]; pad(volume, mask) and pack(volume) -> (rgba,
    layout) are the engine's (lucent_native.pad_grid / pack_slices, through the bridge).
    frame: key the placement there (a sequence). exr_path with write_exr(path, rgba): write the
    atlas to that file (a sequence's frame); otherwise upload it to the in-memory image.
    keep: the atlas also holds the blocks of earlier calls for objects not in entries (the live
    preview); keep=False writes entries alone (a sequence frame holds every object it baked)."""
    times = {}
    t = time.perf_counter()
    fresh = {}
    for e in entries:
        atlas, layout = pack(pad(e['volume'], e['mask']))
        ob = e['object']
        fresh[ob.name] = (ob, atlas, layout, tuple(np.shape(e['volume'])[:3]), e['origin'], e['voxel_size'])
    times['pad_pack_ms'] = (time.perf_counter() - t) * 1e3
    if keep:
        for name in [n for n, v in _kept.items() if n not in fresh and not _alive(v[0])]:
            del _kept[name]
        _kept.update(fresh)
        fresh = dict(_kept)
    items = list(fresh.values())
    t = time.perf_counter()
    rgba, offsets, size = compose([it[1] for it in items])
    times['compose_ms'] = (time.perf_counter() - t) * 1e3
    t = time.perf_counter()
    if exr_path is not None:
        write_exr(exr_path, rgba)
        times['exr_ms'] = (time.perf_counter() - t) * 1e3
    else:
        upload(rgba, image)
        times['upload_ms'] = (time.perf_counter() - t) * 1e3
    t = time.perf_counter()
    for (ob, _, layout, dims, origin, voxel), off in zip(items, offsets):
        set_placement(ob, placement(origin, voxel, dims, layout, off, size, unit_scale), frame)
    times['placement_ms'] = (time.perf_counter() - t) * 1e3
    return times


def _alive(ob):
    try:
        return ob.name in bpy.data.objects
    except ReferenceError:  # the object was removed
        return False


# ---------------------------------------------------------------------------------------------
# The node group

def new_socket(tree, in_out, socket_type, name):
    """A group socket: Blender 4.0 replaced tree.inputs/outputs with tree.interface."""
    if hasattr(tree, 'interface'):  # Blender 4.0+
        return tree.interface.new_socket(name=name, in_out=in_out, socket_type=socket_type)
    coll = tree.inputs if in_out == 'INPUT' else tree.outputs
    return coll.new(socket_type, name)


class _Builder:
    """Small helpers that place math nodes in columns so the group stays readable."""

    def __init__(self, tree):
        self.tree = tree
        self.column = {}

    def node(self, idname, x, **props):
        n = self.tree.nodes.new(idname)
        y = self.column.get(x, 0)
        self.column[x] = y - 180
        n.location = (x * 200, y)
        for k, v in props.items():
            setattr(n, k, v)
        return n

    def link(self, src, dst):
        self.tree.links.new(src, dst)

    def _op(self, idname, x, op, inputs, out):
        n = self.node(idname, x, operation=op)
        for i, v in enumerate(inputs):
            if isinstance(v, bpy.types.NodeSocket):
                self.link(v, n.inputs[i])
            elif v is not None:
                n.inputs[i].default_value = v
        return n.outputs[out]

    def vec(self, x, op, *inputs):
        return self._op('ShaderNodeVectorMath', x, op, inputs, 'Vector')

    def math(self, x, op, *inputs):
        return self._op('ShaderNodeMath', x, op, inputs, 'Value')

    def attribute(self, name, x):
        return self.node('ShaderNodeAttribute', x, attribute_type='OBJECT', attribute_name=name)

    def combine(self, x, a, b):
        n = self.node('ShaderNodeCombineXYZ', x)
        for i, v in enumerate((a, b)):
            if isinstance(v, bpy.types.NodeSocket):
                self.link(v, n.inputs[i])
            else:
                n.inputs[i].default_value = v
        return n.outputs['Vector']


def _slice(b, x, image, k, fxy, base, tile_uv, texel_uv, columns):
    """Bilinear value of slice k (a float socket) at fractional (x, y) fxy = (floor, fraction)."""
    floor_xy, frac = fxy
    row = b.math(x, 'FLOOR', b.math(x, 'DIVIDE', b.math(x, 'ADD', k, 0.5), columns))  # + 1/2: exact floor
    col = b.math(x, 'SUBTRACT', k, b.math(x, 'MULTIPLY', row, columns))
    tile = b.vec(x + 1, 'MULTIPLY_ADD', b.combine(x + 1, col, row), tile_uv, base)
    corner = b.vec(x + 1, 'MULTIPLY_ADD', floor_xy, texel_uv, tile)  # texel centre of (x0, y0)
    texels = []
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        uv = b.vec(x + 2, 'MULTIPLY_ADD', (dx, dy, 0.0), texel_uv, corner) if (dx or dy) else corner
        tex = b.node('ShaderNodeTexImage', x + 3, image=image, interpolation='Closest', extension='EXTEND')
        b.link(uv, tex.inputs['Vector'])
        texels.append(tex.outputs['Color'])
    sep = b.node('ShaderNodeSeparateXYZ', x + 3)
    b.link(frac, sep.inputs['Vector'])
    fx, fy = sep.outputs['X'], sep.outputs['Y']

    def lerp(c0, c1, t):
        return b.vec(x + 4, 'MULTIPLY_ADD', b.vec(x + 4, 'SUBTRACT', c1, c0), t, c0)

    return lerp(lerp(texels[0], texels[1], fx), lerp(texels[2], texels[3], fx), fy)


def preview_group(image=None):
    """The shared 'Lucent Preview Grid' group: Shader in -> Shader + Emission(grid(p) * Strength),
    and the same emission colour to the AOV 'lucent'. Built once; later calls point its Image
    Texture nodes at image (default: the scene atlas IMAGE)."""
    image = image or atlas_image()
    g = bpy.data.node_groups.get(GROUP)
    if g is not None and g.bl_idname == 'ShaderNodeTree':
        for n in g.nodes:
            if n.bl_idname == 'ShaderNodeTexImage' and n.image != image:
                n.image = image
        return g
    g = bpy.data.node_groups.new(GROUP, 'ShaderNodeTree')
    new_socket(g, 'INPUT', 'NodeSocketShader', 'Shader')
    s = new_socket(g, 'INPUT', 'NodeSocketFloat', 'Strength')
    s.default_value = 1.0
    s.min_value = 0.0
    new_socket(g, 'OUTPUT', 'NodeSocketShader', 'Shader')
    b = _Builder(g)
    gi = b.node('NodeGroupInput', -2)
    # World position of the evaluated surface (Object coordinates of whatever the modifiers made).
    tc = b.node('ShaderNodeTexCoord', -1)
    to_world = b.node('ShaderNodeVectorTransform', 0, vector_type='POINT', convert_from='OBJECT',
                      convert_to='WORLD')
    b.link(tc.outputs['Object'], to_world.inputs['Vector'])
    origin, voxel, dims = b.attribute(PROP_ORIGIN, 0), b.attribute(PROP_VOXEL, 0), b.attribute(PROP_DIMS, 0)
    uv0, tile_uv, texel_uv = b.attribute(PROP_UV0, 0), b.attribute(PROP_TILE_UV, 0), b.attribute(PROP_TEXEL_UV, 0)
    # g = (p - origin) / voxel - 1/2, then clamp to the sample lattice [0, dims - 1].
    rel = b.vec(1, 'SUBTRACT', to_world.outputs['Vector'], origin.outputs['Vector'])
    gv = b.vec(1, 'SUBTRACT', b.vec(1, 'DIVIDE', rel, voxel.outputs['Fac']), (0.5, 0.5, 0.5))
    hi = b.vec(1, 'SUBTRACT', dims.outputs['Vector'], (1.0, 1.0, 1.0))
    q = b.vec(2, 'MINIMUM', b.vec(2, 'MAXIMUM', gv, (0.0, 0.0, 0.0)), hi)
    fl = b.vec(2, 'FLOOR', q)
    frac = b.vec(2, 'SUBTRACT', q, fl)
    floor_xy = b.vec(2, 'MULTIPLY', fl, (1.0, 1.0, 0.0))
    sep_fl, sep_fr = b.node('ShaderNodeSeparateXYZ', 3), b.node('ShaderNodeSeparateXYZ', 3)
    sep_dims, sep_uv0 = b.node('ShaderNodeSeparateXYZ', 3), b.node('ShaderNodeSeparateXYZ', 3)
    b.link(fl, sep_fl.inputs['Vector'])
    b.link(frac, sep_fr.inputs['Vector'])
    b.link(dims.outputs['Vector'], sep_dims.inputs['Vector'])
    b.link(uv0.outputs['Vector'], sep_uv0.inputs['Vector'])
    columns = sep_uv0.outputs['Z']
    base = b.vec(3, 'MULTIPLY', uv0.outputs['Vector'], (1.0, 1.0, 0.0))
    k0 = sep_fl.outputs['Z']
    k1 = b.math(3, 'MINIMUM', b.math(3, 'ADD', k0, 1.0), b.math(3, 'SUBTRACT', sep_dims.outputs['Z'], 1.0))
    fxy = (floor_xy, frac)
    c0 = _slice(b, 4, image, k0, fxy, base, tile_uv.outputs['Vector'], texel_uv.outputs['Vector'], columns)
    c1 = _slice(b, 9, image, k1, fxy, base, tile_uv.outputs['Vector'], texel_uv.outputs['Vector'], columns)
    value = b.vec(14, 'MULTIPLY_ADD', b.vec(14, 'SUBTRACT', c1, c0), sep_fr.outputs['Z'], c0)
    # No grid on this object (voxel size 0): no emission, rather than another object's texels.
    has_grid = b.math(14, 'GREATER_THAN', voxel.outputs['Fac'], 0.0)
    scale = b.math(15, 'MULTIPLY', has_grid, gi.outputs['Strength'])
    colour = b.vec(15, 'SCALE', value, None)
    b.link(scale, colour.node.inputs['Scale'])
    em = b.node('ShaderNodeEmission', 16)
    b.link(colour, em.inputs['Color'])
    em.inputs['Strength'].default_value = 1.0
    aov = b.node('ShaderNodeOutputAOV', 16)
    aov.name = AOV  # the AOV's name (3.x shares the property name with the node's)
    b.link(colour, aov.inputs['Color'])
    add = b.node('ShaderNodeAddShader', 17)
    b.link(gi.outputs['Shader'], add.inputs[0])
    b.link(em.outputs['Emission'], add.inputs[1])
    go = b.node('NodeGroupOutput', 18)
    b.link(add.outputs['Shader'], go.inputs['Shader'])
    return g
