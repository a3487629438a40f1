"""Error metrics on lit pixels (docs/fidelity.md). Images: (H, W, 4) float linear RGBA."""

import numpy as np


def lit_mask(ref, alpha_min=0.99, rel_min=1e-3):
    """Pixels fully covered by the object in the reference (alpha >= alpha_min, which drops the
    anti-aliased silhouette) whose reference luminance is above rel_min of the 99th percentile."""
    a = ref[..., 3] >= alpha_min
    lum = ref[..., :3].mean(-1)
    if not a.any():
        return a
    return a & (lum > rel_min * np.percentile(lum[a], 99))


def errors(x, r, mask):
    """relative L1 = sum|x - r| / sum r; relMSE = mean((x - r)^2 / (r^2 + eps)) with eps = (0.01 mean r)^2;
    their scale-invariant variants after the least-squares scale s = <x, r> / <x, x>. Over the
    mask's pixels and the three channels."""
    X = x[..., :3][mask].astype(np.float64).ravel()
    R = r[..., :3][mask].astype(np.float64).ravel()
    if R.size == 0 or R.sum() <= 0:
        return {'rel_l1': np.nan, 'rel_mse': np.nan, 'si_rel_l1': np.nan, 'si_rel_mse': np.nan, 'scale': np.nan}
    eps = (0.01 * R.mean()) ** 2

    def l1(a):
        return float(np.abs(a - R).sum() / R.sum())

    def mse(a):
        return float(np.mean((a - R) ** 2 / (R ** 2 + eps)))

    xx = float(np.dot(X, X))
    s = float(np.dot(X, R) / xx) if xx > 0 else 0.0
    return {'rel_l1': l1(X), 'rel_mse': mse(X), 'si_rel_l1': l1(s * X), 'si_rel_mse': mse(s * X), 'scale': s}


def to_srgb8(img, exposure=1.0):
    """Display image: linear RGB times exposure -> sRGB 8-bit, on black."""
    c = np.clip(img[..., :3] * exposure, 0, 1)
    c = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return (c * 255 + 0.5).astype(np.uint8)
