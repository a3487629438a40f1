"""PLY reading for benchmarks (binary little-endian, float xyz, uchar-count int faces)."""
import numpy as np


def read_ply(path):
    with open(path, 'rb') as f:
        header = b''
        while not header.endswith(b'end_header\n'):
            header += f.read(1)
        lines = header.decode().split('\n')
        nv = int([l for l in lines if l.startswith('element vertex')][0].split()[-1])
        nf = int([l for l in lines if l.startswith('element face')][0].split()[-1])
        V = np.frombuffer(f.read(nv * 12), dtype='<f4').reshape(-1, 3)
        R = np.frombuffer(f.read(nf * 13), dtype=[('n', 'u1'), ('i', '<i4', (3,))])
    return V.astype(np.float32), R['i'].astype(np.int32)
