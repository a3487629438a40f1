"""The continuous diffusion model alone (no grid) against Cycles' fit slabs (fit_render.py: Subsurface
Color 0.5 / 0.7 / 0.9, 2-16 mm, lit from behind): the exit radiance E T(z0) / pi of the 1D closed form
(thin_slab_grid.slab_green) over Cycles' mean, per channel, for two source models:
  point:       every source at the cosine-entry mean depth z0 = 2 / (3 sigma_t'), as the bake has it;
  distributed: the first event's depth Z = mu s, s ~ Exp(sigma_t'), mu cosine-distributed (pdf 2 mu),
               a first flight past the slab counting as transmitted.
'-' where Cycles' standard error is over 30 %. Needs the fit slabs' references in the cache.
    /usr/bin/python3 experiments/slab_continuous.py [path/to/build/native]
    FLOORS=0,0.002,0.003 ...   (instead: the point model's spread over the slabs for each walk-cap floor b)
    CAP=3 FLOORS=0.006,0.008   (the cap as survival 1 - (1 - e^{-b n})^K: sum_j (-1)^(j+1) C(K,j) T(j b))"""
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'build', 'native'))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, 'addon'))
sys.path.insert(0, HERE)
import fit_slabs  # noqa: E402
import lucent_native as ln  # noqa: E402
from fit_render import slab_table  # noqa: E402
from thin_slab_grid import INDEX_MATCHED_A, slab_green  # noqa: E402


def floor_scan(floors, A, K=1):
    """Per floor b: mean |ln(model / Cycles)| and the range of the ratio over the slabs, per colour.
    K > 1: Cycles' 256-event cap as the survival 1 - (1 - e^{-b n})^K of a path of n events instead of
    e^{-b n}: expanded, a signed sum of K steady solutions with floors b, 2b, .. K b (each e^{-j b n} is
    an added absorption j b sigma_t), flat for short paths and falling faster for long ones."""
    table = slab_table()
    weights = [(-1) ** (j + 1) * math.comb(K, j) for j in range(1, K + 1)]
    for b in floors:
        rows = []
        for albedo, T, mean, se, _ in table:
            m = fit_slabs.medium_of(albedo)
            st, al = np.array(m['sigma_t']), np.array(m['albedo'])
            ssp = st * al * (1 - m['anisotropy'])
            for c in range(3):
                if mean[c] > 0 and se[c] / mean[c] < 0.3:
                    L = 0.0
                    for j, w in enumerate(weights, start=1):
                        saj = st[c] * (1 - al[c] + j * b)
                        Tr = slab_green(T, saj, ssp[c], A)[1]
                        L += w * fit_slabs.E * Tr((2 / 3) / (saj + ssp[c])) / np.pi
                    rows.append((albedo, L / mean[c]))
        r = np.array([x[1] for x in rows])
        per = ' '.join(f"Color {a}: {min(x for c, x in rows if c == a):.2f}-{max(x for c, x in rows if c == a):.2f}"
                       for a in sorted({c for c, _ in rows}))
        print(f"b {b:.4f}: mean |ln ratio| {np.abs(np.log(r)).mean():.3f}, {per}")


def main():
    A = INDEX_MATCHED_A
    if os.environ.get('FLOORS'):
        return floor_scan([float(x) for x in os.environ['FLOORS'].split(',')], A, int(os.environ.get('CAP', 1)))
    b = ln.calibrated_params()['absorption_floor']
    mu = (np.arange(64) + 0.5) / 64
    s, ws = np.polynomial.laguerre.laggauss(40)
    for albedo, T, mean, se, _ in slab_table():
        m = fit_slabs.medium_of(albedo)
        st, al = np.array(m['sigma_t']), np.array(m['albedo'])
        sa, ssp = st * (1 - al + b), st * al * (1 - m['anisotropy'])
        point, spread = [], []
        for c in range(3):
            stp = sa[c] + ssp[c]
            Tr = slab_green(T, sa[c], ssp[c], A)[1]
            point.append(fit_slabs.E * Tr((2 / 3) / stp) / np.pi)
            acc = sum(2 * u * (ws * np.where(u * s / stp < T, Tr(np.minimum(u * s / stp, T)), 1.0)).sum()
                      for u in mu) / len(mu)
            spread.append(fit_slabs.E * acc / np.pi)
        ok = (se / np.maximum(mean, 1e-30) < 0.3) & (mean > 0)
        cells = [' '.join(f'{q[c] / mean[c]:.2f}' if ok[c] else '-' for c in range(3)) for q in (point, spread)]
        print(f"Color {albedo:.1f} {T * 1e3:4.0f} mm   point {cells[0]}   distributed {cells[1]}")


if __name__ == '__main__':
    main()
