"""The Matterport3D .house reader and writer, on a file written here by hand in the documented layout."""

import math

import numpy as np
import pytest

from pixnav_cli.errors import InputError
from pixnav_cli.sim.scan.mp3d import REGION_TYPES, read_house, write_house

C45 = math.sqrt(0.5)
E16 = " ".join(["1", "0", "0", "1.5", "0", "1", "0", "1", "0", "0", "1", "1.5", "0", "0", "0", "1"])
K9 = "1076 0 640 0 1076 512 0 0 1"
HOUSE = f"""ASCII 1.1
H 17DRP5sb8fy - 1 1 4 1 1 3 2 2 1 1 0 0 0 0 0 -1 -2 -0.1 8 6 2.9 0 0 0 0 0
L 0 2 - 3.5 2 0 -1 -2 -0.1 8 6 2.9 0 0 0 0 0
R 0 0 0 0 k 1.5 1 0.1 -1 -2 -0.1 4 4 2.8 2.9 0 0 0 0
R 1 0 0 0 B 6 3 0.1 4 0 -0.1 8 6 2.9 3 0 0 0 0
P 0 0 1 door 3.9 0.5 0 4.1 1.5 2.1 0 0 0 0
S 0 0 0 F 1.5 1 -0.1 0 0 1 -1 -2 -0.1 4 4 -0.1 0 0 0 0 0
V 0 0 F -1 -2 -0.1 0 0 1 0 0 0
V 1 0 F 4 -2 -0.1 0 0 1 0 0 0
V 2 0 F 4 4 -0.1 0 0 1 0 0 0
V 3 0 F -1 4 -0.1 0 0 1 0 0 0
P 0ee5d0d7f1aa4b31b5a6a9f2c02fe8b0 0 0 0 1.5 1 1.5 0 0 0 0 0
I 0 0 0ee5d0d7f1aa4b31b5a6a9f2c02fe8b0_i1_0.jpg 1 0 {E16} {K9} 1280 1024 1.5 1 1.5 0 0 0 0 0
C 0 3 kitchen#cabinet 7 cabinet 0 0 0 0 0
C 1 5 chair 3 chair 0 0 0 0 0

O 0 0 0 0.5 -1.5 0.5 1 0 0 0 1 0 0.5 0.25 0.5 0 0 0 0 0 0 0 0
O 1 1 1 6 3 0.45 {C45} {C45} 0 -{C45} {C45} 0 0.5 0.3 0.45 0 0 0 0 0 0 0 0
O 2 -1 -1 2 2 1 1 0 0 0 1 0 0.1 0.1 0.1 0 0 0 0 0 0 0 0
E 0 0 12 0.5 0.5 -1.5 0.5 0 -1.75 0 1 -1.25 1 0 0 0 0 0
"""


@pytest.fixture
def house_file(tmp_path):
    path = tmp_path / "17DRP5sb8fy.house"
    path.write_text(HOUSE)
    return path


def _with_line(tmp_path, number: int, text: str):
    lines = HOUSE.splitlines()
    lines[number - 1] = text
    path = tmp_path / "bad.house"
    path.write_text("\n".join(lines) + "\n")
    return path


def _records(house):
    return [house, *house.levels, *house.regions, *house.categories, *house.objects]


def test_header_and_levels(house_file):
    house = read_house(house_file)
    assert (house.name, house.label) == ("17DRP5sb8fy", "-")
    np.testing.assert_array_equal(house.bbox_lo, [-1, -2, -0.1])
    np.testing.assert_array_equal(house.bbox_hi, [8, 6, 2.9])
    (level,) = house.levels
    assert (level.index, level.label) == (0, "-")
    np.testing.assert_array_equal(level.position, [3.5, 2, 0])
    np.testing.assert_array_equal(level.bbox_lo, [-1, -2, -0.1])
    np.testing.assert_array_equal(level.bbox_hi, [8, 6, 2.9])


def test_regions(house_file):
    kitchen, bar = read_house(house_file).regions
    assert (kitchen.index, kitchen.level_index, kitchen.label_code, kitchen.room_type) == (
        0,
        0,
        "k",
        "kitchen",
    )
    np.testing.assert_array_equal(kitchen.position, [1.5, 1, 0.1])
    np.testing.assert_array_equal(kitchen.bbox_lo, [-1, -2, -0.1])
    np.testing.assert_array_equal(kitchen.bbox_hi, [4, 4, 2.8])
    assert kitchen.height_m == 2.9
    assert (bar.index, bar.label_code, bar.room_type, bar.height_m) == (1, "B", "bar", 3.0)
    np.testing.assert_array_equal(bar.bbox_hi, [8, 6, 2.9])


def test_categories_keep_spaces_and_mpcat40(house_file):
    cabinet, chair = read_house(house_file).categories
    assert (cabinet.index, cabinet.raw_index, cabinet.raw_name) == (0, 3, "kitchen cabinet")
    assert (cabinet.mpcat40_index, cabinet.mpcat40_name) == (7, "cabinet")
    assert (chair.index, chair.raw_index, chair.raw_name, chair.mpcat40_index) == (1, 5, "chair", 3)


def test_objects_oriented_and_axis_aligned_boxes(house_file):
    box, chair, loose = read_house(house_file).objects
    assert (box.index, box.region_index, box.category_index) == (0, 0, 0)
    assert (box.raw_name, box.mpcat40_name) == ("kitchen cabinet", "cabinet")
    np.testing.assert_array_equal(box.center, [0.5, -1.5, 0.5])
    np.testing.assert_array_equal(box.axes, np.eye(3))
    np.testing.assert_array_equal(box.radii, [0.5, 0.25, 0.5])
    np.testing.assert_allclose(box.bbox_lo, [0, -1.75, 0])
    np.testing.assert_allclose(box.bbox_hi, [1, -1.25, 1])
    assert (chair.region_index, chair.raw_name, chair.mpcat40_name) == (1, "chair", "chair")
    np.testing.assert_allclose(chair.axes[2], [0, 0, 1])  # a0 x a1 for a 45 degree yaw
    half = C45 * (0.5 + 0.3)
    np.testing.assert_allclose(chair.bbox_lo, [6 - half, 3 - half, 0], atol=1e-12)
    np.testing.assert_allclose(chair.bbox_hi, [6 + half, 3 + half, 0.9])
    assert (loose.region_index, loose.category_index, loose.raw_name, loose.mpcat40_name) == (-1, -1, "", "")


def test_write_then_read_is_the_same_house(house_file, tmp_path):
    house = read_house(house_file)
    out = tmp_path / "again.house"
    write_house(house, out)
    assert out.read_text().startswith("ASCII 1.1\nH 17DRP5sb8fy - 0 0 0 0 0 3 2 2 0 1 ")
    again = read_house(out)
    for a, b in zip(_records(house), _records(again), strict=True):
        assert vars(a).keys() == vars(b).keys()
        for key, value in vars(a).items():
            if key not in ("levels", "regions", "categories", "objects"):
                np.testing.assert_array_equal(vars(b)[key], value, err_msg=f"{type(a).__name__}.{key}")
    assert "L 0 2 - " in out.read_text() and "kitchen#cabinet" in out.read_text()


def test_every_region_code_has_a_name():
    assert (
        len(REGION_TYPES) == 31 and REGION_TYPES["-"] == "no label" and REGION_TYPES["p"].startswith("porch")
    )


@pytest.mark.parametrize(
    ("number", "text", "message"),
    [
        (4, "R 0 0 0 0 k 1.5 one 0.1 -1 -2 -0.1 4 4 2.8 2.9 0 0 0 0", r"bad\.house:4: bad R record"),
        (4, "R 0 0 0 0 q 1.5 1 0.1 -1 -2 -0.1 4 4 2.8 2.9 0 0 0 0", r":4: region label 'q' is none of"),
        (18, "O 0 0 0 0.5 -1.5 0.5 1 0 0", r":18: a O record needs 15 fields, this one has 9"),
        (
            18,
            "O 0 0 7 0.5 -1.5 0.5 1 0 0 0 1 0 0.5 0.25 0.5 0 0 0 0 0 0 0 0",
            r":18: object names category 7",
        ),
        (17, "X 1 2 3", r":17: unknown record 'X'"),
        (3, "H x - 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 1 1 1 0 0 0 0 0", r":3: a second H line"),
    ],
)
def test_malformed_line_names_its_number(tmp_path, number, text, message):
    with pytest.raises(InputError, match=message) as err:
        read_house(_with_line(tmp_path, number, text))
    assert "house_segmentations" in str(err.value)


def test_not_a_house_file(tmp_path):
    with pytest.raises(InputError, match=r"line 1 is 'ply', not 'ASCII 1.1': not an MP3D \.house file"):
        read_house(_with_line(tmp_path, 1, "ply"))
    with pytest.raises(InputError, match="cannot read the MP3D house file .*check the path"):
        read_house(tmp_path / "missing.house")


def test_write_refuses_a_name_with_spaces(house_file, tmp_path):
    house = read_house(house_file)
    house.categories[0].mpcat40_name = "two words"
    with pytest.raises(InputError, match="without spaces"):
        write_house(house, tmp_path / "out.house")
