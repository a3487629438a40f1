"""lucent_native.Digest, the add-on's input hash (gather.input_hash): XXH3-128 of the bytes as they
lie in memory, whatever object carries them."""

import numpy as np
import pytest

def hexdigest(ln, *pieces):
    d = ln.Digest()
    for p in pieces:
        d.update(p)
    return d.hexdigest()


def test_known_value_of_the_library(ln):
    # xxHash 0.8's XXH3_128bits("abc"), canonical (big-endian) hex.
    assert hexdigest(ln, b"abc") == "06b05ab6733a618578af5f94892f3950"
    assert hexdigest(ln, b"a", b"bc") == hexdigest(ln, b"abc")


def test_an_array_hashes_as_its_bytes(ln):
    rng = np.random.default_rng(3)
    v = rng.random((1000, 3), dtype=np.float32)
    whole = hexdigest(ln, v)
    assert whole == hexdigest(ln, v.tobytes()) == hexdigest(ln, memoryview(v).cast('B'))
    assert whole == hexdigest(ln, v[:400], v[400:])  # row slices are contiguous
    moved = v.copy()
    moved[999, 2] = np.nextafter(moved[999, 2], np.float32(2))
    assert hexdigest(ln, moved) != whole


def test_a_strided_view_is_refused_not_misread(ln):
    v = np.arange(30, dtype=np.float32).reshape(10, 3)
    with pytest.raises(ValueError, match="C-contiguous"):
        ln.Digest().update(v[:, 1])
    with pytest.raises(ValueError, match="C-contiguous"):
        ln.Digest().update(v.T)
    assert hexdigest(ln, np.ascontiguousarray(v[:, 1])) == hexdigest(ln, v[:, 1].copy())


def test_reading_does_not_consume_it(ln):
    d = ln.Digest()
    d.update(b"lucent")
    first = d.hexdigest()
    assert d.hexdigest() == first and len(first) == 32
    d.update(b"!")
    assert d.hexdigest() == hexdigest(ln, b"lucent!")


def test_data_without_the_buffer_protocol_is_a_value_error(ln):
    for bad in ('text', None, 3.5, [1, 2]):
        with pytest.raises(ValueError, match="bytes or a C-contiguous array"):
            ln.Digest().update(bad)
