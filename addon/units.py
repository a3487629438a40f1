"""Blender light settings -> the engine's light dicts (native/include/lucent/lights.h).

Pure Python (math only): gather.py reads a light object into plain numbers and calls
light_to_engine(). The engine works in metres and radiometric units:
  sun        'strength' = irradiance on a plane facing the sun, W/m^2
  point/spot 'strength' = radiant intensity, W/sr
  area       'strength' = radiant intensity along the normal, W/sr (cosine falloff)

Cycles' conventions for Blender's light 'energy' (Cycles scene/light.cpp and kernel/light/*.h,
3.x and 4.x; checked by rendering a white diffuse plane in tests/blender/test_lights_units.py,
numbers in docs/blender_units.md):
  sun:   energy S is the irradiance, E = S                          -> strength = S
  point: energy P [W] spread over 4 pi sr, I = P / (4 pi)           -> strength = P / (4 pi)
  spot:  as the point light it is cut from, I = P / (4 pi) on the axis; off the axis Cycles 3.4
         multiplies by cos(angle to the axis) as well as the smoothstep of spot_blend (measured)
  area:  energy P gives radiance P / (4 A) over the area A, so the intensity along the normal is
         L A = P / 4 whatever the size                              -> strength = P / 4
A white Lambertian surface under irradiance E renders E / pi in Cycles.

Unit scale: Cycles ignores scene.unit_settings.scale_length (it renders in scene units), but the
engine takes metres. Positions are multiplied by the scale s; to keep the irradiance I / d^2 that
Cycles computes in scene units, intensities (W/sr) are multiplied by s^2. Sun irradiance is
unchanged.
"""

import math

FOUR_PI = 4.0 * math.pi

# Blender light energy -> engine strength, per type (before the unit-scale factor).
ENERGY_TO_STRENGTH = {
    'SUN': 1.0,
    'POINT': 1.0 / FOUR_PI,
    'SPOT': 1.0 / FOUR_PI,
    'AREA': 0.25,
}


class LightError(ValueError):
    """A light the engine cannot represent (an unknown type, a degenerate transform)."""


def _col(m, j):
    return (float(m[0][j]), float(m[1][j]), float(m[2][j]))


def _norm(v):
    n = math.sqrt(sum(x * x for x in v))
    return n


def _scaled(v, s):
    return tuple(x * s for x in v)


def light_to_engine(light_type, energy, color, matrix_world, unit_scale=1.0, spot_size=math.pi,
                    spot_blend=0.0, area_shape='SQUARE', area_size=1.0, area_size_y=1.0, area_samples=4,
                    name=''):
    """One engine light dict.

    light_type: 'SUN', 'POINT', 'SPOT' or 'AREA'. energy: Blender's light energy (W, or W/m^2 for sun).
    color: linear RGB. matrix_world: 4x4 row-major (matrix_world of the evaluated light object;
    indexable as m[row][col]). unit_scale: metres per scene unit. spot_size: full cone angle (rad).
    area_shape/area_size/area_size_y: Blender's area light shape and sizes (scene units, before the
    object's scale). Returns (light dict, notes)."""
    t = str(light_type).upper()
    if t not in ENERGY_TO_STRENGTH:
        raise LightError(f"light type '{light_type}' is not supported (SUN, POINT, SPOT, AREA)")
    if not (unit_scale > 0.0 and math.isfinite(unit_scale)):
        raise LightError(f"unit scale must be finite and > 0, got {unit_scale}")
    notes = []
    m = matrix_world
    # Blender lights shine along their local -Z.
    z = _col(m, 2)
    zn = _norm(z)
    if zn <= 0.0 or not math.isfinite(zn):
        raise LightError("the light's transform is degenerate (zero scale)")
    direction = tuple(-x / zn for x in z)
    position = _scaled((float(m[0][3]), float(m[1][3]), float(m[2][3])), unit_scale)
    strength = float(energy) * ENERGY_TO_STRENGTH[t]
    if t != 'SUN':
        strength *= unit_scale * unit_scale
    d = {'type': t, 'position': position, 'direction': direction,
         'color': tuple(float(c) for c in color[:3]), 'strength': max(strength, 0.0)}
    if name:
        d['name'] = name
    if t == 'SPOT':
        d['spot_angle'] = float(min(max(spot_size, 0.0), math.pi))
        d['spot_blend'] = float(min(max(spot_blend, 0.0), 1.0))
    elif t == 'AREA':
        sx = float(area_size)
        sy = float(area_size_y) if area_shape in ('RECTANGLE', 'ELLIPSE') else sx
        x, y = _col(m, 0), _col(m, 1)  # include the object's scale, as Cycles does
        hu = 0.5 * sx * unit_scale
        hv = 0.5 * sy * unit_scale
        if area_shape in ('DISK', 'ELLIPSE'):
            # The engine's area light is a rectangle: use the rectangle of the same area and aspect,
            # so total power and the far field match; the near field differs slightly.
            k = math.sqrt(math.pi) / 2.0
            hu *= k
            hv *= k
            notes.append(f"{area_shape.lower()} area light approximated by a rectangle of equal area")
        d['area_u'] = _scaled(x, hu)
        d['area_v'] = _scaled(y, hv)
        d['area_samples'] = int(max(1, area_samples))
    return d, notes


def irradiance(light, point, normal, spot_cosine=True):
    """Irradiance (W/m^2) that a light dict delivers at a point with the given unit normal, with no
    occluder: the model of lights.h, plus (spot_cosine=True) the extra cos(angle to the axis) that
    Cycles 3.4 puts on spot lights (measured: docs/blender_units.md). Used by the units test."""
    t = light['type']
    col = light.get('color', (1.0, 1.0, 1.0))
    s = light['strength']
    dirv = light['direction']
    if t == 'SUN':
        c = max(0.0, -sum(a * b for a, b in zip(dirv, normal)))
        return tuple(s * c * k for k in col)

    def point_e(pos, intensity_fn):
        v = tuple(p - q for p, q in zip(pos, point))
        r2 = sum(x * x for x in v)
        r = math.sqrt(r2)
        w = tuple(x / r for x in v)  # towards the light
        cos_s = max(0.0, sum(a * b for a, b in zip(w, normal)))
        return intensity_fn(tuple(-x for x in w)) * cos_s / r2

    if t == 'POINT':
        e = point_e(light['position'], lambda w: s)
    elif t == 'SPOT':
        half = 0.5 * light['spot_angle']
        cos_half = math.cos(half)
        blend = light.get('spot_blend', 0.0)

        def spot(w):
            ct = sum(a * b for a, b in zip(w, dirv))
            if ct <= cos_half:
                return 0.0
            smooth = (1.0 - cos_half) * blend
            x = ct - cos_half
            f = 1.0
            if smooth > 0.0 and x < smooth:
                u = x / smooth
                f = u * u * (3.0 - 2.0 * u)
            return s * f * (ct if spot_cosine else 1.0)
        e = point_e(light['position'], spot)
    elif t == 'AREA':
        n = light.get('area_samples', 4)
        u, v = light['area_u'], light['area_v']
        total = 0.0
        for i in range(n):
            for j in range(n):
                a = -1.0 + (2 * i + 1) / n
                b = -1.0 + (2 * j + 1) / n
                pos = tuple(c + a * uu + b * vv for c, uu, vv in zip(light['position'], u, v))
                total += point_e(pos, lambda w: s * max(0.0, sum(p * q for p, q in zip(w, dirv))))
        e = total / (n * n)
    else:
        raise LightError(f"unknown light type '{t}'")
    return tuple(e * k for k in col)
