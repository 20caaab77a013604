"""Procedural surface materials: wood, laminate, tile and carpet floors, painted and papered walls with
skirting, doors, fabrics, shelves of books, rugs, framed prints, windows and ceiling lamps.

A recipe is a dict ``{"kind": ..., "colors": [[r, g, b], [r, g, b]], "seed": int}`` (plus ``"image"`` for
prints); the same recipe always gives the same pixels. :data:`KINDS` says how each kind is laid on a box:
``world`` textures tile the world in metres (floors and walls line up across boxes), ``box`` textures start
at each box's corner (doors), ``fit`` textures stretch once over every face of their box (prints, shelves).
Every image tiles seamlessly (periodic noise), so a floor shows no seams at tile borders.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["KINDS", "SurfaceKind", "draw_recipe", "prints", "render_texture"]

PX_PER_M = 128  # 1 texel = 7.8 mm: finer than a 320×240 pixel beyond 1.6 m, mipmapped when far


@dataclass(frozen=True)
class SurfaceKind:
    """How a kind is drawn and laid: ``tile_m`` (width, height) of one image in metres (None: ``fit``),
    ``anchor`` (``world``, ``box`` or ``fit``), light it emits (0–1) and specular reflectance (0–1)."""

    palette: tuple[tuple[int, int, int], ...]
    tile_m: tuple[float, float] | None = (1.0, 1.0)
    anchor: str = "world"
    emission: float = 0.0
    specular: float = 0.1
    fit_px: tuple[int, int] = (128, 128)


_WOODS = ((176, 136, 92), (120, 86, 58), (196, 170, 132), (150, 98, 66), (150, 140, 128), (92, 66, 48))
_PAINTS = ((232, 229, 220), (233, 222, 198), (206, 205, 199), (184, 193, 174), (190, 203, 212), (214, 199, 178),
           (231, 217, 172), (199, 189, 179), (220, 208, 200))
_FABRICS = ((78, 78, 84), (56, 64, 88), (188, 173, 150), (96, 110, 86), (148, 88, 62), (140, 140, 138),
            (92, 110, 138), (182, 150, 76), (160, 130, 130))
_NEUTRALS = ((230, 228, 222), (48, 48, 52), (150, 150, 148), (196, 188, 172))

KINDS: dict[str, SurfaceKind] = {
    "floor-wood": SurfaceKind(_WOODS, (2.0, 2.0), specular=0.2),
    "floor-laminate": SurfaceKind(((186, 160, 120), (140, 122, 102), (200, 190, 170), (122, 112, 102)), (2.0, 2.0),
                                  specular=0.25),
    "floor-tile": SurfaceKind(((224, 221, 214), (204, 190, 166), (160, 160, 158), (168, 102, 78), (96, 100, 106)),
                              (2.0, 2.0), specular=0.3),
    "floor-carpet": SurfaceKind(((130, 128, 124), (174, 160, 140), (106, 115, 130), (116, 125, 110), (124, 106, 92)),
                                (2.0, 2.0), specular=0.0),
    "wall-paint": SurfaceKind(_PAINTS, (2.0, 2.6), specular=0.05),
    "wall-stripes": SurfaceKind(_PAINTS, (2.0, 2.6), specular=0.05),
    "wall-pattern": SurfaceKind(_PAINTS, (2.0, 2.6), specular=0.05),
    "wall-panelled": SurfaceKind(_PAINTS, (2.0, 2.6), specular=0.08),
    "door-wood": SurfaceKind(_WOODS, (0.95, 2.1), anchor="box", specular=0.15),
    "door-painted": SurfaceKind(((236, 234, 228), (205, 200, 190), (90, 100, 110), (60, 62, 66)), (0.95, 2.1),
                                anchor="box", specular=0.2),
    "ceiling": SurfaceKind(((238, 236, 230),), (2.0, 2.0), specular=0.0),
    "fabric": SurfaceKind(_FABRICS, (1.0, 1.0), specular=0.0),
    "wood": SurfaceKind(_WOODS, (1.0, 1.0), specular=0.2),
    "laminate": SurfaceKind(_NEUTRALS, (1.0, 1.0), specular=0.25),
    "metal": SurfaceKind(((168, 170, 172), (60, 62, 66), (190, 180, 160)), (1.0, 1.0), specular=0.6),
    "leaves": SurfaceKind(((62, 98, 52), (84, 118, 62), (50, 84, 60)), (0.5, 0.5), specular=0.1),
    "pot": SurfaceKind(((176, 96, 66), (226, 224, 218), (108, 108, 114)), (0.5, 0.5), specular=0.3),
    "toy": SurfaceKind(((182, 62, 52), (62, 92, 162), (222, 182, 62), (82, 142, 82), (182, 142, 96)), (0.5, 0.5),
                       specular=0.3),
    "books": SurfaceKind(_WOODS, None, "fit", fit_px=(128, 224)),
    "cabinet-front": SurfaceKind(_WOODS + _NEUTRALS, None, "fit"),
    "screen": SurfaceKind(((24, 26, 30),), None, "fit", emission=0.25, specular=0.5),
    "rug": SurfaceKind(_FABRICS, None, "fit", specular=0.0, fit_px=(192, 128)),
    "print": SurfaceKind(((30, 30, 30), (236, 232, 222), (150, 110, 70)), None, "fit", fit_px=(160, 128)),
    "window": SurfaceKind(((236, 236, 232),), None, "fit", emission=0.85, specular=0.4, fit_px=(160, 192)),
    "lamp": SurfaceKind(((255, 250, 240),), None, "fit", emission=1.0, specular=0.0, fit_px=(32, 32)),
}


def draw_recipe(rng: np.random.Generator, kinds: tuple[str, ...], **extra) -> dict:
    """A recipe of one of ``kinds``: colours from its palette with a small per-draw variation.

    The generator is advanced by six doubles and two integers whatever the kinds (one integer when
    ``kinds`` has a single entry), so layouts that interleave materials with geometry stay reproducible.
    """
    tone, accent = rng.random(3), rng.random(3)
    kind = kinds[int(rng.integers(len(kinds)))]
    seed = int(rng.integers(2**31))
    palette = KINDS[kind].palette
    base = _vary(palette[int(tone[0] * len(palette))], tone[1], tone[2])
    second = _vary(palette[int(accent[0] * len(palette))], accent[1], accent[2])
    return {"kind": kind, "colors": [base, second], "seed": seed, **extra}


def _vary(rgb: tuple[int, int, int], brightness: float, warmth: float) -> list[int]:
    """±8 % brightness and a ±6-level warm/cool shift."""
    shift = (warmth - 0.5) * 12.0
    c = np.asarray(rgb, dtype=float) * (0.92 + 0.16 * brightness) + np.array([shift, 0.0, -shift])
    return np.clip(np.round(c), 0, 255).astype(int).tolist()


def prints() -> tuple[str, ...]:
    """Names of the photographs available as wall prints (bundled with scikit-image)."""
    return ("astronaut", "chelsea", "coffee", "rocket", "hubble_deep_field", "camera", "moon", "horse", "coins",
            "immunohistochemistry")


def texture_size(recipe: dict) -> tuple[int, int]:
    """(height, width) in texels of a recipe's image."""
    kind = KINDS[recipe["kind"]]
    if kind.tile_m is None:
        return kind.fit_px[1], kind.fit_px[0]
    return int(round(kind.tile_m[1] * PX_PER_M)), int(round(kind.tile_m[0] * PX_PER_M))


def render_texture(recipe: dict) -> np.ndarray:
    """H×W×3 uint8 image of a recipe; row 0 is the bottom of the surface (v = 0)."""
    kind = recipe["kind"]
    if kind not in KINDS:
        raise ValueError(f"unknown surface kind {kind!r}; allowed: {', '.join(KINDS)}")
    h, w = texture_size(recipe)
    rng = np.random.default_rng(recipe["seed"])
    a, b = (np.asarray(c, dtype=float) / 255.0 for c in recipe["colors"])
    img = _PAINTERS[kind](rng, h, w, a, b, recipe)
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------- helpers
def _noise(rng: np.random.Generator, h: int, w: int, wavelength_px: float) -> np.ndarray:
    """Periodic smooth noise with zero mean and unit std (white noise low-passed in Fourier space)."""
    white = rng.standard_normal((h, w))
    fy, fx = np.fft.fftfreq(h)[:, None], np.fft.fftfreq(w)[None, :]
    gain = np.exp(-0.5 * (np.hypot(fy, fx) * wavelength_px) ** 2)
    field = np.real(np.fft.ifft2(np.fft.fft2(white) * gain))
    return (field - field.mean()) / (field.std() + 1e-9)


def _fbm(rng: np.random.Generator, h: int, w: int, wavelengths_px: tuple[float, ...]) -> np.ndarray:
    """Sum of noise octaves (weights halving with each finer octave), unit std."""
    field = sum(0.5**k * _noise(rng, h, w, lam) for k, lam in enumerate(wavelengths_px))
    return field / field.std()


def _shade(colour: np.ndarray, field: np.ndarray, amount: float) -> np.ndarray:
    """``colour`` brightened and darkened by ``amount`` × field (H×W) → H×W×3."""
    return colour[None, None, :] * (1.0 + amount * field)[..., None]


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)[..., None]
    return a * (1.0 - t) + b * t


def _grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Row (v) and column (u) index of every texel, as floats."""
    return np.mgrid[0:h, 0:w].astype(float)


# --------------------------------------------------------------------------------------- painters
def _planks(rng, h, w, a, b, *, rows: int, lengths: int, grain: float) -> np.ndarray:
    """Planks along u: ``rows`` per tile height, ``lengths`` per tile width, staggered, each its own tone."""
    v, u = _grid(h, w)
    row = np.floor(v * rows / h).astype(int)
    stagger = rng.random(rows) * w
    along = (u + stagger[row]) % w
    plank = np.floor(along * lengths / w).astype(int)
    ident = (row * 7919 + plank) % 997
    tone = np.random.default_rng(int(rng.integers(2**31))).random(997)[ident]
    colour = _mix(a[None, None, :] * np.ones((h, w, 1)), b[None, None, :] * np.ones((h, w, 1)), 0.35 * tone)
    wobble = _noise(rng, h, w, w / 6)
    rings = np.sin(2 * np.pi * (v * rows * 3.0 / h + 0.6 * wobble + tone * 5.0))
    fine = _noise(rng, h, w, 1.2)
    img = colour * (1.0 + grain * (0.6 * rings + 0.4 * fine)[..., None])
    seam_v = (v * rows / h) % 1.0
    seam_u = (along * lengths / w) % 1.0
    seam = (seam_v < 0.9 / (h / rows)) | (seam_u < 1.0 / (w / lengths))
    img[seam] *= 0.72
    return img


def _floor_wood(rng, h, w, a, b, recipe):
    return _planks(rng, h, w, a, b, rows=int(rng.integers(12, 17)), lengths=int(rng.integers(2, 4)), grain=0.07)


def _floor_laminate(rng, h, w, a, b, recipe):
    return _planks(rng, h, w, a, b, rows=int(rng.integers(9, 11)), lengths=int(rng.integers(1, 3)), grain=0.04)


def _floor_tile(rng, h, w, a, b, recipe):
    n = int(rng.integers(4, 8))
    v, u = _grid(h, w)
    cell = (np.floor(v * n / h) * n + np.floor(u * n / w)).astype(int)
    tone = rng.normal(0.0, 0.035, n * n)[cell]
    img = _shade(a, tone + 0.02 * _noise(rng, h, w, 1.0) + 0.03 * _noise(rng, h, w, h / n / 2), 1.0)
    grout = ((v * n / h) % 1.0 < 1.0 / (h / n)) | ((u * n / w) % 1.0 < 1.0 / (w / n))
    img[grout] = 0.5 * a + 0.5 * np.array([0.62, 0.6, 0.56])
    return img


def _floor_carpet(rng, h, w, a, b, recipe):
    return _shade(a, 0.06 * _fbm(rng, h, w, (24.0, 6.0)) + 0.07 * _noise(rng, h, w, 0.7), 1.0)


def _wall(rng, h, w, a, b, pattern: np.ndarray | None) -> np.ndarray:
    """Paint with roughness, an optional pattern (H×W in [0, 1], mixed toward ``b``), skirting and
    darkening toward floor and ceiling (the cheap equivalent of ambient occlusion)."""
    img = _shade(a, 0.018 * _fbm(rng, h, w, (40.0, 3.0)), 1.0)
    if pattern is not None:
        img = _mix(img, 0.75 * a + 0.25 * b, pattern)
    v = np.arange(h, dtype=float)[:, None] / PX_PER_M  # height above the floor (m)
    skirting_m = 0.09
    ao = 1.0 - 0.16 * np.exp(-(v - skirting_m).clip(0) / 0.12) - 0.1 * np.exp(-(v[-1] - v) / 0.1)
    img = img * ao[..., None]
    board = np.array([0.94, 0.93, 0.9]) if rng.random() < 0.6 else 0.55 * b  # white or dark skirting
    rows = v[:, 0] < skirting_m
    img[rows] = board * np.where(v[rows] > skirting_m - 0.012, 0.85, 1.0)[..., None]
    return img


def _wall_paint(rng, h, w, a, b, recipe):
    return _wall(rng, h, w, a, b, None)


def _wall_stripes(rng, h, w, a, b, recipe):
    period = int(rng.choice([8, 10, 16, 20]))
    u = np.arange(w)[None, :] * np.ones((h, 1))
    return _wall(rng, h, w, a, b, 0.35 * ((u % period) < period / 2))


def _wall_pattern(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    step = 16
    du, dv = (u % step) - step / 2, (v % (2 * step)) - step
    motif = np.clip(1.0 - (np.abs(du) / 4.0 + np.abs(dv) / 7.0), 0.0, 1.0)
    return _wall(rng, h, w, a, b, 0.5 * motif)


def _wall_panelled(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    dado = v < 0.95 * PX_PER_M
    panel = dado & ((u % 64 > 4) & (u % 64 < 60) & (v > 0.2 * PX_PER_M) & (v < 0.85 * PX_PER_M))
    pattern = np.where(dado, 0.55, 0.0) - 0.12 * panel + 0.4 * (np.abs(v - 0.95 * PX_PER_M) < 2)
    return _wall(rng, h, w, a, b, np.clip(pattern, 0.0, 1.0))


def _door(rng, h, w, a, b, grain: float) -> np.ndarray:
    v, u = _grid(h, w)
    img = _shade(a, grain * np.sin(2 * np.pi * (u / 7.0 + 0.8 * _noise(rng, h, w, 20.0))) + 0.02 * _noise(rng, h, w, 1.0), 1.0)
    stile = 0.12 * PX_PER_M
    inset = np.zeros((h, w), dtype=bool)
    for lo, hi in ((0.15, 0.95), (1.15, 1.95)):
        inset |= (u > stile) & (u < w - stile) & (v > lo * PX_PER_M) & (v < hi * PX_PER_M)
    edge = inset & ~(np.roll(inset, 2, 0) & np.roll(inset, -2, 0) & np.roll(inset, 2, 1) & np.roll(inset, -2, 1))
    img[edge] *= 0.75
    handle = (np.abs(u - (w - 0.08 * PX_PER_M)) < 3) & (np.abs(v - 1.0 * PX_PER_M) < 2)
    img[handle] = np.array([0.75, 0.72, 0.65])
    return img


def _door_wood(rng, h, w, a, b, recipe):
    return _door(rng, h, w, a, b, 0.06)


def _door_painted(rng, h, w, a, b, recipe):
    return _door(rng, h, w, a, b, 0.0)


def _ceiling(rng, h, w, a, b, recipe):
    return _shade(a, 0.02 * _fbm(rng, h, w, (30.0, 2.0)), 1.0)


def _fabric(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    weave = 0.5 * (np.sin(np.pi * u) * np.sin(np.pi * v))
    return _shade(a, 0.05 * _fbm(rng, h, w, (20.0, 4.0)) + 0.05 * weave + 0.04 * _noise(rng, h, w, 0.7), 1.0)


def _wood(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    rings = np.sin(2 * np.pi * (v / 9.0 + 1.2 * _noise(rng, h, w, 24.0)))
    return _shade(a, 0.06 * rings + 0.03 * _noise(rng, h, w, 1.0), 1.0)


def _laminate(rng, h, w, a, b, recipe):
    return _shade(a, 0.015 * _fbm(rng, h, w, (30.0, 1.5)), 1.0)


def _metal(rng, h, w, a, b, recipe):
    streaks = _noise(np.random.default_rng(int(rng.integers(2**31))), 1, w, 0.8) * np.ones((h, 1))
    return _shade(a, 0.04 * streaks + 0.02 * _noise(rng, h, w, 1.0), 1.0)


def _leaves(rng, h, w, a, b, recipe):
    blobs = _fbm(rng, h, w, (6.0, 2.0))
    return _mix(_shade(a, 0.25 * blobs, 1.0), 0.6 * a, (blobs < -0.8).astype(float))


def _pot(rng, h, w, a, b, recipe):
    return _shade(a, 0.04 * _fbm(rng, h, w, (10.0, 1.0)), 1.0)


def _toy(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    band = (np.abs(v - h / 2) < h / 12).astype(float)
    return _mix(_shade(a, 0.03 * _noise(rng, h, w, 2.0), 1.0), b, 0.6 * band)


def _books(rng, h, w, a, b, recipe):
    """A bookcase front: wood frame and shelves, rows of spines of varied height, colour and width."""
    img = _shade(0.6 * a, 0.04 * _noise(rng, h, w, 3.0), 1.0)
    shelves = 5
    pitch = h / shelves
    spines = np.array(_FABRICS + _PAINTS[:4] + ((120, 40, 40), (40, 60, 40), (30, 30, 60)), dtype=float) / 255.0
    for s in range(shelves):
        base, top = int(s * pitch + 4), int((s + 1) * pitch - 2)
        x = 6
        while x < w - 6:
            width = int(rng.integers(2, 7))
            if rng.random() < 0.08:
                x += int(rng.integers(4, 14))
                continue
            height = int((top - base) * rng.uniform(0.6, 0.95))
            colour = spines[int(rng.integers(len(spines)))] * rng.uniform(0.75, 1.1)
            img[base:base + height, x:min(x + width, w - 6)] = colour
            x += width + int(rng.random() < 0.3)
        img[int(s * pitch):int(s * pitch) + 4, :] = a
    img[:, :6] = a
    img[:, -6:] = a
    img[-4:, :] = a
    return img


def _cabinet_front(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    img = _shade(a, 0.02 * _noise(rng, h, w, 1.5), 1.0)
    split = (np.abs(u - w / 2) < 1) | (u < 2) | (u > w - 3) | (v < 2) | (v > h - 3)
    img[split] *= 0.7
    for cx in (w / 2 - 8, w / 2 + 8):
        img[(np.abs(u - cx) < 1.2) & (np.abs(v - 0.7 * h) < 10)] = np.array([0.7, 0.7, 0.68])
    return img


def _screen(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    img = np.ones((h, w, 3)) * a
    inner = (u > 6) & (u < w - 6) & (v > 8) & (v < h - 6)
    desktop = _mix(np.array([0.25, 0.35, 0.5]) * np.ones((h, w, 1)), np.array([0.55, 0.6, 0.65]) * np.ones((h, w, 1)),
                   v / h)
    img[inner] = desktop[inner]
    window = inner & (u > w * 0.2) & (u < w * 0.75) & (v > h * 0.3) & (v < h * 0.8)
    img[window] = np.array([0.92, 0.92, 0.9])
    return img


def _rug(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    d = np.minimum(np.minimum(u, w - 1 - u), np.minimum(v, h - 1 - v))
    img = _shade(a, 0.06 * _fbm(rng, h, w, (8.0, 1.0)), 1.0)
    border = (d > 6) & (d < 16)
    img[border] = b * 0.9
    if rng.random() < 0.5:  # a central medallion, else stripes across
        field = np.hypot((u - w / 2) / (w / 2), (v - h / 2) / (h / 2)) < 0.45
    else:
        field = (d >= 16) & ((v // 10) % 3 == 0)
    img[field] = 0.5 * a + 0.5 * b
    return img


@lru_cache(maxsize=16)
def _photo(name: str) -> np.ndarray:
    """A scikit-image sample photograph as float RGB (grey ones replicated)."""
    import skimage.data

    img = np.asarray(getattr(skimage.data, name)(), dtype=float)
    img = img / (255.0 if img.max() > 1.0 else 1.0)
    return np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img[..., :3]


def _resize(img: np.ndarray, h: int, w: int) -> np.ndarray:
    """Nearest-neighbour crop-and-resize to h×w keeping the aspect ratio (centre crop)."""
    ih, iw = img.shape[:2]
    scale = max(h / ih, w / iw)
    ch, cw = h / scale, w / scale
    rows = ((ih - ch) / 2 + (np.arange(h) + 0.5) / scale).astype(int).clip(0, ih - 1)
    cols = ((iw - cw) / 2 + (np.arange(w) + 0.5) / scale).astype(int).clip(0, iw - 1)
    return img[rows][:, cols]


def _print(rng, h, w, a, b, recipe):
    """A framed photograph with a light mat; the frame colour is ``a``."""
    img = np.ones((h, w, 3)) * a
    mat = 8
    img[mat // 2:h - mat // 2, mat // 2:w - mat // 2] = np.array([0.93, 0.92, 0.89])
    photo = _resize(_photo(recipe.get("image", "astronaut")), h - 2 * mat - 8, w - 2 * mat - 8)
    img[mat + 4:h - mat - 4, mat + 4:w - mat - 4] = photo[::-1]
    return img


def _window(rng, h, w, a, b, recipe):
    """Frame and mullions around a bright view: sky above, greenery below (from scikit-image's grass)."""
    v, u = _grid(h, w)
    sky = _mix(np.array([0.78, 0.86, 0.95]) * np.ones((h, w, 1)), np.array([0.96, 0.97, 0.98]) * np.ones((h, w, 1)),
               1.0 - v / h)
    grass = _resize(_photo("grass"), h, w)[::-1]
    greenery = grass * np.array([0.55, 0.75, 0.45]) + 0.25
    horizon = h * rng.uniform(0.3, 0.5) + 6 * _noise(rng, 1, w, 6.0)
    img = np.where((v < horizon)[..., None], greenery, sky)
    frame = (u < 6) | (u > w - 7) | (v < 6) | (v > h - 7) | (np.abs(u - w / 2) < 3) | (np.abs(v - 0.62 * h) < 3)
    img[frame] = a
    return img


def _lamp(rng, h, w, a, b, recipe):
    v, u = _grid(h, w)
    img = np.ones((h, w, 3)) * a
    img[(u < 2) | (u > w - 3) | (v < 2) | (v > h - 3)] = np.array([0.8, 0.8, 0.8])
    return img


_PAINTERS = {
    "floor-wood": _floor_wood, "floor-laminate": _floor_laminate, "floor-tile": _floor_tile,
    "floor-carpet": _floor_carpet, "wall-paint": _wall_paint, "wall-stripes": _wall_stripes,
    "wall-pattern": _wall_pattern, "wall-panelled": _wall_panelled, "door-wood": _door_wood,
    "door-painted": _door_painted, "ceiling": _ceiling, "fabric": _fabric, "wood": _wood, "laminate": _laminate,
    "metal": _metal, "leaves": _leaves, "pot": _pot, "toy": _toy, "books": _books, "cabinet-front": _cabinet_front,
    "screen": _screen, "rug": _rug, "print": _print, "window": _window, "lamp": _lamp,
}
