"""`make package`: a self-contained Lucent add-on for Blender's own Linux downloads.

The module from `make build` needs about twenty Debian libraries (OpenVDB, OpenEXR, TBB, Boost,
blosc, libgomp...). This script copies the assembled add-on (build/addon/lucent) into
build/package/lucent, bundles every shared library that the module and the VDB reader executable
(lucent_vdb_reader) load and that is not part of the base system into lucent/lib/, and points them
and each bundled library at that folder with an $ORIGIN-relative DT_RPATH (patchelf --force-rpath:
unlike RUNPATH it also governs the libraries' own dependencies and wins over LD_LIBRARY_PATH). What
stays outside is what every Linux Blender runs on anyway: glibc, libstdc++/libgcc_s and the GL/EGL
driver (libglvnd's libEGL, libOpenGL, libGLdispatch).

It writes two archives:
  build/lucent-<version>-linux-x64.zip            legacy add-on (Preferences > Add-ons > Install)
  build/lucent-<version>-linux-x64-extension.zip  Blender 4.2+ extension (blender_manifest.toml at
                                                  its root; Get Extensions > Install from Disk)
The module is built for CPython 3.11, the Python of Blender 4.x's downloads and of Debian's 3.4.
"""

import os
import re
import shutil
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.path.join(ROOT, 'build')
SOURCE = os.path.join(BUILD, 'addon', 'lucent')
OUT = os.path.join(BUILD, 'package', 'lucent')
READER = 'lucent_vdb_reader'

# Libraries the package may take from the system: the C and C++ runtimes and the GL/EGL driver.
SYSTEM = re.compile(r'^(linux-vdso|ld-linux|libc|libm|libdl|librt|libpthread|libstdc\+\+|libgcc_s|libEGL|'
                    r'libOpenGL|libGL|libGLX|libGLdispatch)\.so')


def ldd(path):
    """{soname: resolved path} of everything path loads (transitively), by the dynamic loader itself."""
    out = subprocess.run(['ldd', path], capture_output=True, text=True, check=True,
                         env={'PATH': os.environ.get('PATH', '/usr/bin:/bin')}).stdout
    deps = {}
    for line in out.splitlines():
        m = re.match(r'\s*(\S+)\s+=>\s+(\S+)\s+\(', line)
        if m:
            deps[m.group(1)] = m.group(2)
        elif 'not found' in line:
            raise SystemExit(f"package: {path} needs {line.split()[0]}, which is not found")
    return deps


def module_path(folder):
    hits = [f for f in os.listdir(folder) if f.startswith('lucent_native') and f.endswith('.so')]
    if len(hits) != 1:
        raise SystemExit(f"package: expected one lucent_native*.so in {folder}, found {hits}")
    return os.path.join(folder, hits[0])


def version():
    with open(os.path.join(ROOT, 'addon', 'blender_manifest.toml')) as f:
        return re.search(r'^version\s*=\s*"([^"]+)"', f.read(), re.M).group(1)


def set_rpath(path, rpath):
    subprocess.run(['patchelf', '--force-rpath', '--set-rpath', rpath, path], check=True)


def zip_folder(folder, dest, prefix):
    if os.path.exists(dest):
        os.remove(dest)
    with zipfile.ZipFile(dest, 'w', zipfile.ZIP_DEFLATED) as z:
        for base, dirs, files in os.walk(folder):
            dirs.sort()
            for name in sorted(files):
                full = os.path.join(base, name)
                rel = os.path.relpath(full, folder)
                info = zipfile.ZipInfo(os.path.join(prefix, rel) if prefix else rel)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (os.stat(full).st_mode & 0xFFFF) << 16
                with open(full, 'rb') as f:
                    z.writestr(info, f.read())


def main():
    if not os.path.isdir(SOURCE):
        raise SystemExit("package: build/addon/lucent is missing; run make build first")
    if shutil.which('patchelf') is None:
        raise SystemExit("package: patchelf is missing (make deps installs it)")
    shutil.rmtree(os.path.dirname(OUT), ignore_errors=True)
    shutil.copytree(SOURCE, OUT, ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
    lib = os.path.join(OUT, 'lib')
    os.makedirs(lib)
    module = module_path(OUT)
    # The VDB reader (native/src/io/reader) is an executable the module starts beside itself: its
    # libraries are bundled too (OpenVDB's are the module's as well), and it gets the same rpath.
    reader = os.path.join(OUT, READER)
    if not os.path.isfile(reader):
        raise SystemExit(f"package: {reader} is missing; run make build first")
    needed = {**ldd(module), **ldd(reader)}
    bundled = sorted((name, path) for name, path in needed.items() if not SYSTEM.match(name))
    for name, path in bundled:
        dest = os.path.join(lib, name)
        shutil.copy2(os.path.realpath(path), dest)
        os.chmod(dest, 0o755)
        set_rpath(dest, '$ORIGIN')
    set_rpath(module, '$ORIGIN/lib')
    set_rpath(reader, '$ORIGIN/lib')
    os.chmod(reader, 0o755)
    v = version()
    legacy = os.path.join(BUILD, f'lucent-{v}-linux-x64.zip')
    extension = os.path.join(BUILD, f'lucent-{v}-linux-x64-extension.zip')
    zip_folder(OUT, legacy, 'lucent')
    zip_folder(OUT, extension, '')
    size = sum(os.path.getsize(os.path.join(lib, n)) for n, _ in bundled) / 2 ** 20
    print(f"package: {len(bundled)} libraries bundled ({size:.0f} MiB) -> {os.path.relpath(legacy, ROOT)}, "
          f"{os.path.relpath(extension, ROOT)}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
