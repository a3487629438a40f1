"""`make package` (tools/package.py, issue 13): the add-on for Blender's own downloads resolves every
library inside itself except the C/C++ runtimes and the GL/EGL driver, loads them from its own lib/
folder, and installs into a fresh Blender user profile from the zip and bakes there."""
import glob
import os
import re
import subprocess
import sys
import zipfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGE = os.path.join(ROOT, 'build', 'package', 'lucent')
sys.path.insert(0, os.path.join(ROOT, 'tools'))
import package  # noqa: E402  (tools/package.py: its SYSTEM pattern is the contract under test)


def packaged_module():
    hits = glob.glob(os.path.join(PACKAGE, 'lucent_native*.so'))
    if not hits:
        pytest.fail(f'{PACKAGE} has no module: run make package')
    return hits[0]


def clean_env():
    env = {k: v for k, v in os.environ.items() if not k.startswith('LD_')}
    env['PATH'] = os.environ.get('PATH', '/usr/bin:/bin')
    return env


@pytest.mark.parametrize('binary', ['module', 'reader'])
def test_every_library_resolves_inside_the_package_or_is_a_runtime(binary):
    """The module, and the VDB reader executable it starts beside itself (native/src/io/reader)."""
    lib = os.path.join(PACKAGE, 'lib')
    path = packaged_module() if binary == 'module' else os.path.join(PACKAGE, package.READER)
    out = subprocess.run(['ldd', path], capture_output=True, text=True, check=True, env=clean_env())
    outside = []
    for line in out.stdout.splitlines():
        m = re.match(r'\s*(\S+)\s+=>\s+(\S+)', line)
        assert 'not found' not in line, line
        if m and not os.path.realpath(m.group(2)).startswith(os.path.realpath(lib) + os.sep):
            outside.append(m.group(1))
    assert outside, 'ldd listed nothing outside the package: the check would not see a leak'
    leaks = [n for n in outside if not package.SYSTEM.match(n)]
    assert not leaks, f'libraries taken from the system: {leaks}'
    assert any('libopenvdb' in line for line in out.stdout.splitlines()), out.stdout
    # The bundled libraries themselves point at their own folder.
    for so in glob.glob(os.path.join(lib, '*.so*')):
        dyn = subprocess.run(['readelf', '-d', so], capture_output=True, text=True, check=True).stdout
        assert re.search(r'R(UN)?PATH.*\[\$ORIGIN\]', dyn), so


def test_the_module_loads_its_libraries_from_the_package():
    """Import the packaged module with no LD_* variables and compare the files the process maps before
    and after: every library the import brings in comes from the package's lib/ folder or is a runtime.
    (A library the interpreter had loaded already, such as libz, is shared by soname, as in Blender.)"""
    code = ("import sys; before = open('/proc/self/maps').read(); sys.path.insert(0, sys.argv[1]); "
            "import lucent_native; print(before); print('=' * 8); print(open('/proc/self/maps').read())")
    p = subprocess.run([sys.executable, '-c', code, PACKAGE], capture_output=True, text=True, env=clean_env())
    assert p.returncode == 0, p.stderr
    before, after = p.stdout.split('=' * 8)

    def libraries(maps):
        return {line.split()[-1] for line in maps.splitlines() if line.strip() and '.so' in line.split()[-1]}

    new = libraries(after) - libraries(before)
    lib = os.path.join(PACKAGE, 'lib') + os.sep
    from_package = {f for f in new if f.startswith(lib)}
    assert len(from_package) >= 10, sorted(new)  # openvdb, OpenEXR, TBB, Boost, gomp...
    others = sorted(f for f in new - from_package if not f.startswith(PACKAGE + os.sep))
    assert all(package.SYSTEM.match(os.path.basename(f)) for f in others), others


def test_archives_hold_the_add_on_and_the_manifest():
    version = package.version()
    legacy = os.path.join(ROOT, 'build', f'lucent-{version}-linux-x64.zip')
    extension = os.path.join(ROOT, 'build', f'lucent-{version}-linux-x64-extension.zip')
    with zipfile.ZipFile(legacy) as z:
        names = set(z.namelist())
        assert 'lucent/__init__.py' in names and 'lucent/blender_manifest.toml' in names
        assert any(n.startswith('lucent/lib/libopenvdb') for n in names)
    with zipfile.ZipFile(extension) as z:
        names = set(z.namelist())
        assert 'blender_manifest.toml' in names and '__init__.py' in names
        manifest = z.read('blender_manifest.toml').decode()
        assert 'platforms = ["linux-x64"]' in manifest and f'version = "{version}"' in manifest


INSTALL_AND_BAKE = r'''
import sys, math, addon_utils, bpy, numpy as np
zip_path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.preferences.addon_install(filepath=zip_path)
mod = addon_utils.enable("lucent", default_set=True, handle_error=None)
assert mod is not None and mod.__file__.startswith(bpy.utils.user_resource("SCRIPTS")), mod
from lucent import bridge
native = bridge.native()
print("MODULE", native.__file__)
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.05)
ob = bpy.context.active_object
m = bpy.data.materials.new("m"); m.use_nodes = True
p = m.node_tree.nodes["Principled BSDF"]
p.inputs["Subsurface"].default_value = 1.0
p.inputs["Subsurface Radius"].default_value = (0.03, 0.015, 0.008)
ob.data.materials.append(m)
ld = bpy.data.lights.new("sun", "SUN"); ld.energy = 10.0
sun = bpy.data.objects.new("sun", ld); bpy.context.scene.collection.objects.link(sun)
sun.rotation_euler = (math.radians(90), 0, 0)
ob.lucent.enabled = True
assert bpy.ops.lucent.bake_frame() == {"FINISHED"}
print("BAKED", ob.lucent.last_message)
# The VDB reader the zip installed beside the module (zipfile drops its execute bit; the module
# restores it) reads a grid back.
import os, tempfile
vdb = os.path.join(tempfile.mkdtemp(), "g.vdb")
d = np.arange(24, dtype=np.float32).reshape(4, 3, 2)
native.write_vdb(vdb, {"density": d}, (0.0, 0.0, 0.0), 0.1)
back = native.read_vdb(vdb, "density")
print("VDB", int(np.array_equal(np.asarray(back["data"]).reshape(4, 3, 2), d)))
'''


def test_installs_into_a_fresh_user_profile_and_bakes(tmp_path):
    zip_path = os.path.join(ROOT, 'build', f'lucent-{package.version()}-linux-x64.zip')
    env = clean_env()
    env.pop('DISPLAY', None)
    env.update({'BLENDER_USER_SCRIPTS': str(tmp_path / 'scripts'), 'BLENDER_USER_CONFIG': str(tmp_path / 'config'),
                'EGL_PLATFORM': 'surfaceless'})
    script = tmp_path / 'install_and_bake.py'
    script.write_text(INSTALL_AND_BAKE)
    p = subprocess.run(['blender', '-b', '--factory-startup', '-noaudio', '--python-exit-code', '1',
                        '--python', str(script), '--', zip_path], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    module = next(line.split(' ', 1)[1] for line in p.stdout.splitlines() if line.startswith('MODULE '))
    assert module.startswith(str(tmp_path / 'scripts')), module
    assert 'BAKED baked' in p.stdout, p.stdout[-2000:]
    assert 'VDB 1' in p.stdout, p.stdout[-2000:]
