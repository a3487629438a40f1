"""Textured subsurface inputs -> a per-voxel extinction ratio (issue 12; docs/media.md). No bpy.

shader_fields.py evaluates the linked inputs of the baked subsurface node at the points of a rest-pose
lattice; this module turns those values into Cycles' BSSRDF coefficients point by point (the
conversion of materials.py, vectorized: tests/python/test_material_field.py checks it against the
scalar one) and then into the engine's medium: one host medium per material (the medium of the
mean inputs) and a density ratio per point and channel.

The engine has one albedo and one g per medium; a density field only scales sigma_t. The ratio is
chosen so that each point's light attenuation is Cycles' at that point: under the calibrated and
diffusion models it is the ratio of the diffusion coefficients
    sigma_tr(x) = sigma_t(x) sqrt(3 (1 - alpha(x) + b) (1 - g alpha(x)))    (docs/model.md)
to the host's, under the paper model the ratio of sigma_t (Eqs. 1-3 of Ozawa et al. 2016 charge
sigma_t per metre). What a textured albedo changes besides the attenuation (how much of the light
that enters comes back out: the normalization of docs/model.md) stays the host's.
"""

import numpy as np

from . import materials


def _unit(x):
    return np.clip(np.asarray(x, np.float64), 0.0, 1.0)


def _rgb(v, n):
    a = np.asarray(v, np.float64)
    if a.ndim == 1:  # an unlinked value: (3,) or (4,) for a colour
        a = np.broadcast_to(a[:3], (n, 3))
    elif a.ndim == 2:
        a = a[:, :3]
    return np.array(np.broadcast_to(a, (n, 3)), np.float64)


def _scalar(v, n):
    a = np.asarray(v, np.float64)
    return np.array(np.broadcast_to(a.reshape(-1) if a.ndim else a, (n,)), np.float64)


def subsurface_arrays(kind, inputs, method_identifier, version, n):
    """Cycles' BSSRDF inputs at n points, as materials.principled_subsurface / sss_node_subsurface
    compute them for one: inputs maps socket names to an unlinked value or an array of n values
    ((n,) or (n,3)). Returns dict(albedo (n,3), radius (n,3) scene units, anisotropy (n,), ior (n,),
    method); a point whose radius is zero gets radius 0 (opaque in coefficients())."""
    method = materials.canonical_method(method_identifier, version)
    get = inputs.get
    if kind == 'SSS':
        radius = _rgb(get('Radius', (1.0, 0.2, 0.1)), n) * _scalar(get('Scale', 1.0), n)[:, None]
        albedo = _unit(_rgb(get('Color', (0.8, 0.8, 0.8)), n))
        g, ior = _scalar(get('Anisotropy', 0.0), n), _scalar(get('IOR', 1.4), n)
    elif materials.is_v4_principled(version):
        weight = _scalar(get('Subsurface Weight', 0.0), n)
        radius = _rgb(get('Subsurface Radius', (1.0, 0.2, 0.1)), n) * _scalar(get('Subsurface Scale', 0.05), n)[:, None]
        radius[weight <= 1e-5] = 0.0
        albedo = _unit(_rgb(get('Base Color', (0.8, 0.8, 0.8)), n))
        ior = _scalar(get('Subsurface IOR', 1.4) if method == materials.RW_SKIN else get('IOR', 1.5), n)
        g = _scalar(get('Subsurface Anisotropy', 0.0), n)
    else:
        weight = _scalar(get('Subsurface', 0.0), n)
        radius = _rgb(get('Subsurface Radius', (1.0, 0.2, 0.1)), n) * weight[:, None]
        radius[weight <= 1e-5] = 0.0
        base, sss = _rgb(get('Base Color', (0.8, 0.8, 0.8)), n), _rgb(get('Subsurface Color', (0.8, 0.8, 0.8)), n)
        albedo = _unit(base + (sss - base) * weight[:, None])
        ior = _scalar(get('Subsurface IOR', 1.4), n)
        g = _scalar(get('Subsurface Anisotropy', 0.0), n)
    return {'albedo': albedo, 'radius': radius, 'anisotropy': g, 'ior': ior, 'method': method}


def _poly(c, g):
    return sum(ci * g ** i for i, ci in enumerate(c))


def _ckb(albedo, g):
    """materials.ckb_single_scattering_albedo on arrays (albedo (n,3), g (n,1))."""
    a = _poly(materials._CKB_A, g)
    b = 4.98511194385 + 0.127355959438 * np.exp(_poly(materials._CKB_B_EXP, g))
    c = _poly(materials._CKB_C, g)
    d = _poly(materials._CKB_D, g)
    e = 4.23190299701 + 0.00310603949088 * np.exp(_poly(materials._CKB_E_EXP, g))
    f = _poly(materials._CKB_F, g)
    blend = albedo ** 0.25
    alpha = (1.0 - blend) * a * np.arctan(b * albedo) ** c + blend * d * np.arctan(e * albedo) ** f
    return np.clip(alpha, 0.0, materials.ALPHA_MAX)


def _van_de_hulst(albedo, g):
    s = 4.09712 + 4.20863 * albedo - np.sqrt(9.59217 + 41.6808 * albedo + 17.7126 * albedo * albedo)
    s2 = s * s
    return np.clip((1.0 - s2) / (1.0 - g * s2), 0.0, materials.ALPHA_MAX)


def _fourthirds_a(eta):
    inv = 1.0 / eta
    f_dr = inv * (-1.440 * inv + 0.710) + 0.668 + 0.0636 * eta
    return (4.0 / 3.0) * (1.0 + f_dr) / (1.0 - f_dr)


def _dipole_rd(alpha_prime, k):
    s = np.sqrt(3.0 * (1.0 - alpha_prime))
    return 0.5 * alpha_prime * (1.0 + np.exp(-k * s)) * np.exp(-s)


def _skin_alpha_prime_bisect(albedo, eta):
    """materials.dipole_alpha_prime on arrays: the same 12 bisection steps (albedo (n,3), eta (n,1))."""
    k = _fourthirds_a(eta)
    x0, x1 = np.zeros_like(albedo), np.ones_like(albedo)
    mid = np.full_like(albedo, 0.5)
    for _ in range(12):
        mid = 0.5 * (x0 + x1)
        low = _dipole_rd(mid, k) < albedo
        x0, x1 = np.where(low, mid, x0), np.where(low, x1, mid)
    return mid


def _skin_alpha_prime_table(albedo, eta):
    """The same result for one eta without the loop: Rd is increasing in alpha', so after 11 steps
    x0 is the largest j/2048 with Rd(j/2048) < A (0 if none), and the 12th step returns
    x0 + 1/4096. j is the count of those thresholds below A (searchsorted)."""
    thresholds = _dipole_rd(np.arange(1, 2048) / 2048.0, _fourthirds_a(eta))
    j = np.searchsorted(thresholds, albedo, side='left')
    return (2.0 * j + 1.0) / 4096.0


def _skin_factor(albedo, eta):
    """materials.skin_radius_factor on arrays, equal to the scalar one to float precision (albedo
    (n,3), eta (n,1)): a threshold table per distinct eta (an unlinked IOR: one), the vectorized
    bisection when the IOR is textured into many values."""
    etas = np.unique(eta)
    if len(etas) <= 16:
        ap = np.empty_like(albedo)
        for e in etas:
            rows = eta[:, 0] == e
            ap[rows] = _skin_alpha_prime_table(albedo[rows], float(e))
    else:
        ap = _skin_alpha_prime_bisect(albedo, eta)
    ap = np.where(albedo < 1e-4, 0.0, np.where(albedo >= 0.995, 0.999999, ap))
    return np.sqrt(3.0 * (1.0 - ap))


def coefficients(sss, version, unit_scale=1.0):
    """(sigma_t (n,3) 1/m, alpha (n,3), g (n,), eta (n,)) from subsurface_arrays(), as
    materials.medium_from_subsurface gives them point by point (opaque channels: SIGMA_T_OPAQUE, 0)."""
    method = sss['method']
    # materials.clamp_anisotropy: [0, 0.9] up to 5.1; 5.2+ [-0.99, 0.9], [-0.99, 0.99] for the new walk.
    if materials.version_tuple(version) < (5, 2):
        lo, hi = 0.0, 0.9
    else:
        lo, hi = -0.99, 0.99 if method in (materials.RW_VDH, materials.RW_VDH_4PI) else 0.9
    g = np.clip(sss['anisotropy'], lo, hi)
    eta = np.clip(sss['ior'], 1.01, 3.8)
    albedo, radius = _unit(sss['albedo']), np.maximum(sss['radius'], 0.0)
    opaque = (radius < materials.MIN_RADIUS) | (albedo <= 0.0)
    if method in (materials.BURLEY, materials.RW_FIXED, materials.RW_VDH_4PI):
        d = radius / (4.0 * np.pi)
    elif method == materials.RW_SKIN:
        d = radius * _skin_factor(albedo, eta[:, None])
    else:
        d = radius
    d = np.maximum(d, 1e-16)
    gc = g[:, None]
    if method in (materials.RW_VDH, materials.RW_VDH_4PI):
        sigma_t, alpha = 1.0 / d, _van_de_hulst(albedo, gc)
    else:
        neg = gc < 0.0
        sigma_t = np.where(neg, 1.0 / d, 1.0 / (d * (1.0 - gc)))
        alpha = np.where(neg, _van_de_hulst(albedo, gc), _ckb(albedo, np.maximum(gc, 0.0)))
    sigma_t = np.minimum(sigma_t / unit_scale, materials.SIGMA_T_OPAQUE)
    sigma_t[opaque], alpha[opaque] = materials.SIGMA_T_OPAQUE, 0.0
    return sigma_t, alpha, g, eta


def attenuation(sigma_t, alpha, g, model, absorption_floor=0.0):
    """The per-metre attenuation the engine charges a voxel, per channel (n,3): sigma_t under the
    paper model, the calibrated diffusion coefficient otherwise (the constant scale a cancels in a
    ratio and is left out)."""
    if model == 'PAPER':
        return np.asarray(sigma_t, np.float64)
    gc = np.asarray(g, np.float64).reshape(-1, 1)
    return sigma_t * np.sqrt(3.0 * np.maximum(1.0 - alpha + absorption_floor, 0.0) * np.maximum(1.0 - gc * alpha, 0.0))


def ratio_to_host(sigma_t, alpha, g, host, model, absorption_floor=0.0):
    """(n,3) float32: each point's attenuation (sigma_t, alpha (n,3), g (n,)) over host's."""
    here = attenuation(sigma_t, alpha, g, model, absorption_floor)
    h = attenuation(np.asarray(host['sigma_t'], np.float64)[None], np.asarray(host['albedo'], np.float64)[None],
                    np.array([host['anisotropy']]), model, absorption_floor)
    ratio = np.broadcast_to(here / np.maximum(h, 1e-30), np.shape(sigma_t))
    return np.ascontiguousarray(ratio, np.float32)


def medium_and_ratio(sss, version, unit_scale, model, absorption_floor=0.0):
    """(host medium dict, notes, ratio (n,3) float32, colour): host is the medium of the mean inputs
    (the albedo, g and ior every voxel keeps), ratio each point's attenuation over the host's.
    colour: None, or when the colour (sss['albedo']) varies, {'values': (n,3) each point's colour,
    'levels': (K,3), 'media': the K level media} for colour_levels, and the ratio is then taken
    at the mean colour (the levels carry the colour)."""
    mean = {k: (np.mean(v, axis=0, keepdims=True) if k != 'method' else v) for k, v in sss.items()}

    def medium(albedo):
        return materials.medium_from_subsurface(
            tuple(float(a) for a in albedo), tuple(mean['radius'][0]), float(mean['anisotropy'][0]),
            float(mean['ior'][0]), sss['method'], version, unit_scale)
    host, notes = medium(mean['albedo'][0])
    colour = _unit(sss['albedo'])
    lo, hi = np.quantile(colour, LEVEL_RANGE, axis=0)
    levels = lo + np.linspace(0.0, 1.0, LEVELS)[:, None] * (hi - lo)
    varies = float(np.max(hi - lo)) > LEVEL_MIN_SPREAD
    if varies:
        sss = dict(sss, albedo=np.broadcast_to(mean['albedo'], colour.shape))
    st, al, g, _ = coefficients(sss, version, unit_scale)
    ratio = ratio_to_host(st, al, g, host, model, absorption_floor)
    if not varies:
        return host, notes, ratio, None
    level_media = [medium(c)[0] for c in levels]
    return host, notes, ratio, {'values': np.ascontiguousarray(colour, np.float32), 'levels': levels,
                                'media': level_media}


# Colour levels (docs/media.md, "Textured colour"). Cycles' random walk takes the Subsurface Color of
# the point where the path enters (the camera's shading point) for the whole walk, so each point
# shows the homogeneous material of its own colour. The bake is run once per level colour (LEVELS
# evenly spaced per channel between these quantiles of the points' colours) and each result element
# takes, per channel, the level bakes' ln L interpolated at its own colour. The level is not
# monotonic in the colour at a fixed radius (docs/fidelity_hetero.md: the walk cap darkens the
# palest colours), so the two ends alone are not enough: 3 levels gave the marble 0.696, 5 give 0.29.
LEVELS = 5
LEVEL_RANGE = (0.02, 0.98)
LEVEL_MIN_SPREAD = 1e-3  # colours closer than this bake once, as homogeneous


def combine_levels(results, colour, levels):
    """(..., C) float32: per element and channel, exp of the level results' ln L interpolated
    piecewise linearly at the element's colour (clamped to the levels' range); 0 where the middle
    level is 0 (outside the medium). results: K arrays of the same shape (..., C), C = 3 or 1 (then
    the colours' luminance is used), radiance per point or the radiance volume; colour: (..., 3) each
    element's colour; levels: (K, 3), increasing per channel."""
    stack = np.stack([np.asarray(r, np.float64) for r in results])
    logs = np.log(np.maximum(stack, 1e-30))
    levels = np.asarray(levels, np.float64)
    colour = np.asarray(colour, np.float64)
    if stack.shape[-1] == 1:  # a one-channel bake: the colours' Rec. 709 luminance, as the engine's
        y = np.array([0.2126, 0.7152, 0.0722])
        levels, colour = (levels @ y)[:, None], (colour @ y)[..., None]
    out = np.empty(stack.shape[1:], np.float64)
    for c in range(stack.shape[-1]):
        lv = levels[:, c]
        x = np.clip(colour[..., c], lv[0], lv[-1])
        k = np.clip(np.searchsorted(lv, x, side='right') - 1, 0, len(lv) - 2)
        x0, x1 = lv[k], lv[k + 1]
        w = np.where(x1 > x0, (x - x0) / np.maximum(x1 - x0, 1e-12), 0.0)
        lo = np.take_along_axis(logs[..., c], k[None], 0)[0]
        hi = np.take_along_axis(logs[..., c], (k + 1)[None], 0)[0]
        out[..., c] = np.exp(lo + w * (hi - lo))
    out[stack[len(results) // 2] <= 0.0] = 0.0
    return out.astype(np.float32)


def volume_arrays(inputs, n, unit_scale=1.0):
    """(sigma_t (n,3) 1/m, alpha (n,3), g (n,)) of a Principled Volume at n points, as
    materials.volume_coefficients gives them for one (inputs: unlinked values or arrays of n)."""
    density = np.maximum(_scalar(inputs.get('Density', 1.0), n), 0.0)[:, None]
    colour = _rgb(inputs.get('Color', (0.5, 0.5, 0.5)), n)
    absorb = np.sqrt(np.maximum(_rgb(inputs.get('Absorption Color', (0.0, 0.0, 0.0)), n), 0.0))
    ss = np.maximum(colour, 0.0) * density
    sa = np.maximum(1.0 - colour, 0.0) * np.maximum(1.0 - absorb, 0.0) * density
    st = (ss + sa) / unit_scale
    alpha = np.clip(np.divide(ss / unit_scale, st, out=np.zeros_like(st), where=st > 0.0), 0.0, 1.0)
    g = np.clip(_scalar(inputs.get('Anisotropy', 0.0), n), -materials.G_MAX, materials.G_MAX)
    return np.minimum(st, materials.SIGMA_T_OPAQUE), alpha, g


def volume_medium_and_ratio(inputs, n, unit_scale, model, absorption_floor=0.0):
    """(host medium, notes, ratio (n,3) float32) of a textured Principled Volume: host the medium of
    the mean inputs. A textured Density alone gives ratio = density / mean density exactly (sigma_t
    is linear in it and the albedo does not depend on it)."""
    mean = {k: (np.mean(v, axis=0) if isinstance(v, np.ndarray) else v) for k, v in inputs.items()}
    desc = {'kind': 'PRINCIPLED_VOLUME', 'name': '', 'inputs': mean}
    host, notes = materials.volume_medium(desc, unit_scale)
    if host is None:
        host = {'sigma_t': (1e-30,) * 3, 'albedo': (0.0,) * 3, 'anisotropy': 0.0, 'ior': 1.0}
    st, al, g = volume_arrays(inputs, n, unit_scale)
    return host, notes, ratio_to_host(st, al, g, host, model, absorption_floor)
