"""Cheap, stable descriptions of Blender data for cache keys: node trees and digests of mixed values.

No bpy import: these functions only read the attributes of the data they are given."""

import hashlib
import json

import numpy as np


def digest(*parts):
    """A 128-bit hex digest of numpy arrays (shape and bytes) and JSON-able values, in order."""
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(str(p.shape).encode())
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()


def tree_signature(tree, seen=None):
    """Every node's type, input values and enum settings, and every link, of a node tree and the
    groups inside it (JSON-able; None for no tree). Editing any value changes it."""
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
        image = getattr(n, 'image', None)
        if image is not None:  # an Environment or Image Texture: which image, and whether it was edited
            props['image'] = [image.name, image.filepath, bool(image.is_dirty)]
        sub = tree_signature(n.node_tree, seen) if getattr(n, 'node_tree', None) is not None else None
        nodes.append((n.name, n.bl_idname, vals, props, sub))
    links = sorted((lk.from_node.name, lk.from_socket.identifier, lk.to_node.name, lk.to_socket.identifier)
                   for lk in tree.links)
    return [nodes, links]
