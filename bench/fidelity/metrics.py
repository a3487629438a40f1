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


def hue_angle(rgb):
    """Chroma angle (radians) of linear RGB in the opponent plane a = R - (G + B) / 2,
    b = (sqrt 3 / 2)(G - B), the hexagonal hue of Smith 1978 without the sRGB curve. It does not
    change when the colour is scaled, so the hue error is apart from the level (rel. L1 has that).
    Returns (angle, chroma)."""
    a = rgb[..., 0] - 0.5 * (rgb[..., 1] + rgb[..., 2])
    b = 0.8660254 * (rgb[..., 1] - rgb[..., 2])
    return np.arctan2(b, a), np.hypot(a, b)


def hue_error(x, r, mask):
    """Mean chroma-angle difference (degrees, 0-180) between x and r on the mask's pixels, weighted
    by the reference's luminance (Rec. 709 Y). A pixel x leaves black counts 180 (no hue at all)."""
    X = x[..., :3][mask].astype(np.float64)
    R = r[..., :3][mask].astype(np.float64)
    w = R @ np.array([0.2126, 0.7152, 0.0722])
    if R.size == 0 or w.sum() <= 0:
        return np.nan
    hx, cx = hue_angle(X)
    hr, _ = hue_angle(R)
    d = np.abs(np.angle(np.exp(1j * (hx - hr))))
    d = np.where(cx > 0, d, np.pi)
    return float(np.degrees((w * d).sum() / w.sum()))
