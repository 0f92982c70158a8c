"""OccupancyGrid and map_server maps: sizes, counts, modes, round trips, origin, bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

import sensormodels as sm
from conftest import DATA, SHARED, real, shared
from sensormodels.cli import main

# (file, width, height) from ../shared/data/SOURCES.md.
REAL_MAPS = [
    ("basement_hallways_5cm", 1200, 1200),
    ("basement_hallways_10cm", 600, 600),
    ("willow-full", 584, 526),
    ("willow-full-0.05", 1165, 945),
    ("lse_arena", 80, 60),
    ("turtlebot3_world", 384, 384),
    ("synthetic.map", 1024, 1024),
]


def expected_counts(image_path):
    """map_server's trinary rule in integers: with grey level v (the mean of R, G, B),
    p = 1 - v / 255 > 0.65 iff 3v <= 267, and p < 0.196 iff 3v >= 616."""
    Image.MAX_IMAGE_PIXELS = None
    total = np.asarray(Image.open(image_path).convert("RGB"), dtype=np.int64).sum(axis=-1)
    occupied = int((total <= 267).sum())
    free = int((total >= 616).sum())
    return {"free": free, "occupied": occupied, "unknown": total.size - free - occupied}


@pytest.mark.parametrize(("name", "width", "height"), REAL_MAPS)
def test_map_info_on_real_maps(name, width, height, capsys):
    yaml_path = real("maps", f"{name}.yaml")
    assert main(["map", "info", str(yaml_path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["width"], info["height"]) == (width, height)
    image = next(p for p in yaml_path.parent.glob(f"{name}.*") if p.suffix in (".png", ".pgm"))
    counts = expected_counts(image)
    assert {k: info[k] for k in counts} == counts
    assert sum(counts.values()) == width * height


@pytest.mark.parametrize(
    ("name", "width", "height"), [("huge_map", 4128, 10976), ("gigantic_map", 10976, 10976)]
)
def test_map_info_on_tiled_rgb_maps(name, width, height, tmp_path):
    image = shared("maps", f"{name}.png")
    yaml_path = tmp_path / f"{name}.yaml"
    yaml_path.write_text(
        f"image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    grid = sm.OccupancyGrid.from_yaml(yaml_path)
    assert (grid.width, grid.height) == (width, height)
    assert grid.counts() == expected_counts(image)


@pytest.mark.parametrize(
    "name",
    ["lse_arena", "turtlebot3_world", "basement_hallways_5cm", "willow-full-0.05", "synthetic.map"],
)
def test_yaml_round_trip_is_identical(name, tmp_path):
    grid = sm.OccupancyGrid.from_yaml(DATA / "maps" / f"{name}.yaml")
    first = grid.to_yaml(tmp_path / "a.yaml")
    again = sm.OccupancyGrid.from_yaml(first)
    assert again == grid
    assert np.array_equal(again.state, grid.state)
    second = again.to_yaml(tmp_path / "b.yaml")
    assert (tmp_path / "a.pgm").read_bytes() == (tmp_path / "b.pgm").read_bytes()
    assert first.read_text().replace("a.pgm", "b.pgm") == second.read_text()


def write_map(tmp_path, pixels, **keys):
    """A map_server map of a hand-made image; keys override the yaml's."""
    array = np.asarray(pixels, dtype=np.uint8)
    name = keys.pop("image", "m.pgm" if array.ndim == 2 else "m.png")
    Image.fromarray(array).save(tmp_path / name)
    meta = {
        "image": name,
        "resolution": 0.5,
        "origin": "[0.0, 0.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        **keys,
    }
    text = "".join(f"{k}: {v}\n" for k, v in meta.items() if v is not None)
    (tmp_path / "m.yaml").write_text(text)
    return tmp_path / "m.yaml"


def test_origin_convention_on_an_asymmetric_map(tmp_path):
    # 3 columns x 2 rows; the only black pixel is image row 0 (top), column 0.
    pixels = [[0, 254, 254], [254, 254, 205]]
    grid = sm.OccupancyGrid.from_yaml(write_map(tmp_path, pixels, origin="[-1.0, 2.0, 0.0]"))
    assert (grid.width, grid.height) == (3, 2)
    # The top image row is the highest row of the map: data row 1.
    assert grid.data[1, 0] == 100 and grid.data[0, 2] == -1 and grid.data[0, 0] == 0
    # Its cell spans x in [-1, -0.5), y in [2.5, 3.0).
    assert grid.world_to_cell([[-0.9, 2.9]]).tolist() == [[0, 1]]
    np.testing.assert_allclose(grid.cell_to_world([[0, 1]]), [[-0.75, 2.75]])
    np.testing.assert_allclose(grid.cell_to_world([[2, 0]]), [[0.25, 2.25]])
    assert grid.contains(grid.world_to_cell([[-1.01, 2.0], [0.49, 2.99], [0.5, 2.0]])).tolist() == [
        False,
        True,
        False,
    ]
    assert grid.extent == (-1.0, 0.5, 2.0, 3.0)


def test_negate_and_scale_and_raw_modes(tmp_path):
    pixels = [[0, 40, 128, 230, 255]]
    # occupancy 1 - v/255: 1.0, 0.843, 0.498, 0.098, 0.0 (negated: 0.0, 0.157, ...)
    trinary = sm.OccupancyGrid.from_yaml(write_map(tmp_path, pixels))
    assert trinary.data[0].tolist() == [100, 100, -1, 0, 0]
    negated = sm.OccupancyGrid.from_yaml(write_map(tmp_path, pixels, negate=1))
    assert negated.data[0].tolist() == [0, 0, -1, 100, 100]
    scale = sm.OccupancyGrid.from_yaml(write_map(tmp_path, pixels, mode="scale"))
    between = round((1 - 128 / 255 - 0.196) / (0.65 - 0.196) * 100)
    assert scale.data[0].tolist() == [100, 100, between, 0, 0]
    assert scale.state[0, 2] == sm.CellState.UNKNOWN
    np.testing.assert_allclose(scale.probability[0], 1 - np.array(pixels[0]) / 255)
    raw = sm.OccupancyGrid.from_yaml(write_map(tmp_path, pixels, mode="raw"))
    assert raw.data[0].tolist() == [0, 40, -1, -1, -1]


def test_scale_mode_transparent_pixels_are_unknown(tmp_path):
    rgba = np.array([[[0, 0, 0, 255], [0, 0, 0, 0], [255, 255, 255, 255]]], dtype=np.uint8)
    grid = sm.OccupancyGrid.from_yaml(write_map(tmp_path, rgba, mode="scale"))
    assert grid.data[0].tolist() == [100, -1, 0]
    assert np.isnan(grid.probability[0, 1])


def test_scale_write_keeps_states(tmp_path):
    grid = sm.OccupancyGrid.from_array([[0, 100, -1], [50, 0, 100]], 0.1, (1.0, -2.0, 0.0))
    back = sm.OccupancyGrid.from_yaml(grid.to_yaml(tmp_path / "s.yaml", mode="scale"))
    assert np.array_equal(back.state, grid.state) and back.origin == grid.origin


def test_from_probability_thresholds():
    grid = sm.OccupancyGrid.from_probability([[0.1, 0.5, 0.9, np.nan]], 0.1)
    assert grid.data.tolist() == [[0, -1, 100, -1]]
    assert grid.counts() == {"free": 1, "occupied": 1, "unknown": 2}


@pytest.mark.parametrize(
    ("yaml_text", "match"),
    [
        ("image: m.pgm\norigin: [0, 0, 0]\n", "missing required key 'resolution'"),
        (
            "image: m.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n",
            r"m.yaml, line 2: resolution -0.05",
        ),
        (
            "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0.3]\n",
            r"line 3: origin yaw 0.3 is not supported",
        ),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n", r"line 3: origin \[0, 0\]"),
        ("image: m.pgm\nresolution: abc\norigin: [0, 0, 0]\n", r"line 2: resolution 'abc'"),
        (
            "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n",
            r"line 4: mode 'fancy'",
        ),
        ("image: [unclosed\n", "not valid yaml"),
        ("image: m.pgm\nresolution: 0.05\norigin: [null, 0, 0]\n", r"line 3: origin \[None"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: abc\n", "line 4: negate"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n# caf\xe9\n", "not UTF-8"),
    ],
)
def test_bad_yaml_names_file_and_line(tmp_path, yaml_text, match):
    Image.fromarray(np.zeros((2, 2), dtype=np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_bytes(yaml_text.encode("latin-1"))  # (one case is not UTF-8)
    with pytest.raises(sm.FileFormatError, match=match):
        sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml")


def test_truncated_pgm_is_a_clear_error(tmp_path):
    source = (DATA / "maps" / "lse_arena.pgm").read_bytes()
    (tmp_path / "m.pgm").write_bytes(source[: len(source) // 2])
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(sm.FileFormatError, match=r"m.pgm: cannot decode map image"):
        sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml")


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (b"P5\n200000 200000\n255\n" + bytes(1000), "declares 200000 x 200000 = 40,000,000,000"),
        (b"P5\n2 x\n255\n" + bytes(4), "cannot decode map image"),  # a bad PGM header
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR" + bytes(30), "cannot decode map image"),
    ],
)
def test_an_image_too_large_or_malformed_is_refused_before_decoding(tmp_path, image, match):
    (tmp_path / "m.pgm").write_bytes(image)  # (Pillow reads a PNG by its signature)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(sm.FileFormatError, match=match):
        sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml")


def test_the_pixel_limit_is_raised_on_request(tmp_path):
    Image.fromarray(np.full((30, 40), 254, dtype=np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(sm.FileFormatError, match="over the limit of 1,000"):
        sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml", max_pixels=1000)
    assert sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml", max_pixels=1200).width == 40


def test_a_16_bit_pgm_reads_as_its_8_bit_shades(tmp_path):
    # Occupied, unknown grey (205 * 257), white, free (254 * 257): unknown was read as free.
    shades = np.array([[0, 205 * 257, 65535, 254 * 257]], dtype=">u2")
    (tmp_path / "m.pgm").write_bytes(b"P5\n# a comment\n4 1\n65535\n" + shades.tobytes())
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    grid = sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml")
    assert grid.data.tolist() == [[100, -1, 0, 0]]


def test_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="map yaml not found"):
        sm.OccupancyGrid.from_yaml(tmp_path / "none.yaml")
    (tmp_path / "m.yaml").write_text("image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(FileNotFoundError, match="gone.pgm: map image not found"):
        sm.OccupancyGrid.from_yaml(tmp_path / "m.yaml")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"data": [[0, 1]], "resolution": -1.0}, "resolution: -1.0"),
        ({"data": [[0, 101]], "resolution": 1.0}, "data: values from 0 to 101"),
        ({"data": [[0.5]], "resolution": 1.0}, "data: expected integer"),
        ({"data": [0, 1], "resolution": 1.0}, r"data: expected a non-empty \(height, width\)"),
        ({"data": [[0]], "resolution": 1.0, "origin": (0, 0, 1.0)}, "origin: yaw 1.0"),
    ],
)
def test_bad_grid_arguments(kwargs, match):
    with pytest.raises(sm.InvalidArgumentError, match=match):
        sm.OccupancyGrid(**kwargs)


def test_core_grid_matches_states():
    data = np.array([[0, 100, -1, 50]], dtype=np.int8)
    grid = sm.OccupancyGrid.from_array(data, 0.1)
    assert grid.core.size == (4, 1)
    assert grid.counts() == {"free": 1, "occupied": 1, "unknown": 2}
    assert SHARED.name == "data"
