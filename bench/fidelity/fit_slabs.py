"""Fit the calibrated model's constants to the Cycles fit slabs (fit_render.py), slabs only.

Continuum model of a back-lit slab of thickness T under a sun of irradiance E at normal incidence
(docs/model.md, "Calibrated model"):
    L(T) = N(alpha) * Ft_d(eta) * Ft(eta, 1) * E * exp(-sigma_edge T)
    sigma_edge = a * sigma_t * x,   x = sqrt(3 (1 - alpha + b) (1 - g alpha))
    N(alpha)   = c * x^p
(the engine's Eq. 1-3 with the edge extinction sigma_edge and the seed irradiance scaled by N).
Fitted: a, b, c, p by weighted least squares on log L (weight 1 / relative standard error, points
with a relative error over 30 % left out). Prints the constants and the per-slab residuals."""

import json
import math
import os
import sys

import numpy as np
from scipy.optimize import least_squares

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), 'addon'))
import materials  # noqa: E402
import scenes  # noqa: E402
from fit_render import slab_table  # noqa: E402

ETA = 1.4
E = scenes.SUN_BEHIND['strength']


def fresnel_normal(eta):
    return 1.0 - ((eta - 1.0) / (eta + 1.0)) ** 2


def ft_diffuse(eta):
    return 1.0 - materials.fresnel_diffuse_reflectance(eta)


def medium_of(albedo):
    m, _ = materials.medium_from_subsurface((albedo,) * 3, scenes.SLAB_RADIUS, 0.0, ETA, materials.RW_SKIN, (3, 4))
    return m


def predict(theta, sigma_t, alpha, g, T):
    a, b, c, p = theta
    x = np.sqrt(3.0 * np.maximum(1.0 - alpha + b, 1e-12) * (1.0 - g * alpha))
    N = c * x ** p
    return N * ft_diffuse(ETA) * fresnel_normal(ETA) * E * np.exp(-a * sigma_t * x * T)


def data():
    rows = []
    for A, T, mean, se, _ in slab_table():
        m = medium_of(A)
        for ch in range(3):
            rel = se[ch] / mean[ch] if mean[ch] > 0 else np.inf
            rows.append((A, T, ch, m['sigma_t'][ch], m['albedo'][ch], mean[ch], rel))
    return rows


def fit(max_rel=0.3):
    rows = [r for r in data() if r[6] <= max_rel]
    st = np.array([r[3] for r in rows])
    al = np.array([r[4] for r in rows])
    T = np.array([r[1] for r in rows])
    L = np.array([r[5] for r in rows])
    w = 1.0 / np.maximum(np.array([r[6] for r in rows]), 0.02)

    def res(th):
        return (np.log(predict(th, st, al, 0.0, T)) - np.log(L)) * w

    sol = least_squares(res, x0=[1.0, 0.005, 0.5, 0.7], bounds=([0.1, 0.0, 1e-3, -2.0], [10.0, 0.1, 10.0, 3.0]))
    return sol.x, rows


if __name__ == '__main__':
    theta, rows = fit()
    print("fitted a=%.5g b=%.5g c=%.5g p=%.5g" % tuple(theta))
    out = []
    for A, T, ch, st, al, L, rel in data():
        pr = predict(theta, st, al, 0.0, T)
        tr = math.sqrt(3 * (1 - al)) * st  # textbook sigma_tr, for the table
        used = rel <= 0.3
        out.append({'albedo': A, 'thickness_mm': T * 1000, 'channel': 'RGB'[ch], 'cycles': float(L),
                    'rel_se': float(rel), 'calibrated': float(pr), 'ratio': float(pr / L) if L > 0 else None,
                    'used': bool(used), 'sigma_t': st, 'sigma_tr': tr,
                    'sigma_edge': float(theta[0] * st * math.sqrt(3 * (1 - al + theta[1])))})
        print(f"A={A:.1f} T={T * 1000:4.1f}mm {'RGB'[ch]} cycles={L:.4g} (se {rel:.2%}) model={pr:.4g} "
              f"ratio={pr / L if L > 0 else float('nan'):.3f} {'' if used else '(not used)'}")
    with open(os.path.join(HERE, 'cache', 'fit_slabs.json'), 'w') as f:
        json.dump({'theta': list(theta), 'rows': out}, f, indent=1)
    # the attenuation per radius at each albedo (the "6.2/r" number), calibrated vs textbook
    for A in scenes.FIT_ALBEDOS:
        m = medium_of(A)
        st, al = m['sigma_t'][0], m['albedo'][0]
        print(f"A={A}: sigma_t*r={st * 0.02:.2f}  sigma_tr*r={math.sqrt(3 * (1 - al)) * st * 0.02:.2f}  "
              f"calibrated*r={theta[0] * st * math.sqrt(3 * (1 - al + theta[1])) * 0.02:.2f}")
