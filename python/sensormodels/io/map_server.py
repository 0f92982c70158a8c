"""ROS map_server maps: a yaml file and a pgm / png image.

Reading follows nav2_map_server's ``loadMapFromFile``: the shade of a pixel is the mean of its
R, G and B channels (in trinary mode also the inverted alpha, where there is one), scaled to
[0, 1]; its occupancy is ``1 - shade`` (``shade`` with ``negate``). Then, per ``mode``:

- ``trinary`` (default): occupied (100) where occupancy > occupied_thresh, free (0) where
  occupancy < free_thresh, unknown (-1) in between;
- ``scale``: as trinary, but in-between values map linearly onto 0..100, and any transparent
  pixel is unknown;
- ``raw``: the pixel value itself where it lies in 0..100, unknown elsewhere.

Image row 0 is the top of the map, so the image is flipped into ``data`` (row 0 at the bottom).
Writing follows nav2's ``map_saver``: trinary maps as pgm (254 free, 0 occupied, 205 unknown),
scale maps as png with transparency for unknown cells.
"""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml
from PIL import Image

from .._validation import as_path, count
from ..errors import FileFormatError, InvalidArgumentError
from ..memory import memory_limit as budget
from .files import atomic

MODES = ("trinary", "scale", "raw")
REQUIRED_KEYS = ("image", "resolution", "origin")


class MapFile(NamedTuple):
    """What a map_server map holds, rows from the bottom (nav_msgs); an
    :class:`~sensormodels.OccupancyGrid` is built from it (``OccupancyGrid.from_yaml``) and
    written through it (``to_yaml``), so that this module needs no grid."""

    data: np.ndarray
    """int8 occupancy 0..100, -1 unknown."""
    resolution: float
    origin: tuple[float, float, float]
    probability: np.ndarray | None
    occupied_thresh: float
    free_thresh: float


#: Bytes a map image takes a pixel while it is decoded (RGBA, the shade's sum, opacity, the
#: occupancy): the image may declare at most :mod:`sensormodels.memory`'s budget over this (a
#: 1 KB file can declare 200,000 x 200,000; the largest real map seen has 120 M pixels).
BYTES_PER_PIXEL = 10


def read_map(path: str | Path, max_pixels: int | None = None) -> MapFile:
    """Read a map_server yaml and its image (refused if it declares over ``max_pixels``,
    default the memory budget's share).

    Raises
    ------
    FileNotFoundError
        The yaml or its image does not exist.
    FileFormatError
        The yaml lacks a required key or has a bad value (the message gives file and line), or
        the image cannot be decoded (truncated, unknown format).
    """
    path = as_path("path", path)
    meta, lines = _read_yaml(path)
    resolution = _number(path, meta, lines, "resolution")
    if not (np.isfinite(resolution) and resolution > 0):
        raise FileFormatError(
            path, f"resolution {resolution}: expected a positive number", lines.get("resolution")
        )
    origin = meta["origin"]
    numbers = isinstance(origin, list) and all(_finite(v) for v in origin)
    if not (numbers and len(origin) == 3):
        raise FileFormatError(
            path, f"origin {origin!r}: expected [x, y, yaw] of numbers", lines.get("origin")
        )
    if origin[2] != 0:
        raise FileFormatError(
            path,
            f"origin yaw {origin[2]} is not supported: expected 0 (rotate the image instead)",
            lines.get("origin"),
        )
    mode = str(meta.get("mode", "trinary"))
    if mode not in MODES:
        raise FileFormatError(path, f"mode {mode!r}: expected one of {MODES}", lines.get("mode"))
    negate = meta.get("negate", 0)
    if negate not in (0, 1):  # (False and True are 0 and 1)
        raise FileFormatError(path, f"negate {negate!r}: expected 0 or 1", lines.get("negate"))
    occupied = _number(path, meta, lines, "occupied_thresh", 0.65)
    free = _number(path, meta, lines, "free_thresh", 0.196)
    if not (0 <= free < occupied <= 1):
        raise FileFormatError(
            path,
            f"free_thresh {free}, occupied_thresh {occupied}: expected 0 <= free < occupied <= 1",
            lines.get("free_thresh"),
        )
    image_path = Path(str(meta["image"]))
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    limit = budget() // BYTES_PER_PIXEL if max_pixels is None else count("max_pixels", max_pixels)
    total, channels, opaque = _read_image(image_path, mode == "trinary", limit)
    data, probability = _decode(total, channels, opaque, mode, bool(negate), occupied, free)
    x0, y0, yaw = (float(v) for v in origin)
    return MapFile(data[::-1], resolution, (x0, y0, yaw), probability[::-1], occupied, free)


def write_map(grid: MapFile, path: str | Path, mode: str = "trinary") -> Path:
    """Write a map as map_server yaml + image next to it; returns the yaml's path.

    ``trinary`` writes a pgm, ``scale`` a png with an alpha channel (transparent = unknown).
    Reading the trinary output back gives the same grid.
    """
    if mode not in ("trinary", "scale"):
        raise InvalidArgumentError(f"mode: {mode!r}; expected 'trinary' or 'scale'")
    path = Path(path)
    if path.suffix != ".yaml":
        raise InvalidArgumentError(f"path: {path}; expected a .yaml file name")
    data = grid.data[::-1]  # image row 0 is the top of the map
    known = data >= 0
    if mode == "trinary":
        free_int = round(grid.free_thresh * 100)
        occupied_int = round(grid.occupied_thresh * 100)
        pixels = np.full(data.shape, 205, dtype=np.uint8)
        pixels[known & (data <= free_int)] = 254
        pixels[known & (data >= occupied_int)] = 0
        image_path = path.with_suffix(".pgm")
        image = Image.fromarray(pixels, mode="L")
    else:
        gray = np.round(255 * (100 - data.astype(np.float64)) / 100).clip(0, 255).astype(np.uint8)
        alpha = np.where(known, 255, 0).astype(np.uint8)
        gray[~known] = 128
        image_path = path.with_suffix(".png")
        image = Image.fromarray(np.stack([gray, alpha], axis=-1), mode="LA")
    x0, y0, yaw = grid.origin
    text = (
        f"image: {image_path.name}\n"
        f"mode: {mode}\n"
        f"resolution: {grid.resolution!r}\n"
        f"origin: [{x0!r}, {y0!r}, {yaw!r}]\n"
        "negate: 0\n"
        f"occupied_thresh: {grid.occupied_thresh!r}\n"
        f"free_thresh: {grid.free_thresh!r}\n"
    )
    with atomic(image_path) as tmp_image, atomic(path) as tmp_yaml:
        image.save(tmp_image)
        tmp_yaml.write_text(text)
    return path


def _read_yaml(path: Path) -> tuple[dict[str, Any], dict[str, int]]:
    """The yaml's mapping and the (1-based) line of each top-level key."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: map yaml not found")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        node = yaml.compose(text)
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        raise FileFormatError(path, f"not valid yaml ({exc})", line) from None
    if not isinstance(meta, dict) or not isinstance(node, yaml.MappingNode):
        raise FileFormatError(path, "expected a yaml mapping of map_server keys")
    lines = {k.value: k.start_mark.line + 1 for k, _ in node.value}
    for key in REQUIRED_KEYS:
        if key not in meta:
            raise FileFormatError(
                path, f"missing required key {key!r} (map_server needs {REQUIRED_KEYS})"
            )
    return meta, lines


def _number(
    path: Path, meta: dict[str, Any], lines: dict[str, int], key: str, default: float | None = None
) -> float:
    value: Any = meta.get(key, default)
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise FileFormatError(path, f"{key} {value!r}: expected a number", lines.get(key)) from None


def _finite(value: Any) -> bool:
    """Whether a yaml value is a finite number (an integer too large for a float is not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _to_8_bit(image: Image.Image, path: Path) -> Image.Image:
    """A 16-bit grey image as 8-bit grey, scaled by its maximum value (a PGM's maxval, else
    65535): converted as it is, its unknown grey 205 * 257 became 255, read as free."""
    top = _pgm_maxval(path) or 65535
    grey = np.asarray(image, dtype=np.float64) * (255 / top)
    return Image.fromarray(np.round(grey).clip(0, 255).astype(np.uint8), mode="L")


def _pgm_maxval(path: Path) -> int | None:
    """The maxval of a PGM's header (P2 / P5), None for another format."""
    with path.open("rb") as f:
        head = f.read(256)
    tokens = b" ".join(line.split(b"#")[0] for line in head.split(b"\n")).split()
    if len(tokens) < 4 or tokens[0] not in (b"P2", b"P5") or not tokens[3].isdigit():
        return None
    return int(tokens[3])


def _read_image(
    path: Path, with_alpha_in_shade: bool, max_pixels: int
) -> tuple[np.ndarray, int, np.ndarray]:
    """Per pixel (image orientation): the sum of the channels that make its shade, their number,
    and whether the pixel is opaque."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: map image not found")
    # Pillow's decompression-bomb guard is replaced by max_pixels, checked on the header before
    # anything is decoded (real maps exceed Pillow's: gigantic_map.png has 120 M pixels).
    previous = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        with Image.open(path) as image:
            width, height = image.size
            if width * height > max_pixels:
                raise FileFormatError(
                    path,
                    f"the image declares {width} x {height} = {width * height:,} pixels, over "
                    f"the limit of {max_pixels:,} (max_pixels, or the memory budget, raises it)",
                )
            image.load()
            has_alpha = image.mode in ("LA", "RGBA", "PA") or "transparency" in image.info
            grey: Image.Image = image
            if image.mode.startswith("I"):  # 16-bit grey: Pillow's convert clips it at 255
                has_alpha, grey = False, _to_8_bit(image, path)
            converted = grey.convert("RGBA" if has_alpha else "RGB")
    except FileFormatError:  # (an OSError: not to be wrapped again)
        raise
    except (OSError, SyntaxError, ValueError, EOFError, struct.error, zlib.error) as exc:
        # Pillow's decoders raise all of these for a malformed file (a PNG chunk: SyntaxError).
        raise FileFormatError(path, f"cannot decode map image ({exc})") from None
    finally:
        Image.MAX_IMAGE_PIXELS = previous
    pixels = np.asarray(converted)
    total = pixels[..., :3].sum(axis=-1, dtype=np.uint16)
    channels = 3
    opaque = np.ones(pixels.shape[:2], dtype=bool)
    if has_alpha:
        opaque = pixels[..., 3] == 255
        if with_alpha_in_shade:
            total += 255 - pixels[..., 3].astype(np.uint16)
            channels = 4
    return total, channels, opaque


def _decode(
    total: np.ndarray,
    channels: int,
    opaque: np.ndarray,
    mode: str,
    negate: bool,
    occupied: float,
    free: float,
) -> tuple[np.ndarray, np.ndarray]:
    """nav_msgs values and occupancy probabilities (NaN where transparent) of the pixels.

    The shade depends only on the integer channel sum, so both are looked up in tables over the
    possible sums rather than computed per pixel in floating point (a 120 M pixel map would
    otherwise need several GB of temporaries).
    """
    shade = np.arange(channels * 255 + 1) / (channels * 255.0)
    occupancy = shade if negate else 1.0 - shade
    if mode == "raw":
        value = np.round(shade * 255)
        table = np.where(value <= 100, value, -1)
    else:
        if mode == "scale":
            table = np.rint((occupancy - free) / (occupied - free) * 100.0)
        else:
            table = np.full(occupancy.shape, -1.0)
        table[occupancy < free] = 0
        table[occupancy > occupied] = 100
    data = table.astype(np.int8)[total]
    probability = occupancy[total]
    if mode == "scale":
        data[~opaque] = -1
    probability[~opaque] = np.nan
    return data, probability
