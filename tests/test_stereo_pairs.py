from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.errors import DataError
from frogcli.io.stereo import find_stereo_pairs, read_image_list


def _touch(folder: Path, *names: str) -> None:
    img = np.zeros((4, 4), np.uint8)
    for name in names:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(folder / name), img)


@pytest.mark.parametrize("names, expected", [
    (["left01.jpg", "right01.jpg", "left02.jpg", "right02.jpg"], ["left01.jpg", "left02.jpg"]),
    (["left-0010.png", "right-0010.png", "left-0002.png", "right-0002.png"],
     ["left-0002.png", "left-0010.png"]),
    (["0001_left.png", "0001_right.png"], ["0001_left.png"]),
    (["Left3.png", "Right3.png"], ["Left3.png"]),
])
def test_name_layouts(tmp_path: Path, names: list[str], expected: list[str]) -> None:
    _touch(tmp_path, *names)
    found = find_stereo_pairs(tmp_path)
    assert [p.name for p in found.pairs] == expected
    for pair in found.pairs:
        assert "left" in pair.left.name.lower() and "right" in pair.right.name.lower()


def test_subfolders_and_unpaired(tmp_path: Path) -> None:
    _touch(tmp_path, "left/a.png", "right/a.png", "left/b.png", "right/c.png")
    found = find_stereo_pairs(tmp_path)
    assert [p.name for p in found.pairs] == ["left/a.png"]
    assert sorted(p.name for p in found.unpaired) == ["b.png", "c.png"]


def test_unpaired_files_are_reported(tmp_path: Path) -> None:
    _touch(tmp_path, "left01.png", "right01.png", "left02.png")
    found = find_stereo_pairs(tmp_path)
    assert len(found.pairs) == 1 and [p.name for p in found.unpaired] == ["left02.png"]


def test_image_list(sample_pairs: Path) -> None:
    found = read_image_list(sample_pairs / "stereo_calib.xml")
    assert len(found.pairs) == 13
    assert found.pairs[0].left.name == "left01.jpg" and found.pairs[0].right.name == "right01.jpg"


def test_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        find_stereo_pairs(tmp_path / "nope")
    with pytest.raises(DataError, match="no stereo pairs found"):
        find_stereo_pairs(tmp_path)
    odd = tmp_path / "list.xml"
    odd.write_text('<?xml version="1.0"?>\n<opencv_storage>\n<imagelist>"a.png"</imagelist>\n'
                   "</opencv_storage>\n")
    with pytest.raises(DataError, match="even"):
        read_image_list(odd)
