"""Textured subsurface inputs, evaluated by Blender itself (issue 12; docs/media.md).

The shader nodes that feed a linked input of the baked subsurface node (Subsurface Color, Radius,
Subsurface, IOR, Anisotropy; the Subsurface Scattering node's Color, Radius, Scale, IOR,
Anisotropy) are rebuilt as a Geometry Nodes group: Blender 3.4's Geometry Nodes run the same
texture and math nodes as its shaders (one implementation, the multi-function nodes), so the group
gives the value Cycles computes at the same point. Texture Coordinate > Object becomes Position
(the points are rest-pose object coordinates) and > Generated the position in the mesh's texture
space; a procedural texture whose Vector is unlinked reads Generated, as in a shader. The group is
evaluated on the rest-pose lattice of media.py (fields.evaluate_field), so the medium follows the
deformed mesh like a Geometry Nodes field source.

A node that has no Geometry Nodes counterpart here (UV and the other coordinates, Attribute, an
Image Texture by UV, a node group...) is not evaluated: the input it feeds takes its unlinked value,
with a note naming the node.
"""

import bpy

from . import fields

# Nodes that Geometry Nodes has under the same identifier, with the same sockets and settings.
SAME = ('ShaderNodeTexNoise', 'ShaderNodeTexVoronoi', 'ShaderNodeTexWave', 'ShaderNodeTexMusgrave',
        'ShaderNodeTexGradient', 'ShaderNodeTexMagic', 'ShaderNodeTexChecker', 'ShaderNodeTexBrick',
        'ShaderNodeTexWhiteNoise', 'ShaderNodeValToRGB', 'ShaderNodeMapRange', 'ShaderNodeMath',
        'ShaderNodeVectorMath', 'ShaderNodeMix', 'ShaderNodeMixRGB', 'ShaderNodeSeparateXYZ',
        'ShaderNodeCombineXYZ', 'ShaderNodeSeparateRGB', 'ShaderNodeCombineRGB', 'ShaderNodeClamp',
        'ShaderNodeFloatCurve', 'ShaderNodeRGBCurve', 'ShaderNodeVectorCurve', 'ShaderNodeValue',
        'ShaderNodeVectorRotate')
# Shader nodes rebuilt from other Geometry Nodes (the 3.4 Separate/Combine Color of shaders is the
# legacy Separate/Combine RGB in Geometry Nodes; Mapping is a rotation and vector arithmetic).
MAPPED = {'ShaderNodeSeparateColor': 'ShaderNodeSeparateRGB', 'ShaderNodeCombineColor': 'ShaderNodeCombineRGB'}
TEXTURES = ('ShaderNodeTexNoise', 'ShaderNodeTexVoronoi', 'ShaderNodeTexWave', 'ShaderNodeTexMusgrave',
            'ShaderNodeTexGradient', 'ShaderNodeTexMagic', 'ShaderNodeTexChecker', 'ShaderNodeTexBrick',
            'ShaderNodeTexWhiteNoise')
SUPPORTED = SAME + tuple(MAPPED) + ('ShaderNodeTexCoord', 'ShaderNodeMapping', 'ShaderNodeTexImage', 'NodeReroute')
# The baked node's inputs that are evaluated, by node kind.
TEXTURED_INPUTS = {
    'PRINCIPLED': ('Base Color', 'Subsurface', 'Subsurface Weight', 'Subsurface Scale', 'Subsurface Radius',
                   'Subsurface Color', 'Subsurface IOR', 'IOR', 'Subsurface Anisotropy'),
    'SSS': ('Color', 'Scale', 'Radius', 'IOR', 'Anisotropy'),
    'VOLUME': ('Color', 'Density', 'Anisotropy', 'Absorption Color'),  # a Principled Volume
}
_SKIP_PROPS = {'name', 'label', 'location', 'width', 'width_hidden', 'height', 'select', 'show_options',
               'show_preview', 'hide', 'mute', 'show_texture', 'use_custom_color', 'color', 'parent', 'image'}
_OUTPUT_TYPES = {'RGBA': 'NodeSocketColor', 'VECTOR': 'NodeSocketVector', 'VALUE': 'NodeSocketFloat'}


class _Unsupported(Exception):
    def __init__(self, node, why=''):
        super().__init__(node.name)
        self.node, self.why = node, why


def linked_inputs(kind, node):
    """The evaluated inputs of the baked node that are linked (names, in socket order)."""
    names = TEXTURED_INPUTS.get(kind, ())
    if node is None:
        return []
    return [s.name for s in node.inputs if s.name in names and s.enabled and
            any(not lk.is_muted for lk in s.links)]


def _copy_settings(src, dst):
    for p in src.bl_rna.properties:
        if p.is_readonly or p.identifier in _SKIP_PROPS or p.identifier.startswith('bl_'):
            continue
        if p.type in ('ENUM', 'BOOLEAN', 'INT', 'FLOAT'):
            try:
                setattr(dst, p.identifier, getattr(src, p.identifier))
            except (AttributeError, TypeError, ValueError):
                pass  # a setting the other node type does not have
    if src.bl_idname == 'ShaderNodeValToRGB':
        a, b = src.color_ramp, dst.color_ramp
        b.color_mode, b.interpolation, b.hue_interpolation = a.color_mode, a.interpolation, a.hue_interpolation
        while len(b.elements) > 1:
            b.elements.remove(b.elements[-1])
        b.elements[0].position, b.elements[0].color = a.elements[0].position, a.elements[0].color
        for e in list(a.elements)[1:]:
            b.elements.new(e.position).color = e.color
    mapping = getattr(src, 'mapping', None)
    if mapping is not None:
        m = dst.mapping
        m.use_clip, m.clip_min_x, m.clip_min_y = mapping.use_clip, mapping.clip_min_x, mapping.clip_min_y
        m.clip_max_x, m.clip_max_y = mapping.clip_max_x, mapping.clip_max_y
        m.black_level, m.white_level = mapping.black_level, mapping.white_level
        for ca, cb in zip(mapping.curves, m.curves):
            while len(cb.points) < len(ca.points):
                cb.points.new(0.0, 0.0)
            while len(cb.points) > len(ca.points):
                cb.points.remove(cb.points[-1])
            for pa, pb in zip(ca.points, cb.points):
                pb.location, pb.handle_type = tuple(pa.location), pa.handle_type
        m.update()


class _Translator:
    """Rebuilds the shader nodes feeding one input as Geometry Nodes in `tree` (memoized per output
    socket, so a node shared by two inputs is made once)."""

    def __init__(self, tree, mesh, notes, where, surface=False):
        self.tree, self.mesh, self.notes, self.where, self.surface = tree, mesh, notes, where, surface
        self.made = {}
        self._generated = None

    def attribute(self, name, data_type):
        """A named attribute of the mesh (surface mode: the group runs on the mesh itself)."""
        n = self.new('GeometryNodeInputNamedAttribute', data_type=data_type)
        n.inputs['Name'].default_value = name
        return next(s for s in n.outputs if s.enabled)

    def uv(self, node, name=''):
        """The UV map `name` (default: the active render one) that node reads."""
        uv = name or next((u.name for u in self.mesh.uv_layers if u.active_render), '')
        if not uv:
            raise _Unsupported(node, "the mesh has no UV map")
        return self.attribute(uv, 'FLOAT_VECTOR')

    def new(self, idname, **settings):
        n = self.tree.nodes.new(idname)
        for k, v in settings.items():
            setattr(n, k, v)
        return n

    def generated(self):
        """Generated texture coordinates: the position in the mesh's texture space, 0..1 over
        texspace_location +- texspace_size (the bounding box of the rest mesh with auto texture space)."""
        if self._generated is None:
            loc, size = tuple(self.mesh.texspace_location), tuple(self.mesh.texspace_size)
            pos = self.new('GeometryNodeInputPosition')
            sub = self.new('ShaderNodeVectorMath', operation='SUBTRACT')
            sub.inputs[1].default_value = tuple(lo - s for lo, s in zip(loc, size))
            div = self.new('ShaderNodeVectorMath', operation='DIVIDE')  # safe divide: a flat axis gives 0
            div.inputs[1].default_value = tuple(2.0 * s for s in size)
            self.tree.links.new(pos.outputs[0], sub.inputs[0])
            self.tree.links.new(sub.outputs[0], div.inputs[0])
            self._generated = div.outputs[0]
        return self._generated

    def feed(self, src_input, dst_input, texture_vector=False):
        """Sets dst_input like src_input: linked to the rebuilt upstream, or its unlinked value. An
        unsupported node upstream leaves the unlinked value, with a note."""
        links = [lk for lk in src_input.links if not lk.is_muted]
        if links:
            try:
                self.tree.links.new(self.output(links[0].from_socket), dst_input)
                return
            except _Unsupported as e:
                why = f" ({e.why})" if e.why else ''
                self.notes.append(f"{self.where}: node '{e.node.name}' ({e.node.bl_label}){why} is not evaluated; "
                                  f"'{src_input.node.name}' > {src_input.name} takes its unlinked value")
        if texture_vector:  # a procedural texture without coordinates reads Generated, as in Cycles
            self.tree.links.new(self.generated(), dst_input)
        elif hasattr(src_input, 'default_value') and hasattr(dst_input, 'default_value'):
            v = src_input.default_value
            try:
                dst_input.default_value = tuple(v)
            except TypeError:
                dst_input.default_value = v

    def output(self, sock):
        key = (sock.node.name, sock.identifier)
        if key not in self.made:
            self.made[key] = self._output(sock.node, sock)
        return self.made[key]

    def _output(self, n, sock):
        idname = n.bl_idname
        if n.mute:
            raise _Unsupported(n, "muted")
        if idname == 'NodeReroute':
            links = [lk for lk in n.inputs[0].links if not lk.is_muted]
            if not links:
                raise _Unsupported(n, "unlinked reroute")
            return self.output(links[0].from_socket)
        if idname == 'ShaderNodeTexCoord':
            if sock.name == 'Object' and n.object is None:
                return self.new('GeometryNodeInputPosition').outputs[0]
            if sock.name == 'Generated':
                return self.generated()
            if sock.name == 'UV' and self.surface:
                return self.uv(n)
            raise _Unsupported(n, f"{sock.name} coordinates")
        if self.surface and idname == 'ShaderNodeUVMap' and not n.from_instancer:
            return self.uv(n, n.uv_map)
        if self.surface and idname == 'ShaderNodeAttribute' and n.attribute_type == 'GEOMETRY' and sock.name != 'Alpha':
            kind = {'Color': 'FLOAT_COLOR', 'Vector': 'FLOAT_VECTOR', 'Fac': 'FLOAT'}[sock.name]
            return self.attribute(n.attribute_name, kind)
        if idname == 'ShaderNodeMapping':
            return self._mapping(n)
        if idname == 'ShaderNodeTexImage':
            return self._image(n, sock)
        if idname in SAME or idname in MAPPED:
            if idname in MAPPED and getattr(n, 'mode', 'RGB') != 'RGB':
                raise _Unsupported(n, f"{n.mode} mode")
            g = self.new(MAPPED.get(idname, idname))
            _copy_settings(n, g)
            by_id = idname not in MAPPED  # the same node: sockets by identifier; a mapped one: by position
            for i, s in enumerate(n.inputs):
                if by_id:
                    d = next((x for x in g.inputs if x.identifier == s.identifier), None) if s.enabled else None
                else:
                    d = g.inputs[i] if i < len(g.inputs) else None
                if d is not None:
                    self.feed(s, d, texture_vector=idname in TEXTURES and s.identifier == 'Vector')
            if by_id:
                return next(x for x in g.outputs if x.identifier == sock.identifier)
            return g.outputs[list(n.outputs).index(sock)]
        raise _Unsupported(n)

    def _mapping(self, n):
        """Blender's Mapping: Point R(v S) + L, Texture R^-1 (v - L) / S, Vector R(v S),
        Normal normalize(R(v / S)); R the XYZ Euler rotation (node_shader_mapping.cc)."""
        t = n.vector_type
        vec = n.inputs['Vector']
        rot = self.new('ShaderNodeVectorRotate', rotation_type='EULER_XYZ', invert=t == 'TEXTURE')
        self.feed(n.inputs['Rotation'], rot.inputs['Rotation'])
        scale = self.new('ShaderNodeVectorMath', operation='DIVIDE' if t in ('TEXTURE', 'NORMAL') else 'MULTIPLY')
        self.feed(n.inputs['Scale'], scale.inputs[1])
        if t == 'TEXTURE':
            sub = self.new('ShaderNodeVectorMath', operation='SUBTRACT')
            self.feed(vec, sub.inputs[0])
            self.feed(n.inputs['Location'], sub.inputs[1])
            self.tree.links.new(sub.outputs[0], rot.inputs['Vector'])
            self.tree.links.new(rot.outputs[0], scale.inputs[0])
            return scale.outputs[0]
        self.feed(vec, scale.inputs[0])
        self.tree.links.new(scale.outputs[0], rot.inputs['Vector'])
        if t == 'POINT':
            add = self.new('ShaderNodeVectorMath', operation='ADD')
            self.tree.links.new(rot.outputs[0], add.inputs[0])
            self.feed(n.inputs['Location'], add.inputs[1])
            return add.outputs[0]
        if t == 'NORMAL':
            norm = self.new('ShaderNodeVectorMath', operation='NORMALIZE')
            self.tree.links.new(rot.outputs[0], norm.inputs[0])
            return norm.outputs[0]
        return rot.outputs[0]

    def _image(self, n, sock):
        if n.image is None:
            raise _Unsupported(n, "no image")
        by_uv = not any(not lk.is_muted for lk in n.inputs['Vector'].links)
        if by_uv and not self.surface:
            raise _Unsupported(n, "UV coordinates")
        if n.projection != 'FLAT':
            raise _Unsupported(n, f"{n.projection} projection")
        g = self.new('GeometryNodeImageTexture')
        g.inputs['Image'].default_value = n.image
        for k in ('interpolation', 'extension'):
            try:
                setattr(g, k, getattr(n, k))
            except (TypeError, ValueError):
                raise _Unsupported(n, f"{k} {getattr(n, k)}") from None
        if by_uv:  # an Image Texture without coordinates reads the active render UV map
            self.tree.links.new(self.uv(n), g.inputs['Vector'])
        else:
            self.feed(n.inputs['Vector'], g.inputs['Vector'])
        return g.outputs['Color' if sock.name == 'Color' else 'Alpha']


def _upstream(sock, seen):
    for lk in sock.links:
        n = lk.from_node
        if lk.is_muted or n.name in seen:
            continue
        seen.add(n.name)
        yield n, lk.from_socket
        for s in n.inputs:
            yield from _upstream(s, seen)


def needs_surface(kind, node):
    """True when a linked input of the baked node reads the surface: UV coordinates (Texture
    Coordinate > UV, UV Map, an Image Texture without a Vector) or a mesh attribute."""
    seen = set()
    for name in linked_inputs(kind, node):
        sock = next(s for s in node.inputs if s.name == name and s.enabled)
        for n, out in _upstream(sock, seen):
            if n.bl_idname in ('ShaderNodeUVMap', 'ShaderNodeAttribute'):
                return True
            if n.bl_idname == 'ShaderNodeTexCoord' and out.name == 'UV':
                return True
            if n.bl_idname == 'ShaderNodeTexImage' and not n.inputs['Vector'].is_linked:
                return True
    return False


def input_group(node, name, mesh, notes, where, surface=False):
    """A Geometry Nodes field group whose output is what node's input `name` receives in the shader
    (named .lucent_input; the caller removes it), or None when nothing upstream can be evaluated
    (notes say which node)."""
    sock = next(s for s in node.inputs if s.name == name and s.enabled)
    tree = bpy.data.node_groups.new('.lucent_input', 'GeometryNodeTree')
    tree.outputs.new(_OUTPUT_TYPES.get(sock.type, 'NodeSocketFloat'), name)
    out = tree.nodes.new('NodeGroupOutput')
    tr = _Translator(tree, mesh, notes, where, surface)
    before = len(notes)
    tr.feed(sock, out.inputs[0])
    if not out.inputs[0].is_linked:
        bpy.data.node_groups.remove(tree)
        if len(notes) == before:
            notes.append(f"{where}: {name} could not be evaluated; its unlinked value is used")
        return None
    return tree


def evaluate_inputs(kind, node, mesh, points, where):
    """({input name: values (N,) or (N,3)}, notes): the linked inputs of the baked node evaluated
    at points (N,3), rest-pose object coordinates (Blender units), or with points=None on the
    vertices of mesh itself (surface mode: UV maps and attributes are read from it). Inputs that
    cannot be evaluated are left out (their unlinked values apply) and named in notes."""
    notes, values = [], {}
    for name in linked_inputs(kind, node):
        before = {g.name for g in bpy.data.node_groups}
        try:
            tree = input_group(node, name, mesh, notes, where, surface=points is None)
            if tree is None:
                continue
            if points is None:
                vals, _ = fields.evaluate_field_on_mesh(tree, mesh)
            else:
                vals, _ = fields.evaluate_field(tree, points)
        except fields.MediaError:
            raise  # NaN values: the medium cannot be used (a message for the user)
        except (RuntimeError, TypeError, ValueError, AttributeError, KeyError, StopIteration) as e:
            # A node setting that the rebuild does not know: fall back, never break the bake.
            notes.append(f"{where}: {name} could not be evaluated ({type(e).__name__}: {e}); its unlinked value is "
                         f"used")
            continue
        finally:
            for g in [g for g in bpy.data.node_groups if g.name not in before]:  # the rebuilt group, always
                bpy.data.node_groups.remove(g)
        values[name] = vals
    return values, notes
