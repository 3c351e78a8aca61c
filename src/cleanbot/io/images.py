"""Raster images in and out: any common picture reduced to brightness and opacity.

Reading accepts the Pillow modes a map or floor plan comes in (``1``, ``L``, ``LA``,
``P``, ``RGB``, ``RGBA``, 16-bit grey ``I;16``/``I`` and the rarer colour modes) and keeps
the exact channel sums, so that :mod:`cleanbot.io.ros_map` can reproduce the map_server's
arithmetic bit for bit. Arrays are in picture order: row 0 is the TOP of the image (no
flipping happens here). Writing supports binary PGM (``P5``) and PNG, always atomically.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cleanbot.core.errors import MapError

__all__ = [
    "ImageChannels",
    "read_image",
    "read_grey_image",
    "read_grey_alpha",
    "encode_image",
    "write_bytes_atomic",
    "write_image_atomic",
]

_IMAGE_FORMATS = ("pgm", "png")


def _one_line(text: object) -> str:
    """Collapse an exception text to one line."""
    return " ".join(str(text).split()) or type(text).__name__


@dataclass(frozen=True, kw_only=True, eq=False)
class ImageChannels:
    """An image reduced to the sum of its colour channels and its opacity.

    Attributes
    ----------
    colour_sum : ndarray of int64, shape (h, w)
        ``R + G + B`` per pixel (a grey pixel ``v`` counts as ``3 v``), picture order.
    alpha : ndarray of int64, shape (h, w), or None
        Opacity per pixel (``max_value`` = opaque); ``None`` when the image has no alpha.
    max_value : int
        Full scale of one channel: 255 for 8-bit images, 65535 for 16-bit grey.
    """

    colour_sum: np.ndarray
    alpha: np.ndarray | None
    max_value: int

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.colour_sum.shape[0]), int(self.colour_sum.shape[1])

    @property
    def has_alpha(self) -> bool:
        return self.alpha is not None

    def brightness(self, *, with_alpha: bool = False) -> np.ndarray:
        """Brightness in ``[0, 1]`` (float64): the mean of R, G, B over full scale.

        With ``with_alpha`` the opacity is averaged in as a fourth channel (what the
        map_server does in trinary mode for images with an alpha channel).
        """
        if with_alpha and self.alpha is not None:
            return (self.colour_sum + self.alpha) / (4.0 * self.max_value)
        return self.colour_sum / (3.0 * self.max_value)

    def grey8(self) -> np.ndarray:
        """8-bit grey (uint8): the mean of R, G, B rescaled to 0..255 and rounded."""
        # numerator is an exact integer in float64; ties cannot occur for /3 and /771
        return np.rint(self.colour_sum * 255.0 / (3.0 * self.max_value)).astype(np.uint8)

    def alpha8(self) -> np.ndarray | None:
        """8-bit opacity (uint8), or ``None`` when the image has no alpha channel."""
        if self.alpha is None:
            return None
        return np.rint(self.alpha * 255.0 / self.max_value).astype(np.uint8)

    def opaque(self) -> np.ndarray:
        """Boolean mask of fully opaque pixels (all True without an alpha channel)."""
        if self.alpha is None:
            return np.ones(self.shape, dtype=bool)
        return self.alpha == self.max_value


def _channels_from_pil(im, path: Path) -> ImageChannels:
    """Reduce an opened Pillow image to :class:`ImageChannels`."""
    mode = im.mode
    if mode.startswith("I"):  # I;16, I;16B, I;16L, I;16N (16-bit grey), I (32-bit int)
        grey = np.asarray(im).astype(np.int64)
        if grey.size and (grey.min() < 0 or grey.max() > 65535):
            raise MapError(f"{path}: unsupported pixel values for image mode {mode}")
        return ImageChannels(colour_sum=3 * grey, alpha=None, max_value=65535)
    if mode == "F":
        raise MapError(f"{path}: unsupported image mode F (floating-point pixels)")
    if "transparency" in im.info and mode in ("1", "L", "P", "RGB"):
        im = im.convert("RGBA")
    elif mode == "1":
        im = im.convert("L")
    elif mode == "P":
        im = im.convert("RGB")
    elif mode == "La":
        im = im.convert("LA")
    elif mode in ("RGBX", "CMYK", "YCbCr", "LAB", "HSV"):
        im = im.convert("RGB")
    elif mode not in ("L", "LA", "RGB", "RGBA"):  # PA, RGBa and other modes with alpha
        im = im.convert("RGBA")
    a = np.asarray(im).astype(np.int64)
    if im.mode == "L":
        return ImageChannels(colour_sum=3 * a, alpha=None, max_value=255)
    if im.mode == "LA":
        return ImageChannels(colour_sum=3 * a[..., 0], alpha=a[..., 1], max_value=255)
    colour = a[..., 0] + a[..., 1] + a[..., 2]
    alpha = a[..., 3] if im.mode == "RGBA" else None
    return ImageChannels(colour_sum=colour, alpha=alpha, max_value=255)


def read_image(path: str | os.PathLike[str]) -> ImageChannels:
    """Read a raster image as :class:`ImageChannels` (picture order, row 0 = top).

    Raises
    ------
    MapError
        The file is missing, is not a file, or cannot be decoded as an image.
    """
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    if not p.exists():
        raise MapError(f"{p}: image file does not exist")
    if not p.is_file():
        raise MapError(f"{p}: image path is not a file")
    try:
        with Image.open(p) as im:
            im.load()
            channels = _channels_from_pil(im, p)
    except MapError:
        raise
    except UnidentifiedImageError:
        raise MapError(f"{p}: not a readable image file") from None
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise MapError(f"{p}: cannot read image ({_one_line(exc)})") from None
    if channels.colour_sum.ndim != 2 or channels.colour_sum.size == 0:
        raise MapError(f"{p}: image has no pixels")
    return channels


def read_grey_image(path: str | os.PathLike[str]) -> np.ndarray:
    """Read an image as 8-bit grey (uint8, picture order): the rounded mean of R, G, B.

    Alpha is ignored; use :func:`read_grey_alpha` to get it too.

    Raises
    ------
    MapError
        The file is missing or unreadable.
    """
    return read_image(path).grey8()


def read_grey_alpha(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Read an image as 8-bit grey plus 8-bit alpha (``None`` when it has no alpha)."""
    channels = read_image(path)
    return channels.grey8(), channels.alpha8()


def _image_format(path: Path, image_format: str | None) -> str:
    fmt = (image_format or path.suffix.lstrip(".")).lower()
    if fmt not in _IMAGE_FORMATS:
        raise MapError(f"{path}: unsupported image format {fmt!r} (use 'pgm' or 'png')")
    return fmt


def encode_image(array: np.ndarray, image_format: str) -> bytes:
    """Encode a uint8 array (picture order) as a binary PGM (``P5``) or a PNG file body.

    PGM takes a 2-D grey array. PNG takes 2-D grey, or 3-D with 2 (grey + alpha),
    3 (RGB) or 4 (RGBA) channels.
    """
    a = np.asarray(array)
    fmt = image_format.lower()
    if a.dtype != np.uint8:
        raise MapError(f"image array must be uint8, got {a.dtype}")
    if a.ndim not in (2, 3) or a.shape[0] == 0 or a.shape[1] == 0:
        raise MapError(f"image array must be a non-empty 2-D or 3-D array, got {a.shape}")
    if fmt == "pgm":
        if a.ndim != 2:
            raise MapError(f"a PGM image holds one grey channel, got array shape {a.shape}")
        h, w = a.shape
        return b"P5\n%d %d\n255\n" % (w, h) + np.ascontiguousarray(a).tobytes()
    if fmt == "png":
        from PIL import Image

        modes = {2: "LA", 3: "RGB", 4: "RGBA"}
        if a.ndim == 3 and a.shape[2] not in modes:
            raise MapError(f"a PNG image holds 1, 2, 3 or 4 channels, got {a.shape[2]}")
        mode = "L" if a.ndim == 2 else modes[a.shape[2]]
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(a), mode=mode).save(buf, format="PNG")
        return buf.getvalue()
    raise MapError(f"unsupported image format {image_format!r} (use 'pgm' or 'png')")


def _stage_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to a fresh temporary file next to ``path`` (flushed to disk)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp_path = Path(tmp)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
        os.chmod(tmp_path, mode)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise
    return tmp_path


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a temp file in the same directory, then
    :func:`os.replace`. On failure the previous file (if any) is left untouched.

    Raises
    ------
    MapError
        The file cannot be written.
    """
    from cleanbot.core.atomic import atomic_write_bytes

    p = Path(path)
    if not p.parent.is_dir():
        raise MapError(f"{p}: cannot write file (directory {p.parent} does not exist)")
    try:
        atomic_write_bytes(p, data)
    except OSError as exc:
        raise MapError(f"{p}: cannot write file ({_one_line(exc)})") from None


def write_image_atomic(
    path: str | os.PathLike[str], array: np.ndarray, *, image_format: str | None = None
) -> None:
    """Write a uint8 array (picture order, row 0 = top) as PGM (``P5``) or PNG, atomically.

    The format comes from ``image_format`` or else from the file suffix (``.pgm``/``.png``).
    """
    p = Path(path)
    data = encode_image(array, _image_format(p, image_format))
    write_bytes_atomic(p, data)
