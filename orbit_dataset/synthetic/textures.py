"""Procedural, tileable, mip-mapped textures of the synthetic world.

Each texture is a square tile (S x S texels, ``texel_m`` metres per texel) that
wraps seamlessly, generated deterministically from the world seed with multi-
octave value noise (seeded random grids upsampled with wrap-around) and shapes
drawn with OpenCV's anti-aliased primitives (stone blocks, windows, posters,
paving slabs, cracks, stains). Shapes give real corners for feature trackers;
per-region colours, jitter and random shapes keep the tile free of short
repeats.

Sampling (:meth:`MipTexture.sample`) is trilinear mip-mapping: every level is
the 2x2 box average of the one above (exactly tileable), all levels sit in one
atlas with 2 texels of wrapped padding, each sample picks its level of detail
from its footprint on the surface in metres and blends the two nearest levels.
Texel ``i`` covers ``[i, i + 1) * texel`` (its centre at ``(i + 0.5) * texel``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from orbit_dataset.render.exact import blend_u8, blend_weights, fixed_maps
from orbit_dataset.synthetic._rand import Stream

#: Wrapped padding around every mip level in the atlas, texels.
PAD = 2
#: Width of the point batches handed to ``cv2.remap`` (its images must stay under 32767 px).
_REMAP_COLS = 1024


class MipTexture:
    """A tileable texture with its mip chain packed in one atlas.

    Args:
        tile: (S, S) or (S, S, C) uint8 tile, S a power of two >= 8.
        texel_m: size of one level-0 texel in metres.
    """

    def __init__(self, tile: np.ndarray, texel_m: float):
        tile = np.ascontiguousarray(tile)
        size = tile.shape[0]
        if tile.shape[1] != size or size < 8 or size & (size - 1):
            raise ValueError(f"texture tile must be square with a power-of-two side >= 8; got {tile.shape}")
        self.size = size
        self.texel_m = float(texel_m)
        self.channels = 1 if tile.ndim == 2 else tile.shape[2]
        levels = [tile]
        while levels[-1].shape[0] > 4:
            levels.append(cv2.resize(levels[-1], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
        self.n_levels = len(levels)
        # Layout: level 0 at the left, the others stacked in a column to its right.
        col_x = size + 2 * PAD
        width = col_x + size // 2 + 2 * PAD
        height = max(size + 2 * PAD, sum(lev.shape[0] + 2 * PAD for lev in levels[1:]))
        shape = (height, width) if self.channels == 1 else (height, width, self.channels)
        atlas = np.zeros(shape, np.uint8)
        ox, oy = np.zeros(self.n_levels), np.zeros(self.n_levels)
        y = 0
        for i, lev in enumerate(levels):
            x0, y0 = (0, 0) if i == 0 else (col_x, y)
            pad_width = ((PAD, PAD), (PAD, PAD)) + (((0, 0),) if self.channels > 1 else ())
            padded = np.pad(lev, pad_width, mode="wrap")
            atlas[y0 : y0 + padded.shape[0], x0 : x0 + padded.shape[1]] = padded
            ox[i], oy[i] = x0 + PAD, y0 + PAD
            if i > 0:
                y += padded.shape[0]
        self.atlas = atlas
        self._col_x = float(col_x)
        # Per-level offsets as a table (checked against the closed form used in sample()).
        self._ox = ox
        self._oy = oy

    def level_offsets(self, level: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(scale, x offset, y offset) float32 of integer mip levels (n,) in [0, n_levels - 1].

        An atlas coordinate is ``w * scale + offset`` for a level-0 texel coordinate ``w``
        (centre shift included). Closed form of the atlas layout, cheaper than a table lookup.
        """
        lev = level.astype(np.int32, copy=False)
        scale = ((np.int32(127) - lev) << np.int32(23)).view(np.float32)  # exactly 2 ** -level
        up = (lev > 0).astype(np.float32)
        ox = up * np.float32(self._col_x)
        ox += np.float32(PAD - 0.5)
        stack = lev.astype(np.float32)
        stack *= np.float32(2 * PAD)
        stack += np.float32(self.size - 2 * PAD)
        stack -= np.float32(2 * self.size) * scale
        stack *= up
        stack += np.float32(PAD - 0.5)
        return scale, ox, stack

    def lod(self, footprint_m: np.ndarray) -> np.ndarray:
        """(n,) float32 level of detail ~log2(footprint / texel), clipped to the chain.

        Uses the float32 bit pattern (exponent + linear mantissa): monotonic, continuous,
        within 0.09 of the exact log2, which is all level selection needs.
        """
        x = np.maximum(footprint_m * np.float32(1.0 / self.texel_m), np.float32(1e-30))
        lod = x.view(np.int32).astype(np.float32)
        lod *= np.float32(2.0**-23)
        lod -= np.float32(127.0)
        return np.clip(lod, 0.0, self.n_levels - 1.001, out=lod)

    def sample(self, s_m: np.ndarray, t_m: np.ndarray, footprint_m: np.ndarray, trilinear: bool = True) -> np.ndarray:
        """Trilinear lookup at surface coordinates in metres.

        Args:
            s_m, t_m: (n,) float32 coordinates along the texture's width and height, metres.
            footprint_m: (n,) float32 size of the pixel's footprint on the surface, metres.
            trilinear: blend the two nearest mip levels (True) or read the nearest level only
                (half the cost; fine for smooth, low-frequency tiles such as clouds).

        Returns:
            (C, n) float32 values in [0, 1], one plane per channel (C = 1 for grey tiles).
        """
        n = s_m.shape[0]
        out = np.empty((self.channels, n), np.float32)
        if n == 0:
            return out
        inv = np.float32(1.0 / self.texel_m)
        size = np.float32(self.size)
        inv_size = np.float32(1.0 / self.size)
        w = s_m * inv
        w -= np.floor(w * inv_size) * size
        h = t_m * inv
        h -= np.floor(h * inv_size) * size
        lod = self.lod(footprint_m)
        l0 = lod.astype(np.int32)
        rows = -(-n // _REMAP_COLS)
        total = rows * _REMAP_COLS
        frac = np.zeros(total, np.float32)
        np.subtract(lod, l0, out=frac[:n])
        samples = []
        if not trilinear:
            l0 = (lod + np.float32(0.5)).astype(np.int32)
        for lev in (l0, l0 + 1) if trilinear else (l0,):
            scale, ox, oy = self.level_offsets(lev)
            xs = np.zeros(total, np.float32)
            ys = np.zeros(total, np.float32)
            np.multiply(w, scale, out=xs[:n])
            xs[:n] += ox
            np.multiply(h, scale, out=ys[:n])
            ys[:n] += oy
            # Fixed-point maps (1/32 texel) and OpenCV's integer bilinear path: the same bytes at
            # every SIMD level (its float-map path weights in floating point).
            m1, m2 = fixed_maps(xs.reshape(rows, _REMAP_COLS), ys.reshape(rows, _REMAP_COLS))
            samples.append(cv2.remap(self.atlas, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))
        if trilinear:
            mixed = blend_u8(samples[0], samples[1], blend_weights(frac.reshape(rows, _REMAP_COLS)))
        else:
            mixed = samples[0]
        planes = [mixed] if self.channels == 1 else cv2.split(mixed)
        for c, plane in enumerate(planes):
            np.multiply(plane.reshape(-1)[:n], np.float32(1.0 / 255.0), out=out[c])
        return out


# --------------------------------------------------------------------- generators
def value_noise(stream: Stream, size: int, cell: int, channels: int = 1) -> np.ndarray:
    """Tileable value noise in [0, 1): a random grid every ``cell`` texels, bicubic-upsampled with wrap.

    Returns (size, size) or (size, size, channels) float32; ``size`` must be a multiple of ``cell``
    (a ``cell`` larger than the tile gives a constant).
    """
    n = max(1, size // cell)
    cell = size // n
    if cell > 32 and n > 1:
        # Coarse octaves: bicubic at 32 texels per cell, then a wrapped linear upsampling (cheap).
        f = cell // 32
        small = value_noise(stream, size // f, 32, channels)
        pad = ((1, 1), (1, 1)) + (((0, 0),) if channels > 1 else ())
        up = cv2.resize(np.pad(small, pad, mode="wrap"), ((size // f + 2) * f,) * 2, interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(up[f : f + size, f : f + size])
    grid = stream.uniform(0.0, 1.0, (n, n, channels)).astype(np.float32)
    if n == 1:
        return np.broadcast_to(grid[0, 0], (size, size, channels)).squeeze().astype(np.float32).copy()
    padded = np.pad(grid, ((2, 2), (2, 2), (0, 0)), mode="wrap")
    up = cv2.resize(padded, ((n + 4) * cell, (n + 4) * cell), interpolation=cv2.INTER_CUBIC)
    if up.ndim == 2:
        up = up[:, :, None]
    out = up[2 * cell : 2 * cell + size, 2 * cell : 2 * cell + size]
    return np.ascontiguousarray(out[:, :, 0] if channels == 1 else out)


def fbm(stream: Stream, size: int, cells, weights, channels: int = 1) -> np.ndarray:
    """Weighted sum of :func:`value_noise` octaves, normalised to mean 0.5, range about [0, 1]."""
    total = np.zeros((size, size) if channels == 1 else (size, size, channels), np.float32)
    for cell, wgt in zip(cells, weights):
        total += np.float32(wgt) * (value_noise(stream, size, cell, channels) - np.float32(0.5))
    return total / np.float32(sum(weights)) + np.float32(0.5)


def _draw_wrapped(img: np.ndarray, draw, x: float, y: float, extent: float) -> None:
    """Call ``draw(img, x, y)`` at (x, y) and at the +-S copies that overlap the tile."""
    size = img.shape[0]
    xs = [x] + ([x + size] if x - extent < 0 else []) + ([x - size] if x + extent >= size else [])
    ys = [y] + ([y + size] if y - extent < 0 else []) + ([y - size] if y + extent >= size else [])
    for xx in xs:
        for yy in ys:
            draw(img, xx, yy)


def _blocks(rs: Stream, w: int, h: int, bw: int, bh: int, base, tint_range, mortar: float) -> np.ndarray:
    """(h, w, 3) float32 wall of staggered blocks (bw x bh texels) with per-block tint and mortar joints."""
    rows = np.arange(h) // bh
    nrows, ncols = int(rows[-1]) + 1, w // bw + 3
    tints = rs.uniform(tint_range[0], tint_range[1], (nrows, ncols)).astype(np.float32)
    shift = (rows % 2) * (bw // 2)
    xs = np.arange(w)[None, :] + shift[:, None]
    cols = xs // bw
    img = tints[rows[:, None], cols]
    joint = ((np.arange(h) % bh) == 0)[:, None] | ((xs % bw) == 0)
    img = np.where(joint, np.float32(mortar), img)
    return img[:, :, None] * np.asarray(base, np.float32)[None, None, :]


def _to_u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


# Plaster, stone and brick tones (RGB, 0-1).
_WALL_PALETTE = np.array(
    [[0.82, 0.74, 0.60], [0.70, 0.70, 0.68], [0.72, 0.45, 0.35], [0.62, 0.70, 0.78], [0.85, 0.70, 0.45],
     [0.55, 0.55, 0.52], [0.78, 0.62, 0.55], [0.60, 0.66, 0.55], [0.88, 0.84, 0.76], [0.50, 0.38, 0.32]],
    np.float32,
)


def facade_tile(seed: int, size: int = 2048, texel_m: float = 0.05) -> np.ndarray:
    """(size, size, 3) uint8 building-façade tile: vertical strips of plaster/stone/brick walls,
    window grids, shop signs and posters, stains, all with grain.
    """
    rs = Stream(seed, "tex/facade")
    img = np.empty((size, size, 3), np.float32)
    m = 1.0 / texel_m  # texels per metre
    x0 = 0
    widths = []
    while x0 < size:
        w = int(rs.uniform(7.0, 18.0) * m)
        w = min(w, size - x0) if size - x0 - w > 3 * m else size - x0
        widths.append((x0, w))
        x0 += w
    low = fbm(rs, size, [256, 64], [1.0, 0.5], 1)[:, :, None]
    hue = fbm(rs, size, [512], [1.0], 3)
    for x0, w in widths:
        strip = np.empty((size, w, 3), np.float32)
        base = _WALL_PALETTE[rs.integers(0, len(_WALL_PALETTE))] * np.float32(rs.uniform(0.85, 1.1))
        strip[:] = base
        style = rs.integers(0, 3)
        if style == 0:  # stone blocks with staggered joints and per-block tint
            strip[:] = _blocks(rs, w, size, int(rs.uniform(0.7, 1.3) * m), int(rs.uniform(0.35, 0.6) * m),
                               base, (0.82, 1.12), 0.75)
        elif style == 1:  # bricks: small blocks, darker mortar lines
            strip[:] = _blocks(rs, w, size, max(6, int(0.4 * m)), max(3, int(0.15 * m)), base, (0.85, 1.2), 0.7)
        # Windows on floors: dark glass, light frame, sill, random curtains; some missing.
        floor_h = rs.uniform(2.9, 3.6) * m
        win_w, win_h = rs.uniform(0.9, 1.6) * m, rs.uniform(1.2, 1.8) * m
        pitch = win_w + rs.uniform(1.0, 2.2) * m
        frame = tuple(float(c) for c in np.clip(base * 1.25 + 0.1, 0, 1))
        n_cols = max(1, int((w - 0.6 * m) // pitch))
        margin = (w - n_cols * pitch) / 2
        for fy in np.arange(rs.uniform(0.8, 1.6) * m, size - win_h, floor_h):
            for c in range(n_cols):
                if rs.uniform() < 0.12:
                    continue
                xw = int(margin + c * pitch + (pitch - win_w) / 2)
                yw = int(fy)
                glass = np.array([0.12, 0.16, 0.22], np.float32) * np.float32(rs.uniform(0.6, 1.6))
                cv2.rectangle(strip, (xw - 2, yw - 2), (int(xw + win_w) + 2, int(yw + win_h) + 2), frame, -1)
                cv2.rectangle(strip, (xw, yw), (int(xw + win_w), int(yw + win_h)), glass.tolist(), -1)
                if rs.uniform() < 0.5:  # curtain
                    cc = rs.uniform(0.3, 0.9, 3)
                    cw = int(win_w * rs.uniform(0.2, 0.5))
                    cv2.rectangle(strip, (xw, yw), (xw + cw, int(yw + win_h)), cc.tolist(), -1)
                cv2.line(strip, (xw, int(yw + win_h / 2)), (int(xw + win_w), int(yw + win_h / 2)), frame, 1)
                cv2.rectangle(strip, (xw - 4, int(yw + win_h) + 2), (int(xw + win_w) + 4, int(yw + win_h) + 5),
                              (np.asarray(frame) * 0.8).tolist(), -1)
        # Posters and shop signs: colourful rectangles with inner shapes.
        for _ in range(int(rs.uniform(6, 14) * w / (10 * m))):
            pw, ph = int(rs.uniform(0.4, 2.2) * m), int(rs.uniform(0.3, 1.4) * m)
            px, py = int(rs.uniform(0, max(1, w - pw))), int(rs.uniform(0, size - ph))
            col = rs.uniform(0.05, 0.95, 3)
            cv2.rectangle(strip, (px, py), (px + pw, py + ph), col.tolist(), -1)
            for _ in range(int(rs.integers(2, 7))):
                c2 = rs.uniform(0.0, 1.0, 3).tolist()
                cx, cy = px + int(rs.uniform(0, pw)), py + int(rs.uniform(0, ph))
                if rs.uniform() < 0.5:
                    cv2.circle(strip, (cx, cy), int(rs.uniform(2, max(3, ph / 3))), c2, -1, cv2.LINE_AA)
                else:
                    cv2.rectangle(strip, (cx, cy), (cx + int(rs.uniform(3, pw / 2 + 4)), cy + int(rs.uniform(2, 6))),
                                  c2, -1)
        img[:, x0 : x0 + w] = strip
    img *= (np.float32(0.75) + np.float32(0.5) * low) * (np.float32(0.92) + np.float32(0.16) * hue)
    # Stains and grime: soft dark ellipses on a multiplicative layer.
    grime = np.ones((size, size), np.float32)
    for _ in range(int(size * size / (m * m) / 25)):
        x, y = rs.uniform(0, size), rs.uniform(0, size)
        axes = (max(1, int(rs.uniform(0.1, 0.8) * m)), max(1, int(rs.uniform(0.1, 0.8) * m)))
        shade, ang = float(rs.uniform(0.6, 0.9)), rs.uniform(0, 180)

        def stain(im, xx, yy, axes=axes, shade=shade, ang=ang):
            cv2.ellipse(im, (int(xx), int(yy)), axes, ang, 0, 360, shade, -1, cv2.LINE_AA)

        _draw_wrapped(grime, stain, x, y, max(axes) + 2)
    img *= grime[:, :, None]
    img += np.float32(0.035) * rs.uniform(-1.0, 1.0, (size, size, 1)).astype(np.float32)
    return _to_u8(img)


def ground_tile(seed: int, size: int = 2048, texel_m: float = 0.05) -> np.ndarray:
    """(size, size, 3) uint8 pavement tile: staggered paving slabs with per-slab tint over
    asphalt-like noise, cracks, stains, litter and painted marks.
    """
    rs = Stream(seed, "tex/ground")
    m = 1.0 / texel_m
    slab = 16  # texels (0.8 m at 5 cm); divides every power-of-two tile >= 16
    n = size // slab
    base = np.array([0.50, 0.49, 0.47], np.float32)
    tint = rs.uniform(0.78, 1.18, (n, n, 1)).astype(np.float32)
    hue = rs.uniform(-0.04, 0.04, (n, n, 3)).astype(np.float32)
    slabs = np.repeat(np.repeat(base * tint + hue, slab, 0), slab, 1)
    joints = np.ones((size, size), np.float32)
    joints[::slab, :] = 0.55
    column_joint = np.ones(size, np.float32)
    column_joint[::slab] = 0.55
    for r in range(n):  # running bond: shift every row of slabs by a random amount (wraps)
        shift = int(rs.integers(0, slab))
        rows = slice(r * slab, (r + 1) * slab)
        slabs[rows] = np.roll(slabs[rows], shift, axis=1)
        joints[rows] *= np.roll(column_joint, shift)[None, :]
    img = slabs * joints[:, :, None]
    img *= (np.float32(0.75) + np.float32(0.5) * fbm(rs, size, [512, 128, 32, 8], [1.0, 0.6, 0.4, 0.3]))[:, :, None]
    # Cracks: random polylines.
    for _ in range(int(size * size / (m * m) / 12)):
        pts = [(rs.uniform(0, size), rs.uniform(0, size))]
        for _ in range(int(rs.integers(3, 8))):
            ang = rs.uniform(0, 2 * math.pi)
            ln = rs.uniform(0.1, 0.5) * m
            pts.append((pts[-1][0] + ln * math.cos(ang), pts[-1][1] + ln * math.sin(ang)))
        arr = np.array(pts, np.float32)
        shade = float(rs.uniform(0.15, 0.3))

        def crack(im, xx, yy, arr=arr, shade=shade):
            p = (arr + np.float32([xx - arr[0, 0], yy - arr[0, 1]])).astype(np.int32)
            cv2.polylines(im, [p], False, (shade, shade, shade), 1, cv2.LINE_AA)

        _draw_wrapped(img, crack, arr[0, 0], arr[0, 1], 4 * m)
    # Stains (dark) and litter / leaves (small bright colours), painted marks.
    for _ in range(int(size * size / (m * m) / 3)):
        kind = rs.uniform()
        x, y = rs.uniform(0, size), rs.uniform(0, size)
        if kind < 0.45:
            r = rs.uniform(0.08, 0.6) * m
            col = (img[int(y) % size, int(x) % size] * np.float32(rs.uniform(0.45, 0.75))).tolist()
            axes = (max(1, int(r)), max(1, int(r * rs.uniform(0.4, 1.0))))
            ang = rs.uniform(0, 180)

            def blob(im, xx, yy, col=col, axes=axes, ang=ang):
                cv2.ellipse(im, (int(xx), int(yy)), axes, ang, 0, 360, col, -1, cv2.LINE_AA)

            _draw_wrapped(img, blob, x, y, r + 2)
        elif kind < 0.9:
            r = rs.uniform(0.03, 0.12) * m
            col = rs.uniform(0.1, 1.0, 3).tolist()
            ang = rs.uniform(0, 180)

            def leaf(im, xx, yy, col=col, r=r, ang=ang):
                cv2.ellipse(im, (int(xx), int(yy)), (max(1, int(r)), max(1, int(r / 2))), ang, 0, 360, col, -1,
                            cv2.LINE_AA)

            _draw_wrapped(img, leaf, x, y, r + 2)
        else:
            w, h = rs.uniform(0.3, 2.5) * m, rs.uniform(0.1, 0.5) * m
            col = ([0.92, 0.92, 0.88] if rs.uniform() < 0.6 else [0.9, 0.75, 0.2])

            def paint(im, xx, yy, w=w, h=h, col=col):
                cv2.rectangle(im, (int(xx), int(yy)), (int(xx + w), int(yy + h)), col, -1)

            _draw_wrapped(img, paint, x, y, max(w, h) + 2)
    img += np.float32(0.04) * rs.uniform(-1.0, 1.0, (size, size, 1)).astype(np.float32)
    return _to_u8(img)


def snow_tile(seed: int, size: int = 1024) -> np.ndarray:
    """(size, size, 3) uint8 snow: near-white with faint, very low-contrast undulation (texture-poor)."""
    rs = Stream(seed, "tex/snow")
    n = fbm(rs, size, [256, 64], [1.0, 0.4])
    img = np.float32([0.90, 0.92, 0.96])[None, None, :] * (np.float32(0.985) + np.float32(0.03) * n)[:, :, None]
    return _to_u8(img)


def noise_tile(seed: int, name: str, size: int, cells, weights) -> np.ndarray:
    """(size, size) uint8 grey fBm tile (water ripples, clouds)."""
    n = fbm(Stream(seed, f"tex/{name}"), size, cells, weights)
    lo, hi = float(n.min()), float(n.max())
    return _to_u8((n - lo) / max(hi - lo, 1e-6))
