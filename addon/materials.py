"""Blender subsurface settings -> engine media (sigma_t, single-scattering albedo, g, ior) per channel.

Pure Python: no bpy, no numpy. gather.py reads the node sockets into plain dicts and calls
principled_medium() / sss_node_medium(); tests/python/test_materials.py tests this file directly.

The conversion is the one Cycles applies for the Blender version and method at hand
(docs/materials.md gives the derivation and the sources):

  radius r_c  ->  mean free path d_c            (Cycles bssrdf_setup_radius)
      Christensen-Burley, Random Walk (Fixed Radius) [3.x] = Random Walk [4.0-5.1],
      Random Walk (Legacy) [5.2+]:                      d = r / (4 pi)
      Random Walk [3.x] = Random Walk (Skin) [4.0+]:    d = r * sqrt(3 (1 - alpha'(A, eta)))
                                                        (alpha' from Jensen's dipole Rd, bisection)
      Random Walk (new) [5.2]:                          d = r / (4 pi)
      Random Walk (new) [5.3+]:                         d = r
  (d, A, g)   ->  sigma_t, alpha                   (Cycles subsurface_random_walk_remap)
      Chiang-Kutz-Burley 2016 fit, extended to g by Wrenninge-Villemin-Hery:
          alpha = (1 - A^1/4) a(g) atan(b(g) A)^c(g) + A^1/4 d(g) atan(e(g) A)^f(g)
          sigma_t = 1 / (d (1 - g))
      new Random Walk (5.2+) and g < 0 in 5.2+: van de Hulst / d'Eon Eq. 53.7:
          s = 4.09712 + 4.20863 A - sqrt(9.59217 + 41.6808 A + 17.7126 A^2)
          alpha = (1 - s^2) / (1 - g s^2),  sigma_t = 1 / d

Lengths: Blender's radius is in scene units; the engine works in metres, so sigma_t is divided by
the scene's unit scale (metres per scene unit).
"""

import math

# Cycles treats channels with radius below this as plain diffuse (BSSRDF_MIN_RADIUS). A diffuse
# channel lets no light through; the engine needs a finite sigma_t, so it gets SIGMA_T_OPAQUE.
MIN_RADIUS = 1e-8
SIGMA_T_OPAQUE = 1.0e6  # 1/m: a 1 micrometre mean free path, opaque at any voxel size we use
ALPHA_MAX = 0.999999     # Cycles' clamp "because of numerical precision"

# Canonical methods (version independent names used below and in docs/materials.md).
BURLEY = 'BURLEY'
RW_FIXED = 'RW_FIXED'          # d = r/(4 pi), CKB albedo inversion
RW_SKIN = 'RW_SKIN'            # albedo- and IOR-adjusted radius, CKB albedo inversion
RW_VDH_4PI = 'RW_VDH_4PI'      # 5.2: van de Hulst inversion, d = r/(4 pi)
RW_VDH = 'RW_VDH'              # 5.3+: van de Hulst inversion, d = r

DEFAULT_MEDIUM = {'sigma_t': (100.0, 100.0, 100.0), 'albedo': (0.0, 0.0, 0.0), 'anisotropy': 0.0, 'ior': 1.4}


class MaterialError(ValueError):
    """A node setting that cannot be converted (an unknown method, a malformed value)."""


def version_tuple(version):
    """(major, minor) from bpy.app.version-like input."""
    v = tuple(int(x) for x in version)
    return v[:2] if len(v) >= 2 else (v[0], 0)


def is_v4_principled(version):
    """Principled BSDF v2 (Subsurface Weight / Scale, no Subsurface Color) from 4.0 on."""
    return version_tuple(version) >= (4, 0)


def canonical_method(identifier, version):
    """Map a subsurface_method / falloff enum identifier of the given Blender version to a canonical
    method. The same identifier means different things across versions: 'RANDOM_WALK' is the
    albedo-adjusted ('skin') walk in 3.x and the fixed-radius walk in 4.0+."""
    v = version_tuple(version)
    ident = str(identifier).upper()
    if ident == 'BURLEY':
        return BURLEY
    if v < (4, 0):
        if ident == 'RANDOM_WALK_FIXED_RADIUS':
            return RW_FIXED
        if ident == 'RANDOM_WALK':
            return RW_SKIN
        # 2.8x-2.9x also had CUBIC/GAUSSIAN/CHRISTENSEN on the SSS node; 3.0 versioning maps old
        # files to Burley, and so do we.
        if ident in ('CUBIC', 'GAUSSIAN', 'CHRISTENSEN'):
            return BURLEY
    else:
        if ident == 'RANDOM_WALK_SKIN':
            return RW_SKIN
        if ident in ('RANDOM_WALK_LEGACY', 'RANDOM_WALK_FIXED_RADIUS'):
            return RW_FIXED
        if ident == 'RANDOM_WALK':
            if v >= (5, 3):
                return RW_VDH
            if v >= (5, 2):
                return RW_VDH_4PI
            return RW_FIXED
    raise MaterialError(f"unknown subsurface method '{identifier}' for Blender {v[0]}.{v[1]}")


# ---------------------------------------------------------------------------------------------
# Building blocks, one formula each.

def fresnel_diffuse_reflectance(eta):
    """F_dr(eta), Egan-Hilgeman fit as Cycles writes it: -1.440/eta^2 + 0.710/eta + 0.668 + 0.0636 eta."""
    inv = 1.0 / eta
    return inv * (-1.440 * inv + 0.710) + 0.668 + 0.0636 * eta


def dipole_rd(alpha_prime, fourthirds_a):
    """Jensen et al. 2001 total diffuse reflectance of the dipole for reduced albedo alpha'."""
    s = math.sqrt(3.0 * (1.0 - alpha_prime))
    return 0.5 * alpha_prime * (1.0 + math.exp(-fourthirds_a * s)) * math.exp(-s)


def dipole_alpha_prime(rd, fourthirds_a):
    """Inverse of dipole_rd by 12 bisection steps on [0, 1], with Cycles' end cases, so that the
    radius adjustment matches Cycles to float precision rather than to an exact root."""
    if rd < 1e-4:
        return 0.0
    if rd >= 0.995:
        return 0.999999
    x0, x1 = 0.0, 1.0
    xmid = 0.5
    for _ in range(12):
        xmid = 0.5 * (x0 + x1)
        if dipole_rd(xmid, fourthirds_a) < rd:
            x0 = xmid
        else:
            x1 = xmid
    return xmid


def skin_radius_factor(albedo, eta):
    """Random Walk (Skin) / 3.x Random Walk: d = r * sqrt(3 (1 - alpha')) with Rd(alpha') = A."""
    f_dr = fresnel_diffuse_reflectance(eta)
    fourthirds_a = (4.0 / 3.0) * (1.0 + f_dr) / (1.0 - f_dr)
    ap = dipole_alpha_prime(albedo, fourthirds_a)
    return math.sqrt(3.0 * (1.0 - ap))


def _poly(c, g):
    return sum(ci * g ** i for i, ci in enumerate(c))


# Wrenninge, Villemin, Hery 2017, "Path traced subsurface scattering using anisotropic phase functions
# and non-exponential free flights" (Pixar TM 17-07): the coefficients of Chiang et al. 2016's fit
# as 7th-order polynomials in g (the same numbers Cycles uses).
_CKB_A = (1.8260523782, -1.28451056436, -1.79904629312, 9.19393289202, -22.8215585862, 32.0234874259,
          -23.6264803333, 7.21067002658)
_CKB_B_EXP = (0.0, 31.1491581433, -201.847017512, 841.576016723, -2018.09288505, 2731.71560286,
              -1935.41424244, 559.009054474)
_CKB_C = (1.09686102424, -0.394704063468, 1.05258115941, -8.83963712726, 28.8643230661, -46.8802913581,
          38.5402837518, -12.7181042538)
_CKB_D = (0.496310210422, 0.360146581622, -2.15139309747, 17.8896899217, -55.2984010333, 82.065982243,
          -58.5106008578, 15.8478295021)
_CKB_E_EXP = (0.0, 76.7316253952, -594.356773233, 2448.8834203, -5576.68528998, 7116.60171912,
              -4763.54467887, 1303.5318055)
_CKB_F = (2.40602999408, -2.51814844609, 9.18494908356, -79.2191708682, 259.082868209, -403.613804597,
          302.85712436, -87.4370473567)


def ckb_single_scattering_albedo(albedo, g):
    """Chiang-Kutz-Burley 2016 multiple->single scattering albedo inversion, extended to g."""
    a = _poly(_CKB_A, g)
    b = 4.98511194385 + 0.127355959438 * math.exp(_poly(_CKB_B_EXP, g))
    c = _poly(_CKB_C, g)
    d = _poly(_CKB_D, g)
    e = 4.23190299701 + 0.00310603949088 * math.exp(_poly(_CKB_E_EXP, g))
    f = _poly(_CKB_F, g)
    blend = albedo ** 0.25
    alpha = (1.0 - blend) * a * math.atan(b * albedo) ** c + blend * d * math.atan(e * albedo) ** f
    return min(max(alpha, 0.0), ALPHA_MAX)


def van_de_hulst_single_scattering_albedo(albedo, g):
    """d'Eon, "A Hitchhiker's Guide to Multiple Scattering", Eq. 53.7 (van de Hulst), with g."""
    s = 4.09712 + 4.20863 * albedo - math.sqrt(9.59217 + 41.6808 * albedo + 17.7126 * albedo * albedo)
    s2 = s * s
    alpha = (1.0 - s2) / (1.0 - g * s2)
    return min(max(alpha, 0.0), ALPHA_MAX)


def clamp_anisotropy(g, method, version):
    """Cycles' clamp: [0, 0.9] up to 5.1; 5.2+ allows negative g ([-0.99, 0.99] for the new walk)."""
    v = version_tuple(version)
    if v < (5, 2):
        return min(max(g, 0.0), 0.9)
    if method in (RW_VDH, RW_VDH_4PI):
        return min(max(g, -0.99), 0.99)
    return min(max(g, -0.99), 0.9)


def channel_coefficients(albedo, radius, g, method, eta):
    """One channel: (sigma_t in 1/scene-unit, single-scattering albedo). radius in scene units."""
    albedo = min(max(float(albedo), 0.0), 1.0)
    radius = max(float(radius), 0.0)
    if radius < MIN_RADIUS or albedo <= 0.0:
        return None  # Cycles falls back to diffuse: opaque for us
    if method in (BURLEY, RW_FIXED, RW_VDH_4PI):
        d = radius / (4.0 * math.pi)
    elif method == RW_SKIN:
        d = radius * skin_radius_factor(albedo, eta)
    elif method == RW_VDH:
        d = radius
    else:
        raise MaterialError(f"unknown canonical method '{method}'")
    d = max(d, 1e-16)
    if method in (RW_VDH, RW_VDH_4PI) or g < 0.0:
        return 1.0 / d, van_de_hulst_single_scattering_albedo(albedo, g)
    return 1.0 / (d * (1.0 - g)), ckb_single_scattering_albedo(albedo, g)


def medium_from_subsurface(albedo_rgb, radius_rgb, anisotropy, ior, method, version, unit_scale=1.0, name=''):
    """Engine medium dict from Cycles' BSSRDF inputs (albedo A, radius r in scene units, g, eta).

    unit_scale: metres per scene unit (scene.unit_settings.scale_length). Returns
    (medium, notes): medium has exactly the keys the engine accepts; notes lists what was
    approximated (opaque channels, clamps)."""
    if not (unit_scale > 0.0 and math.isfinite(unit_scale)):
        raise MaterialError(f"unit scale must be finite and > 0, got {unit_scale}")
    notes = []
    g = clamp_anisotropy(float(anisotropy), method, version)
    eta = min(max(float(ior), 1.01), 3.8)  # Cycles' clamp of the BSSRDF IOR
    sigma_t, alpha = [], []
    for c in range(3):
        r = channel_coefficients(albedo_rgb[c], radius_rgb[c], g, method, eta)
        if r is None:
            sigma_t.append(SIGMA_T_OPAQUE)
            alpha.append(0.0)
            notes.append(f"channel {'RGB'[c]}: radius or colour is zero, treated as opaque")
        else:
            st, al = r
            sigma_t.append(min(st / unit_scale, SIGMA_T_OPAQUE))
            alpha.append(al)
    # The engine's ior is the entry interface's relative index; its range is [1, 4].
    medium = {'sigma_t': tuple(sigma_t), 'albedo': tuple(alpha), 'anisotropy': g, 'ior': eta}
    if name:
        medium['name'] = name
    return medium, notes


def _rgb(v):
    v = tuple(float(x) for x in v)
    if len(v) < 3:
        raise MaterialError(f"expected a colour or vector of 3 values, got {v}")
    return v[:3]


def _lerp(a, b, t):
    return tuple(x + (y - x) * t for x, y in zip(a, b))


def principled_subsurface(inputs, method_identifier, version):
    """Cycles' BSSRDF inputs from a Principled BSDF's socket values.

    inputs: {socket name: value} for the unlinked sockets (colours may have 4 components).
    Returns dict(albedo, radius, anisotropy, ior, weight, method) or None when the node has no
    subsurface component (weight or radius zero), following Cycles' svm closure for that version:
      3.x  (principled v1): radius = Subsurface Radius * Subsurface,
           albedo = mix(Base Color, Subsurface Color, Subsurface), eta = Subsurface IOR.
      4.0+ (principled v2): radius = Subsurface Radius * Subsurface Scale, albedo = Base Color,
           weight = Subsurface Weight (mix of diffuse and subsurface), eta = Subsurface IOR for
           Skin, else the main IOR."""
    method = canonical_method(method_identifier, version)
    if is_v4_principled(version):
        weight = float(inputs.get('Subsurface Weight', 0.0))
        scale = float(inputs.get('Subsurface Scale', 0.05))
        radius = tuple(r * scale for r in _rgb(inputs.get('Subsurface Radius', (1.0, 0.2, 0.1))))
        albedo = tuple(min(max(x, 0.0), 1.0) for x in _rgb(inputs.get('Base Color', (0.8, 0.8, 0.8))))
        if method == RW_SKIN:
            ior = float(inputs.get('Subsurface IOR', 1.4))
        else:
            ior = float(inputs.get('IOR', 1.5))
    else:
        weight = float(inputs.get('Subsurface', 0.0))
        radius = tuple(r * weight for r in _rgb(inputs.get('Subsurface Radius', (1.0, 0.2, 0.1))))
        base = _rgb(inputs.get('Base Color', (0.8, 0.8, 0.8)))
        sss_color = _rgb(inputs.get('Subsurface Color', (0.8, 0.8, 0.8)))
        albedo = tuple(min(max(x, 0.0), 1.0) for x in _lerp(base, sss_color, weight))
        ior = float(inputs.get('Subsurface IOR', 1.4))
    anisotropy = float(inputs.get('Subsurface Anisotropy', 0.0))
    if weight <= 1e-5 or max(radius) <= MIN_RADIUS:  # Cycles' CLOSURE_WEIGHT_CUTOFF
        return None
    return {'albedo': albedo, 'radius': radius, 'anisotropy': anisotropy, 'ior': ior,
            'weight': min(weight, 1.0), 'method': method}


def sss_node_subsurface(inputs, falloff_identifier, version):
    """Cycles' BSSRDF inputs from a Subsurface Scattering node: radius = Radius * Scale,
    albedo = Color, eta = IOR, g = Anisotropy (same sockets in 3.x and 4.x+)."""
    method = canonical_method(falloff_identifier, version)
    scale = float(inputs.get('Scale', 1.0))
    radius = tuple(r * scale for r in _rgb(inputs.get('Radius', (1.0, 0.2, 0.1))))
    albedo = tuple(min(max(x, 0.0), 1.0) for x in _rgb(inputs.get('Color', (0.8, 0.8, 0.8))))
    if max(radius) <= MIN_RADIUS:
        return None
    return {'albedo': albedo, 'radius': radius, 'anisotropy': float(inputs.get('Anisotropy', 0.0)),
            'ior': float(inputs.get('IOR', 1.4)), 'weight': 1.0, 'method': method}


def medium_from_node(kind, inputs, method_identifier, version, unit_scale=1.0, name=''):
    """kind: 'PRINCIPLED' or 'SSS'. Returns (medium, notes); a node without subsurface gives an
    opaque medium and a note saying so."""
    if kind == 'PRINCIPLED':
        sss = principled_subsurface(inputs, method_identifier, version)
    elif kind == 'SSS':
        sss = sss_node_subsurface(inputs, method_identifier, version)
    else:
        raise MaterialError(f"unknown node kind '{kind}'")
    if sss is None:
        medium = {'sigma_t': (SIGMA_T_OPAQUE,) * 3, 'albedo': (0.0,) * 3, 'anisotropy': 0.0,
                  'ior': min(max(float(inputs.get('IOR', 1.45)), 1.0), 4.0)}
        if name:
            medium['name'] = name
        return medium, ['no subsurface scattering (weight or radius is zero): opaque']
    return medium_from_subsurface(sss['albedo'], sss['radius'], sss['anisotropy'], sss['ior'], sss['method'],
                                  version, unit_scale, name)


# ---------------------------------------------------------------------------------------------
# Which part of a material scatters inside (issue 12). material_tree.py describes the shader tree
# that feeds the Surface output as plain dicts; this decides what is baked.
#
#   {'kind': 'MIX', 'name': str, 'fac': float, 'inputs': [desc or None, desc or None]}
#   {'kind': 'ADD', 'name': str, 'inputs': [desc or None, ...]}
#   {'kind': 'PRINCIPLED' | 'SSS', 'name': str, 'scatters': bool, 'weight': float, ...}
#   {'kind': 'OPAQUE', 'name': str, 'type': 'Diffuse BSDF' (the node's type, for messages)}
#
# Cycles' Mix Shader scales the closures of its first input by 1 - Fac and of its second by Fac
# (svm_node_mix_closure), Add Shader keeps both at full weight, and a closure whose weight falls
# under CLOSURE_WEIGHT_CUTOFF (1e-5) is not made at all.

CLOSURE_WEIGHT_CUTOFF = 1e-5
SCATTERING_KINDS = ('PRINCIPLED', 'SSS')


def principled_weight(inputs, version):
    """The weight of a Principled BSDF's subsurface closure relative to the node's own weight, from
    its unlinked socket values. 3.x (principled v1): diffuse_weight = (1 - metallic) (1 -
    transmission), and the BSSRDF takes all of it whatever Subsurface is (Subsurface only scales the
    radius and mixes the colour); 4.0+: the same times Subsurface Weight (svm closure, Principled)."""
    def unit(name, default=0.0):
        return min(max(float(inputs.get(name, default)), 0.0), 1.0)
    if is_v4_principled(version):
        return (1.0 - unit('Metallic')) * (1.0 - unit('Transmission Weight')) * unit('Subsurface Weight')
    return (1.0 - unit('Metallic')) * (1.0 - unit('Transmission'))


def weighted_leaves(desc):
    """([(weight, leaf)], [leaves under the closure cutoff]) of a shader description: every leaf
    (a node that is not Mix or Add) with the product of the Mix factors on its path."""
    found, dropped = [], []

    def walk(d, w):
        if d is None:
            return
        if w < CLOSURE_WEIGHT_CUTOFF:
            dropped.append(d)
            return
        if d['kind'] == 'MIX':
            f = min(max(float(d['fac']), 0.0), 1.0)
            a, b = (list(d['inputs']) + [None, None])[:2]
            walk(a, w * (1.0 - f))
            walk(b, w * f)
        elif d['kind'] == 'ADD':
            for c in d['inputs']:
                walk(c, w)
        else:
            found.append((w, d))

    walk(desc, 1.0)
    return found, dropped


def scattering_part(desc):
    """(leaf, weight, notes) of a surface description: leaf the scattering node (PRINCIPLED or SSS
    with scatters=True) of the largest total weight, weight the product of the Mix factors on its
    path and its own weight. (None, 0.0, notes) when nothing scatters: then notes names the shaders
    that are there ('Diffuse BSDF 'Diffuse'') or says the output is not linked."""
    found, opaque = [], []
    for w, d in weighted_leaves(desc)[0]:
        kind = d['kind']
        if kind in SCATTERING_KINDS and d.get('scatters'):
            lw = w * float(d.get('weight', 1.0))
            if lw >= CLOSURE_WEIGHT_CUTOFF:
                found.append((lw, d))
            else:
                opaque.append(f"{d.get('type', kind)} '{d['name']}' (subsurface weight 0)")
        elif kind in SCATTERING_KINDS:
            opaque.append(f"{d.get('type', kind)} '{d['name']}' (no subsurface: weight or radius 0)")
        else:
            opaque.append(f"{d.get('type', 'shader')} '{d['name']}'")
    if not found:
        what = ', '.join(dict.fromkeys(opaque)) if opaque else 'no shader is linked to the Surface output'
        return None, 0.0, [f"nothing scatters inside: {what}"]
    found.sort(key=lambda t: -t[0])
    weight, leaf = found[0]
    notes = []
    if len(found) > 1:
        notes.append(f"{len(found)} subsurface shaders are mixed; only '{leaf['name']}' (weight {weight:.3g}) "
                     f"is baked")
    if weight < 1.0 - 1e-6:
        notes.append(f"'{leaf['name']}' is mixed in at weight {weight:.3g}: the bake is scaled by it")
    return leaf, min(weight, 1.0), notes


# ---------------------------------------------------------------------------------------------
# Volume shaders as media (issue 12). Cycles' svm closures, per unit length (Blender units):
#   Principled Volume: d = w max(Density, 0); sigma_s = Color d;
#       sigma_a = max(1 - Color, 0) max(1 - sqrt(max(Absorption Color, 0)), 0) d;  g = Anisotropy
#   Volume Scatter:    sigma_s = Color max(Density, 0) w;  g = Anisotropy
#   Volume Absorption: sigma_a = (1 - Color) max(Density, 0) w
# (svm_node_principled_volume and svm_node_closure_volume); the extinctions of several closures
# add, and their Henyey-Greenstein lobes mix by scattering weight, so g is the sigma_s-weighted mean.
VOLUME_KINDS = ('PRINCIPLED_VOLUME', 'SCATTER', 'ABSORPTION')
G_MAX = 0.99  # the engine needs |g| < 1


def volume_boundary(surface):
    """The ior of the boundary through which light reaches a material's volume, or None when the
    surface does not let it in: 1.0 for an unlinked Surface or a Transparent BSDF, the IOR of a
    Glass / Refraction BSDF or a Principled BSDF with Transmission 1 (and no metal), the heaviest
    one's when they are mixed. Any other shader in the surface (Diffuse, Emission, a Principled
    that does not transmit) makes it None: Cycles' light would mostly stop at that surface."""
    if surface is None:
        return 1.0
    leaves, _ = weighted_leaves(surface)
    if not leaves or not all(d.get('transmits') for _, d in leaves):
        return None
    return min(max(float(max(leaves, key=lambda t: t[0])[1].get('ior', 1.0)), 1.0), 4.0)


def volume_coefficients(kind, inputs, weight=1.0):
    """(sigma_s (3,), sigma_a (3,), g) per Blender unit of one volume closure from its unlinked
    socket values (colours may have 4 components)."""
    density = max(float(inputs.get('Density', 1.0)), 0.0) * float(weight)
    colour = _rgb(inputs.get('Color', (0.5, 0.5, 0.5)))
    g = float(inputs.get('Anisotropy', 0.0))
    if kind == 'PRINCIPLED_VOLUME':
        absorb = _rgb(inputs.get('Absorption Color', (0.0, 0.0, 0.0)))
        sa = tuple(max(1.0 - c, 0.0) * max(1.0 - math.sqrt(max(a, 0.0)), 0.0) * density
                   for c, a in zip(colour, absorb))
        return tuple(max(c, 0.0) * density for c in colour), sa, g
    if kind == 'SCATTER':
        return tuple(max(c, 0.0) * density for c in colour), (0.0, 0.0, 0.0), g
    if kind == 'ABSORPTION':
        return (0.0, 0.0, 0.0), tuple(max(1.0 - c, 0.0) * density for c in colour), 0.0
    raise MaterialError(f"unknown volume closure '{kind}'")


def volume_medium(desc, unit_scale=1.0):
    """(medium, notes) of a Volume output description (leaves {'kind': one of VOLUME_KINDS, 'name',
    'inputs': unlinked socket values}), or (None, notes) when it has no extinction. The medium has
    ior 1 (no refracting boundary; the caller sets that of the surface, volume_boundary) and
    diffuse_entry False: light enters it along its own direction, not through a subsurface lobe."""
    if not (unit_scale > 0.0 and math.isfinite(unit_scale)):
        raise MaterialError(f"unit scale must be finite and > 0, got {unit_scale}")
    ss, sa, gs, notes = [0.0] * 3, [0.0] * 3, 0.0, []
    for w, d in weighted_leaves(desc)[0]:
        if d['kind'] not in VOLUME_KINDS:
            notes.append(f"{d.get('type', 'shader')} '{d['name']}' on the Volume output is not a medium: left out")
            continue
        s, a, g = volume_coefficients(d['kind'], d['inputs'], w)
        ss = [x + y for x, y in zip(ss, s)]
        sa = [x + y for x, y in zip(sa, a)]
        gs += g * sum(s)
    st = [(x + y) / unit_scale for x, y in zip(ss, sa)]
    if max(st) <= 0.0:
        return None, notes + ["the volume has no density"]
    g = gs / sum(ss) if sum(ss) > 0.0 else 0.0
    if abs(g) > G_MAX:
        notes.append(f"anisotropy {g:.3g} clamped to {math.copysign(G_MAX, g):.2f}")
    medium = {'sigma_t': tuple(min(x, SIGMA_T_OPAQUE) for x in st),
              'albedo': tuple(min(max(s / unit_scale / t, 0.0), 1.0) if t > 0.0 else 0.0 for s, t in zip(ss, st)),
              'anisotropy': min(max(g, -G_MAX), G_MAX), 'ior': 1.0,
              'diffuse_entry': False}  # light crosses a volume's boundary unrefracted (Medium.diffuse_entry)
    return medium, notes


# ---------------------------------------------------------------------------------------------
# Volume media under the diffusion model (issue 12, docs/model.md "Volume media"). Cycles' volume
# path tracing solves the transport equation; deep inside a medium its light decays as exp(-kappa x)
# with kappa the transport (Case) eigenvalue, while diffusion decays at sigma_tr = sqrt(3 sigma_a
# sigma_t'), which is too fast once the albedo is below ~0.99 (alpha 0.85: 0.671 against 0.630 sigma_t),
# and the bake adds the subsurface walk-cap floor b to 1 - albedo on top. The effective albedo below
# makes the engine's own decay, with its floor, the transport one.

def transport_decay(albedo, g=0.0):
    """kappa / sigma_t: the asymptotic decay rate of the one-speed transport equation, for isotropic
    scattering the root of (a / (2 k)) ln((1 + k) / (1 - k)) = 1 (Case and Zweifel 1967), with the
    similarity albedo a = albedo (1 - g) / (1 - albedo g) in units of sigma_t' = sigma_t (1 - albedo g)
    for anisotropic scattering. 1 for albedo 0, 0 for albedo 1."""
    albedo = min(max(float(albedo), 0.0), 1.0)
    if albedo >= 1.0:
        return 0.0
    a = albedo * (1.0 - g) / (1.0 - albedo * g)
    if a <= 0.0:
        return 1.0 - albedo * g
    lo, hi = 0.0, 1.0
    for _ in range(60):  # a ln((1 + k) / (1 - k)) / (2 k) rises from a (k -> 0) to inf (k -> 1)
        k = 0.5 * (lo + hi)
        if k >= 1.0:  # small albedo: kappa = 1 - O(exp(-2 / a)), closer to 1 than a double resolves
            break
        if a * math.log((1.0 + k) / (1.0 - k)) / (2.0 * k) < 1.0:
            lo = k
        else:
            hi = k
    return 0.5 * (lo + hi) * (1.0 - albedo * g)


def diffusion_volume_albedo(albedo, g, floor):
    """The albedo u in [0, 1] whose diffusion decay in the bake, sqrt(3 (1 - u + floor)(1 + floor - g u))
    sigma_t (diffusion_media.h: sigma_a = sigma_t (1 - u + b), sigma_s' = sigma_t u (1 - g)), equals
    transport_decay(albedo, g) sigma_t. The left side falls with u for |g| < 1, so bisection; u = 1
    when even u = 1 decays faster (albedo so close to 1 that the floor dominates)."""
    target = transport_decay(albedo, g) ** 2
    if 3.0 * floor * (1.0 + floor - g) >= target:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(60):
        u = 0.5 * (lo + hi)
        if 3.0 * (1.0 - u + floor) * (1.0 + floor - g * u) > target:
            lo = u
        else:
            hi = u
    return 0.5 * (lo + hi)


def diffusion_volume_medium(medium, floor):
    """A volume medium (volume_medium) as the diffusion bake should see it: sigma_t, g and ior kept,
    each channel's albedo replaced by diffusion_volume_albedo (floor: the bake's walk-cap floor b)."""
    g = medium['anisotropy']
    out = dict(medium)
    out['albedo'] = tuple(diffusion_volume_albedo(a, g, floor) for a in medium['albedo'])
    return out
