"""Fidelity scenes as plain data (no bpy): geometry, materials, light, camera and film.

Every scene is a dict that blender_driver.py turns into a Blender scene and that cache keys hash.
Units: metres, Blender 3.4 Principled BSDF values (Subsurface = 1, Random Walk, Specular 0).

What the comparison isolates (docs/fidelity.md): only light that went through the material. The
world is black, Specular/Sheen/Clearcoat are 0, so a pixel holds subsurface light only; back-lit
scenes put the camera on the unlit exit side."""

import hashlib
import json

HARNESS_VERSION = 3  # bump when a change in the drivers changes what a cached render means

# The slab material of issue 4: Radius (0.02, 0.01, 0.005) m, Subsurface Color 0.9.
SLAB_RADIUS = (0.02, 0.01, 0.005)
SLAB_THICKNESS = (0.002, 0.004, 0.006, 0.010, 0.016)  # metres, five slabs
FIT_ALBEDOS = (0.5, 0.7, 0.9)                          # Subsurface Color of the fit slabs
SUN_BEHIND = {'type': 'SUN', 'strength': 10.0, 'direction': (0.0, 0.0, 1.0)}  # travels +z toward the camera


def material(color, radius=SLAB_RADIUS, ior=1.4, g=0.0):
    return {'color': tuple(float(c) for c in color), 'radius': tuple(float(r) for r in radius),
            'ior': float(ior), 'anisotropy': float(g)}


def slab(thickness, albedo=0.9, width=0.08, fit=False):
    """A width x width x thickness box centred at the origin, thickness along z; the sun shines
    through it from -z and an orthographic camera looks at the exit face (+z). fit=True frames only
    the central 2 cm (a uniform patch whose mean is the infinite-slab transmission) at 16x16."""
    return {
        'name': f"slab_t{thickness * 1000:g}mm_a{albedo:g}" + ("_fit" if fit else ""),
        'kind': 'slab', 'geometry': {'type': 'box', 'size': (width, width, thickness), 'cuts': 48},
        'materials': [material((albedo,) * 3)],
        'light': SUN_BEHIND,
        'camera': {'type': 'ORTHO', 'location': (0.0, 0.0, 0.5), 'look_at': (0.0, 0.0, 0.0),
                   'ortho_scale': 0.02 if fit else width * 1.25},
        'film': (16, 16) if fit else (48, 36),
        'backlit': True,
    }


def sphere_side():
    return {
        'name': 'sphere_side', 'kind': 'sphere',
        'geometry': {'type': 'uv_sphere', 'radius': 0.02, 'segments': 96, 'rings': 48},
        'materials': [material((0.9, 0.8, 0.7), radius=(0.012, 0.006, 0.003))],
        'light': {'type': 'SUN', 'strength': 10.0, 'direction': (-1.0, 0.0, 0.0)},  # from +x
        'camera': {'type': 'PERSP', 'location': (0.0, 0.0, 0.1), 'look_at': (0.0, 0.0, 0.0), 'lens': 50.0},
        'film': (96, 72), 'backlit': False,
    }


def ply_object(name, path, height, color, radius):
    """A PLY mesh (y up) scaled to `height` metres, centred, back-lit: the sun shines from behind the
    object toward the camera, slightly from above so the silhouette glows."""
    return {
        'name': name, 'kind': 'mesh',
        'geometry': {'type': 'ply', 'path': path, 'height': height},
        'materials': [material(color, radius=radius)],
        'light': {'type': 'SUN', 'strength': 10.0, 'direction': (0.0, -0.35, 1.0)},
        'camera': {'type': 'PERSP', 'location': (0.0, 0.0, 2.4 * height), 'look_at': (0.0, 0.0, 0.0), 'lens': 50.0},
        'film': (96, 72), 'backlit': True,
    }


def shell_ear():
    """A thin curved shell (an ear-like cap): a 3 mm thick spherical cap of radius 3 cm, back-lit."""
    return {
        'name': 'shell_ear', 'kind': 'shell',
        'geometry': {'type': 'shell', 'radius': 0.03, 'thickness': 0.003, 'cap_angle': 70.0},
        'materials': [material((0.9, 0.6, 0.5), radius=(0.01, 0.004, 0.002))],
        'light': {'type': 'SUN', 'strength': 10.0, 'direction': (0.0, 0.0, 1.0)},
        'camera': {'type': 'PERSP', 'location': (0.0, 0.0, 0.13), 'look_at': (0.0, 0.0, 0.0), 'lens': 50.0},
        'film': (96, 72), 'backlit': True,
    }


def two_material():
    """A 1 cm thick slab-like box, left half (x < 0) one material, right half another, back-lit."""
    return {
        'name': 'two_material', 'kind': 'multi',
        'geometry': {'type': 'box', 'size': (0.08, 0.05, 0.008), 'cuts': 48, 'split_x': True},
        'materials': [material((0.9, 0.9, 0.9), radius=(0.02, 0.01, 0.005)),
                      material((0.8, 0.5, 0.3), radius=(0.006, 0.003, 0.0015))],
        'light': SUN_BEHIND,
        'camera': {'type': 'ORTHO', 'location': (0.0, 0.0, 0.5), 'look_at': (0.0, 0.0, 0.0), 'ortho_scale': 0.1},
        'film': (96, 72), 'backlit': True,
    }


def candle():
    """A wax candle (issue 11): Blender's primitive cylinder (32 sides, unsubdivided, so the per-pixel
    path matters), r = 1 cm, 4 cm tall along y, a point light 5 mm above its top; the camera sees the
    side, where light that entered the top face glows downward."""
    return {
        'name': 'candle', 'kind': 'candle',
        'geometry': {'type': 'cylinder', 'radius': 0.01, 'depth': 0.04, 'vertices': 32},
        'materials': [material((0.9, 0.85, 0.7), radius=(0.01, 0.008, 0.005))],
        'light': {'type': 'POINT', 'strength': 0.05, 'location': (0.0, 0.025, 0.0)},
        'camera': {'type': 'PERSP', 'location': (0.0, 0.0, 0.09), 'look_at': (0.0, 0.0, 0.0), 'lens': 50.0},
        'film': (72, 96), 'backlit': False,
    }


def skin_ears():
    """Skin ears (issue 11): Blender's Suzanne, 6 cm wide, facing the camera, lit from behind, with
    a skin-like radius in the proportion (1, 0.2, 0.1) of Blender's skin preset: red travels far,
    green and blue do not, so thin ears go warm and thick parts stay dark."""
    return {
        'name': 'skin_ears', 'kind': 'mesh',
        'geometry': {'type': 'monkey', 'width': 0.06},
        'materials': [material((0.9, 0.6, 0.45), radius=(0.01, 0.002, 0.001))],
        'light': {'type': 'SUN', 'strength': 10.0, 'direction': (0.0, -0.35, 1.0)},
        'camera': {'type': 'PERSP', 'location': (0.0, 0.0, 0.14), 'look_at': (0.0, 0.0, 0.0), 'lens': 50.0},
        'film': (96, 72), 'backlit': True,
    }


def lit_mesh(name, path, height, color, radius, direction):
    """A real mesh lit from the side or the front (issue 11): light that enters and leaves on the
    lit side, where the boundary condition and the source depth set the level."""
    d = ply_object(name, path, height, color, radius)
    d['light'] = {'type': 'SUN', 'strength': 10.0, 'direction': direction}
    d['backlit'] = False
    return d


def all_scenes(mesh_dir):
    """The comparison scenes of docs/fidelity.md (not the fit slabs)."""
    s = [slab(t) for t in SLAB_THICKNESS]
    s.append(sphere_side())
    s.append(ply_object('bunny', f"{mesh_dir}/bunny.ply", 0.05, (0.9, 0.8, 0.7), (0.012, 0.006, 0.003)))
    s.append(ply_object('dragon', f"{mesh_dir}/dragon_5k.ply", 0.05, (0.8, 0.9, 0.6), (0.008, 0.006, 0.003)))
    s.append(shell_ear())
    s.append(two_material())
    s.append(candle())
    s.append(skin_ears())
    s.append(lit_mesh('bunny_side', f"{mesh_dir}/bunny.ply", 0.05, (0.9, 0.8, 0.7), (0.012, 0.006, 0.003),
                      (-1.0, 0.0, 0.0)))
    s.append(lit_mesh('dragon_front', f"{mesh_dir}/dragon_5k.ply", 0.05, (0.8, 0.9, 0.6), (0.008, 0.006, 0.003),
                      (0.3, -0.3, -1.0)))
    return s


def fit_scenes():
    """The slabs the calibrated model is fitted on: five thicknesses times FIT_ALBEDOS."""
    return [slab(t, a, fit=True) for a in FIT_ALBEDOS for t in SLAB_THICKNESS]


def scene_hash(scene, renderer, samples, blender_version):
    """Cache key of one render: the scene description, the renderer and its sample count, the
    Blender version and the harness version."""
    blob = json.dumps({'scene': scene, 'renderer': renderer, 'samples': samples, 'blender': blender_version,
                       'harness': HARNESS_VERSION}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]
