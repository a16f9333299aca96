"""Frames as bytes: lossless PNG for the store, JPEG for the live view (Pillow, which matplotlib
already requires). Decoding checks the size before pixels are allocated, so a small upload
cannot claim a huge image."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image, ImageDraw


class ImageError(ValueError):
    """A client's image that cannot be used: not a PNG, truncated, too large."""


def encode_png(image: np.ndarray) -> bytes:
    """(H, W) uint8 -> 8-bit greyscale PNG; level 1 trades ~10 % size for ~4x speed."""
    check_gray(image)
    buffer = io.BytesIO()
    Image.fromarray(image, mode="L").save(buffer, format="PNG", compress_level=1)
    return buffer.getvalue()


def decode_png(data: bytes, max_side_px: int) -> np.ndarray:
    """A PNG (any colour type) -> (H, W) uint8 greyscale; ImageError on anything else."""
    try:
        with Image.open(io.BytesIO(data), formats=["PNG"]) as picture:
            width, height = picture.size
            if width > max_side_px or height > max_side_px:
                raise ImageError(
                    f"image is {width}x{height} px; the limit is {max_side_px} px a side"
                )
            if width < 16 or height < 16:
                raise ImageError(f"image is {width}x{height} px; at least 16 px a side needed")
            picture.load()
            return np.asarray(picture.convert("L"), dtype=np.uint8).copy()
    except ImageError:
        raise
    except (OSError, ValueError, Image.DecompressionBombError) as error:
        raise ImageError(f"not a readable PNG image: {error}") from None


def check_gray(image: np.ndarray) -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8:
        shape = getattr(image, "shape", None)
        dtype = getattr(image, "dtype", type(image).__name__)
        raise ValueError(f"expected a (H, W) uint8 image, got shape {shape} dtype {dtype}")


def encode_live_jpeg(
    image: np.ndarray, width_px: int, overlays: list[tuple[np.ndarray, str]], quality: int = 80
) -> bytes:
    """The live view: ``image`` scaled to ``width_px``, with polylines (M, 2) in the original
    image's pixels drawn in the named colours (NaN rows break a line)."""
    check_gray(image)
    height, width = image.shape
    scale = width_px / width
    picture = Image.fromarray(image, mode="L")
    if scale != 1.0:
        picture = picture.resize((width_px, max(1, round(height * scale))), Image.BILINEAR)
    picture = picture.convert("RGB")
    draw = ImageDraw.Draw(picture)
    for points, colour in overlays:
        for piece in polyline_pieces(np.asarray(points, dtype=float) * scale):
            if len(piece) > 1:
                draw.line([tuple(p) for p in piece], fill=colour, width=2)
    buffer = io.BytesIO()
    picture.save(buffer, format="JPEG", quality=quality)
    return buffer.getvalue()


def polyline_pieces(points: np.ndarray) -> list[np.ndarray]:
    """Split an (M, 2) polyline at its NaN rows."""
    pieces, start = [], 0
    bad = ~np.isfinite(points).all(axis=1) if len(points) else np.zeros(0, bool)
    for i in np.flatnonzero(bad):
        pieces.append(points[start:i])
        start = i + 1
    pieces.append(points[start:])
    return [p for p in pieces if len(p)]
