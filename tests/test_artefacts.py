from pathlib import Path

import h5py
import numpy as np
import pytest

from frogcli.errors import ArtefactError, OutputExistsError
from frogcli.io.artefacts import Artefact, read_artefact, write_artefact


def _artefact() -> Artefact:
    return Artefact(format="test-thing", format_version=2,
                    arrays={"weights": np.arange(6.0).reshape(2, 3),
                            "group/labels": np.array(["front", "back"], dtype=object),
                            "group/ids": np.array([1, 2], dtype=np.int32)},
                    config={"c": 1.5, "nested": {"k": [1, 2]}},
                    provenance={"data": "/x", "seed": 7}, metrics={"auc": 0.9},
                    attrs={"window": "48x96"}, units={"weights": "px"})


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    write_artefact(path, _artefact())
    back = read_artefact(path, "test-thing", 2)
    assert back.format == "test-thing" and back.format_version == 2
    np.testing.assert_array_equal(back.arrays["weights"], np.arange(6.0).reshape(2, 3))
    assert list(back.arrays["group/labels"]) == ["front", "back"]
    assert back.arrays["group/ids"].dtype == np.int32
    assert back.config == {"c": 1.5, "nested": {"k": [1, 2]}}
    assert back.provenance["seed"] == 7 and back.metrics == {"auc": 0.9}
    assert back.attrs == {"window": "48x96"} and back.units == {"weights": "px"}
    assert back.created and back.frog_version
    with h5py.File(path) as h5:  # the schema outside readers rely on
        for key in ("frog_format", "frog_format_version", "frog_version", "created", "config",
                    "provenance", "metrics"):
            assert key in h5.attrs


def test_refuses_overwrite_without_force(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    write_artefact(path, _artefact())
    before = path.read_bytes()
    with pytest.raises(OutputExistsError, match="--force"):
        write_artefact(path, _artefact())
    assert path.read_bytes() == before
    write_artefact(path, _artefact(), force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.h5"]  # no temp files left


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    bad = _artefact()
    bad.provenance = {"x": object()}
    with pytest.raises(TypeError):
        write_artefact(tmp_path / "a.h5", bad)
    assert list(tmp_path.iterdir()) == []


def test_errors(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    write_artefact(path, _artefact())
    with pytest.raises(ArtefactError, match="'test-thing' artefact, expected 'stereo-rig'"):
        read_artefact(path, "stereo-rig")
    with pytest.raises(ArtefactError, match=r"version 2.*reads up to 1"):
        read_artefact(path, "test-thing", 1)
    with pytest.raises(ArtefactError, match=r"version 2, this frog .* reads version 3: "
                                            r"retrain with frog train-thing"):
        read_artefact(path, "test-thing", 3, hint="retrain with frog train-thing", min_version=3)
    with pytest.raises(ArtefactError, match=r"reads versions 3 and newer"):
        read_artefact(path, "test-thing", 4, min_version=3)
    assert read_artefact(path, "test-thing", 2, min_version=2).format_version == 2
    truncated = tmp_path / "t.h5"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ArtefactError, match="truncated or corrupt"):
        read_artefact(truncated)
    text = tmp_path / "x.h5"
    text.write_text("hello")
    with pytest.raises(ArtefactError, match="not an HDF5"):
        read_artefact(text)
    foreign = tmp_path / "f.h5"
    with h5py.File(foreign, "w") as h5:
        h5["x"] = 1
    with pytest.raises(ArtefactError, match="not a frog artefact"):
        read_artefact(foreign)
    with pytest.raises(ArtefactError, match="does not exist"):
        read_artefact(tmp_path / "missing.h5")


def test_atomic_outputs_get_the_usual_modes(tmp_path: Path) -> None:
    """mkstemp makes 0600 files; an output must be readable like any file open() creates."""
    import os
    import stat

    from frogcli.io.atomic import atomic_dir, atomic_path

    mask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "a.txt") as tmp:
            tmp.write_text("x")
        with atomic_dir(tmp_path / "d") as tmp:
            (tmp / "f").write_text("y")
    finally:
        os.umask(mask)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
