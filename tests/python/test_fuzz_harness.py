"""The fuzz harness (tests/fuzz) itself: it has a generator for every public function and class of
the module, and a short fixed-seed pass of the native generators on this build ends with no finding
(the long campaign is `make fuzz`, the sanitized pass `make test-asan`; docs/reliability.md)."""
import json
import os
import subprocess
import sys

from conftest import ROOT, _native_dir

FUZZ = os.path.join(ROOT, 'tests', 'fuzz')
# Not called with arguments: the exception class, enums, and the result type voxelize returns.
NOT_CALLED = {'Cancelled', 'Model', 'Backend', 'Grid'}


def generators():
    sys.path.insert(0, FUZZ)
    try:
        import generators as gen
    finally:
        sys.path.remove(FUZZ)
    return gen


def test_every_public_name_has_a_generator(ln):
    public = {n for n in dir(ln) if not n.startswith('_') and callable(getattr(ln, n))} - NOT_CALLED
    assert public - generators().COVERED == set(), 'no fuzz generator for these'


def test_a_short_pass_has_no_finding(tmp_path):
    # Every native generator a few times (the add-on's cache reader is the add-on's tests' concern).
    names = sorted(set(generators().GENERATORS) - {'cache.lookup', 'gpu_info'})
    env = dict(os.environ, LUCENT_NATIVE_DIR=_native_dir())
    # Under ASan (libasan preloaded, as make test-asan does) the harness allows the slower reader.
    sanitized = ['--sanitized'] if 'libasan' in os.environ.get('LD_PRELOAD', '') else []
    r = subprocess.run([sys.executable, os.path.join(FUZZ, 'fuzz.py'), '--seed', '11', '-n', str(6 * len(names)),
                        '--only', ','.join(names), '--quiet', '--out', str(tmp_path)] + sanitized,
                       env=env, capture_output=True, text=True, timeout=600)
    summary = json.load(open(tmp_path / 'summary.json'))
    assert summary['findings'] == [], r.stdout[-3000:]
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    classes = {c for counts in summary['counts'].values() for c in counts}
    assert classes <= {'ok', 'typed_error', 'callback'}, summary['counts']
