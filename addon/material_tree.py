"""A material's shader tree as Cycles sees it -> plain descriptions (issue 12; docs/media.md).

describe_surface() walks the shader nodes that feed the material output Cycles renders (through
Mix Shader, Add Shader, reroutes and Lucent's own preview groups) into the plain dicts that
materials.scattering_part() reads, so the decision "what scatters inside, at which weight" is
tested without Blender (tests/python/test_materials.py). Socket values are the unlinked ones; a
linked Mix factor says so in a note.
"""

from . import materials

# Lucent's preview groups (writeback.GROUP per vertex, volume_texture.GROUP per pixel): the shader
# they wrap is the material's own; named here so that this module does not import the write-back.
PREVIEW_GROUPS = ('Lucent Preview', 'Lucent Preview Grid')
# The custom property writeback.preview_enable puts on the material it adds to a bare object.
KEY_ADDED_MATERIAL = 'lucent_added_material'


def socket_values(node):
    """({socket name: unlinked value}, [names of linked sockets]) of a node's inputs."""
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


def active_output(tree):
    """The Material Output that Cycles renders: the active one targeting All or Cycles first."""
    outs = [n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputMaterial']
    for n in outs:
        if n.is_active_output and n.target in ('ALL', 'CYCLES'):
            return n
    for n in outs:
        if n.is_active_output:
            return n
    return outs[0] if outs else None


def is_added_material(material):
    """True for the material the preview adds to an object that had none: it stands for 'no material'."""
    return material is not None and bool(material.get(KEY_ADDED_MATERIAL))


class _Walker:
    """One walk over a material's shader nodes (version: Blender's, for the Principled conversion;
    notes: what the walk had to approximate)."""

    def __init__(self, version):
        self.version = tuple(version)
        self.notes = []

    def socket(self, sock, seen):
        """The description of what feeds a shader socket (None when unlinked or in a cycle)."""
        links = [l for l in sock.links if not l.is_muted]
        return self.node(links[0].from_node, seen) if links else None

    def node(self, n, seen):
        if n.name in seen:
            return None
        seen = seen | {n.name}
        idname = n.bl_idname
        if idname == 'NodeReroute':
            return self.socket(n.inputs[0], seen)
        shaders = [s for s in n.inputs if s.type == 'SHADER']
        ours = idname == 'ShaderNodeGroup' and n.node_tree is not None and n.node_tree.name in PREVIEW_GROUPS
        if ours or idname == 'ShaderNodeAddShader':
            return {'kind': 'ADD', 'name': n.name, 'inputs': [self.socket(s, seen) for s in shaders]}
        if idname == 'ShaderNodeMixShader':
            if n.mute:  # a muted node passes its first input through
                return self.socket(shaders[0], seen)
            fac = n.inputs['Fac']
            if fac.is_linked:
                self.notes.append(f"the factor of '{n.name}' is linked; its unlinked value "
                                  f"{fac.default_value:.3g} is used")
            return {'kind': 'MIX', 'name': n.name, 'fac': float(fac.default_value),
                    'inputs': [self.socket(s, seen) for s in shaders]}
        if n.mute:
            return None
        if idname == 'ShaderNodeBsdfPrincipled':
            values, _ = socket_values(n)
            sss = materials.principled_subsurface(values, n.subsurface_method, self.version)
            transmission = values.get('Transmission Weight', values.get('Transmission', 0.0))
            return {'kind': 'PRINCIPLED', 'name': n.name, 'type': n.bl_label, 'scatters': sss is not None,
                    'weight': materials.principled_weight(values, self.version), 'node': n,
                    'transmits': float(transmission) >= 1.0 - 1e-6 and float(values.get('Metallic', 0.0)) <= 1e-6,
                    'ior': float(values.get('IOR', 1.45))}
        if idname in TRANSMITTING:  # a boundary that lets light into a volume (docs/media.md)
            values, _ = socket_values(n)
            return {'kind': 'OPAQUE', 'name': n.name, 'type': n.bl_label, 'transmits': True,
                    'ior': float(values.get('IOR', 1.0)) if idname != 'ShaderNodeBsdfTransparent' else 1.0}
        if idname == 'ShaderNodeSubsurfaceScattering':
            values, _ = socket_values(n)
            sss = materials.sss_node_subsurface(values, n.falloff, self.version)
            return {'kind': 'SSS', 'name': n.name, 'type': n.bl_label, 'scatters': sss is not None,
                    'weight': 1.0, 'node': n}
        if idname in VOLUME_NODES:
            values, _ = socket_values(n)
            return {'kind': VOLUME_NODES[idname], 'name': n.name, 'type': n.bl_label, 'inputs': values, 'node': n}
        return {'kind': 'OPAQUE', 'name': n.name, 'type': n.bl_label}


TRANSMITTING = ('ShaderNodeBsdfGlass', 'ShaderNodeBsdfRefraction', 'ShaderNodeBsdfTransparent')
VOLUME_NODES = {'ShaderNodeVolumePrincipled': 'PRINCIPLED_VOLUME', 'ShaderNodeVolumeScatter': 'SCATTER',
                'ShaderNodeVolumeAbsorption': 'ABSORPTION'}


def describe_volume(material, version):
    """(description or None, notes) of the shader tree feeding the Volume of the output Cycles renders."""
    if material is None or not material.use_nodes or material.node_tree is None:
        return None, []
    out = active_output(material.node_tree)
    if out is None or 'Volume' not in out.inputs:
        return None, []
    w = _Walker(version)
    return w.socket(out.inputs['Volume'], frozenset()), w.notes


def describe_surface(material, version):
    """(description or None, notes): the shader tree feeding the Surface of the output Cycles
    renders, as materials.scattering_part() reads it. None: no node tree or nothing linked."""
    if material is None or not material.use_nodes or material.node_tree is None:
        return None, []
    out = active_output(material.node_tree)
    if out is None:
        return None, []
    w = _Walker(version)
    return w.socket(out.inputs['Surface'], frozenset()), w.notes


def scattering_node(material, version):
    """(kind 'PRINCIPLED' | 'SSS' | None, node, weight, notes) of a material: the subsurface node
    that Lucent bakes and the weight the material's Mix factors give it; kind None when nothing in
    the material scatters inside (notes say what is there instead)."""
    desc, notes = describe_surface(material, version)
    if material is not None and (not material.use_nodes or material.node_tree is None):
        return None, None, 0.0, ["nothing scatters inside: it does not use nodes (Cycles renders it diffuse)"]
    leaf, weight, more = materials.scattering_part(desc)
    if leaf is None:
        return None, None, 0.0, notes + more
    return leaf['kind'], leaf['node'], weight, notes + more


def _volume_info(material, version, scale, name, notes):
    """(medium, 'VOLUME', the Principled Volume node or None) when material's Volume output is a
    medium that light reaches: its Surface is unlinked (no boundary, ior 1) or lets light through
    (materials.volume_boundary: the ior of the refracting surface); None otherwise (with a note when
    a volume sits behind a surface that does not let light in)."""
    desc, walk_notes = describe_volume(material, version)
    if desc is None:
        return None
    surface, _ = describe_surface(material, version)
    boundary = materials.volume_boundary(surface)
    if boundary is None:
        notes.append(f"material '{name}': its Volume is behind a surface that does not let light in; "
                     f"a volume is baked under an unlinked Surface or a Glass, Refraction, Transparent or fully "
                     f"transmitting Principled surface")
        return None
    medium, more = materials.volume_medium(desc, scale)
    if medium is not None:
        medium['ior'] = boundary
    if medium is not None:  # the volume is what scatters: the surface's "nothing scatters" goes
        notes[:] = [n for n in notes if "nothing scatters inside" not in n]
    notes += [f"material '{name}': {n}" for n in walk_notes + more]
    if medium is None:
        return None
    leaves = materials.weighted_leaves(desc)[0]
    single = leaves[0][1]['node'] if len(leaves) == 1 and leaves[0][1]['kind'] == 'PRINCIPLED_VOLUME' else None
    return medium, 'VOLUME', single


def material_info(material, version, scale, density_scale=1.0):
    """What one material slot bakes, as a dict:
      medium  the engine medium dict (the default medium for no material, the opaque one when
              nothing scatters);
      notes   messages naming the material;
      opaque  True when the material has nothing that scatters inside (the object is not baked
              if no slot scatters), False for no material or the preview's stand-in;
      weight  the scattering node's weight in the material's Mix Shaders (1 without a mix);
      kind, node  the node baked: 'PRINCIPLED' | 'SSS' and the subsurface node, or 'VOLUME' and
              the Principled Volume node when it is the only volume closure (else None), or None;
      material    the material itself."""
    name = material.name if material is not None else ''
    info = {'opaque': False, 'weight': 1.0, 'kind': None, 'node': None, 'material': material}
    if material is None or is_added_material(material):
        medium = dict(materials.DEFAULT_MEDIUM)
        notes = ["no material: default medium (1 cm mean free path)"]
    else:
        kind, node, weight, walk_notes = scattering_node(material, version)
        notes = [f"material '{name}': {n}" for n in walk_notes]
        volume = _volume_info(material, version, scale, name, notes) if kind is None else None
        if volume is not None:
            medium, kind, node = volume
            info.update(kind=kind, node=node)
        elif kind is None:
            medium = {'sigma_t': (materials.SIGMA_T_OPAQUE,) * 3, 'albedo': (0.0,) * 3, 'anisotropy': 0.0,
                      'ior': 1.45}
            info.update(opaque=True, weight=0.0)
        else:
            values, _ = socket_values(node)
            method = node.subsurface_method if kind == 'PRINCIPLED' else node.falloff
            medium, conv = materials.medium_from_node(kind, values, method, version, scale)
            notes += [f"material '{name}': {n}" for n in conv]
            # Linked inputs: media.textured_material decides whether they are evaluated.
            info.update(kind=kind, node=node, weight=weight)
    if density_scale != 1.0:
        medium['sigma_t'] = tuple(min(s * density_scale, materials.SIGMA_T_OPAQUE) for s in medium['sigma_t'])
    info.update(medium=medium, notes=notes)
    return info
