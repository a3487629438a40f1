"""A wrong Python type for a standalone function's parameter is a ValueError naming the function, the
argument and what it must be (issue 17), not pybind11's "incompatible function arguments" TypeError;
the same for an unknown keyword, a missing argument and too many. native/bindings/convert_arguments.cpp
does it once for the whole module. The reproducers are the fuzz campaign's type_error inputs."""
import numpy as np
import pytest


def tri():
    return np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], np.int32)


def public_functions(ln):
    return sorted(n for n in dir(ln) if not n.startswith('_') and type(getattr(ln, n)).__name__ ==
                  'builtin_function_or_method')


@pytest.mark.parametrize('call, message', [
    # (the function, its arguments) -> the message the ValueError must hold
    (lambda ln: ln.voxelize(*tri(), resolution='x'), r'voxelize\(\): resolution must be an integer, got str'),
    (lambda ln: ln.voxelize(*tri(), resolution=2**70), r'resolution must be an integer in the int32 range'),
    (lambda ln: ln.voxelize(*tri(), resolution=8.0), r'resolution must be an integer, got float'),
    (lambda ln: ln.voxelize(*tri(), voxel_size='0.1'), r'voxel_size must be a number, got str'),
    (lambda ln: ln.voxelize(*tri(), inside=3), r'inside must be a string, got int'),
    (lambda ln: ln.diffuse_transmittance(None), r'diffuse_transmittance\(\): eta must be a number, got NoneType'),
    (lambda ln: ln.fresnel_transmittance(1.3, [0.5]), r'cos_i must be a number, got list'),
    (lambda ln: ln.display_cutoff(1.0, 1.3, bits=2.5), r'display_cutoff\(\): bits must be an integer, got float'),
    (lambda ln: ln.auto_resolution(1.0, ({'sigma_t': 1.0},)), r'auto_resolution\(\): media must be a list, got tuple'),
    (lambda ln: ln.shortest_paths(np.ones((2, 2, 2), np.float32), np.zeros((2, 2, 2), np.float32), 0.1,
                                  connectivity='26'), r'shortest_paths\(\): connectivity must be an integer, got str'),
    (lambda ln: ln.read_vdb(7), r'read_vdb\(\): path must be a string, got int'),
    (lambda ln: ln.write_vdb('x.vdb', [], (0, 0, 0), 0.1), r'write_vdb\(\): grids must be a dict, got list'),
    (lambda ln: ln.write_vdb('x.vdb', {}, (0, 0, 0), object()), r'voxel_size must be a number, got object'),
    (lambda ln: ln.bake(*tri(), [], [], {'resolution': 8}),
     r'bake\(\): params must be a lucent_native.BakeParams, got dict'),
])
def test_a_wrong_type_names_the_argument(ln, call, message):
    with pytest.raises(ValueError, match=message):
        call(ln)


def test_unknown_keyword_missing_argument_and_count(ln):
    v, t = tri()
    with pytest.raises(ValueError, match=r"voxelize\(\): unknown keyword argument 'resolutoin'"):
        ln.voxelize(v, t, resolutoin=8)
    with pytest.raises(ValueError, match=r"voxelize\(\): missing argument 'triangles'"):
        ln.voxelize(v)
    with pytest.raises(ValueError, match=r"diffuse_transmittance\(\): takes at most 1 arguments, got 2"):
        ln.diffuse_transmittance(1.3, 1.0)
    with pytest.raises(ValueError, match=r"voxelize\(\): got two values for 'vertices'"):
        ln.voxelize(v, t, vertices=v)


def test_every_function_is_covered(ln):
    # An unknown keyword reaches the wrapper's diagnosis for every module-level function, so none was
    # left with pybind11's TypeError (an overload set would be, and must then be handled).
    names = public_functions(ln)
    assert len(names) > 20
    for name in names:
        with pytest.raises(ValueError, match=rf"{name}\(\): unknown keyword argument 'no_such_argument'"):
            getattr(ln, name)(no_such_argument=1)


def test_errors_from_inside_and_results_pass_through(ln):
    v, t = tri()
    # A call that binds returns what it did before; the body's own errors keep their type and text.
    assert ln.diffuse_transmittance(1.3) == pytest.approx(ln.diffuse_transmittance(eta=1.3))
    assert ln.voxelize(*_box(), resolution=8).shape[0] > 0
    with pytest.raises(ValueError, match='must be finite and > 0'):
        ln.voxelize(v, t, voxel_size=-1.0)

    class Stop(Exception):
        pass

    def progress(f):
        raise Stop('mine')
    with pytest.raises(Stop, match='mine'):
        ln.voxelize(*_box(), resolution=32, inside='winding', progress=progress)
    with pytest.raises(ln.Cancelled):
        ln.voxelize(*_box(), resolution=32, inside='winding', progress=lambda f: True)


def test_docstrings_keep_their_signature(ln):
    # help() and the add-on's tooltips read __doc__: the wrapper keeps the original's, signature first.
    for name in public_functions(ln):
        doc = getattr(ln, name).__doc__
        assert doc.startswith(name + '('), (name, doc[:80])
        assert '*args' not in doc.split('\n')[0], name
    assert 'resolution: int = 64' in ln.voxelize.__doc__


def _box():
    c = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], np.float32)
    t = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
    return c, t
