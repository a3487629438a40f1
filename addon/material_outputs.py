"""Where the preview sits in a material: Lucent's own Material Output nodes, one per engine that
shows Lucent, so that no engine counts the light under the surface twice.

Blender renders a material through the output that targets the engine before one that targets
All (ntreeShaderOutputNode in node_shader_tree.cc). The preview therefore leaves the material's
own output alone and adds 'Lucent Output', target EEVEE, fed by the 'Lucent Preview' group
(the material's shader + Lucent's radiance as emission):

  * EEVEE renders Lucent in place of its own Subsurface Translucency (Material > Settings), which
    is switched off while the preview is on and restored after;
  * Cycles renders the material's own output, its own subsurface, and ignores Lucent's emission,
    unless Scene > Lucent > Lucent in Cycles adds 'Lucent Output Cycles', target CYCLES.

uninstall() removes exactly what install() added, so the material is left as it was."""

NODE_NAME = 'Lucent Preview'
OUTPUTS = {'EEVEE': 'Lucent Output', 'CYCLES': 'Lucent Output Cycles'}
# Custom properties on the group node: what install() changed, for uninstall() to restore.
KEY_SSS = 'lucent_sss_translucency'
KEY_ACTIVE = 'lucent_active_output'


def _outputs(tree):
    return [n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputMaterial']


def engine_output(tree, target, own=False):
    """The Material Output that the engine target ('EEVEE' or 'CYCLES') renders: one that targets
    it (the active one first) before one that targets All. own=False leaves Lucent's outputs out
    (the material's own wiring). None when the tree has none."""
    best = None
    for n in _outputs(tree):
        if not own and n.name in OUTPUTS.values():
            continue
        if n.target not in (target, 'ALL'):
            continue
        if best is None or (best.target == 'ALL' and n.target == target) or (
                best.target == n.target and n.is_active_output and not best.is_active_output):
            best = n
    return best


def _link_same(tree, src_out, dst_out, name):
    sock = src_out.inputs[name] if src_out is not None else None
    if sock is not None and sock.is_linked:
        tree.links.new(sock.links[0].from_socket, dst_out.inputs[name])


def _lucent_output(tree, target, node, own):
    """Lucent's output for target, fed by the group node; Volume and Displacement as the
    material's own output has them."""
    out = tree.nodes.get(OUTPUTS[target])
    if out is None:
        out = tree.nodes.new('ShaderNodeOutputMaterial')
        out.name = out.label = OUTPUTS[target]
    out.target = target
    offset = 200 if target == 'EEVEE' else 400
    out.location = (node.location.x + 250, node.location.y + offset - 200)
    tree.links.new(node.outputs['Shader'], out.inputs['Surface'])
    for name in ('Volume', 'Displacement'):
        _link_same(tree, own, out, name)
    if own is not None and own.target == target:
        # The material has an output for this very engine: ties go to the active output.
        node[KEY_ACTIVE] = node.get(KEY_ACTIVE) or next((n.name for n in _outputs(tree) if n.is_active_output), '')
        out.is_active_output = True
    return out


def install(material, group, strength=1.0, cycles=False):
    """Adds (or updates) the group node and Lucent's outputs in material. group: the preview node
    group (writeback._group). cycles: also show Lucent in Cycles. Returns True if the material's
    nodes changed (not for a new strength alone)."""
    if not material.use_nodes:
        material.use_nodes = True
    tree = material.node_tree
    node = tree.nodes.get(NODE_NAME)
    changed = node is None
    own = engine_output(tree, 'EEVEE')
    if node is None:
        node = tree.nodes.new('ShaderNodeGroup')
        node.name = node.label = NODE_NAME
        x, y = (own.location.x, own.location.y) if own is not None else (300.0, 0.0)
        node.location = (x, y + 250)
        node[KEY_SSS] = bool(material.use_sss_translucency)
        material.use_sss_translucency = False
    if node.node_tree != group:
        node.node_tree = group
        changed = True
    node.inputs['Strength'].default_value = strength
    shader = own.inputs['Surface'] if own is not None else None
    if shader is not None and shader.is_linked and not node.inputs['Shader'].is_linked:
        tree.links.new(shader.links[0].from_socket, node.inputs['Shader'])
    for target in ('EEVEE', 'CYCLES'):
        has = OUTPUTS[target] in tree.nodes
        if target == 'EEVEE' or cycles:
            if not has:
                changed = True
                _lucent_output(tree, target, node, engine_output(tree, target))
        elif has:
            tree.nodes.remove(tree.nodes[OUTPUTS[target]])
            changed = True
    return changed


def set_strength(material, strength):
    """The group node's Strength (Scene > Lucent > Preview Intensity), if material has it."""
    node = material.node_tree.nodes.get(NODE_NAME) if material and material.node_tree else None
    if node is not None and node.inputs['Strength'].default_value != strength:
        node.inputs['Strength'].default_value = strength


def uninstall(material):
    """Removes the group node and Lucent's outputs and restores what install() changed. A file
    from before the outputs had the group inline before the material's own output: that link is
    given back to the shader that feeds the group. Returns True if the material changed."""
    if material is None or material.node_tree is None:
        return False
    tree = material.node_tree
    node = tree.nodes.get(NODE_NAME)
    if node is None:
        return False
    src = node.inputs['Shader'].links[0].from_socket if node.inputs['Shader'].is_linked else None
    inline = [l.to_socket for l in node.outputs['Shader'].links if l.to_node.name not in OUTPUTS.values()]
    material.use_sss_translucency = bool(node.get(KEY_SSS, material.use_sss_translucency))
    active = tree.nodes.get(node.get(KEY_ACTIVE, ''))
    for name in OUTPUTS.values():
        if name in tree.nodes:
            tree.nodes.remove(tree.nodes[name])
    tree.nodes.remove(node)
    if src is not None:
        for sock in inline:
            tree.links.new(src, sock)
    if active is not None:
        active.is_active_output = True
    return True
