from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

from frogcli.config import config_to_dict, default_config_path, load_config
from frogcli.errors import ConfigError
from frogcli.geometry.calibration import CalibrateConfig


@dataclass(frozen=True)
class Inner:
    alpha: float = 0.0
    names: tuple[str, ...] = ("a",)


@dataclass(frozen=True)
class Root:
    inner: Inner = field(default_factory=Inner)
    count: int = 3
    flag: bool = False


def test_defaults_and_precedence(tmp_path: Path) -> None:
    user = tmp_path / "user.yaml"
    user.write_text("count: 5\ninner:\n  alpha: 0.5\n")
    cfg = load_config(Root, "no-such-default", user, ["inner.alpha=1", "flag=true"])
    assert cfg == Root(Inner(alpha=1.0), count=5, flag=True)
    assert isinstance(cfg.inner.alpha, float)


def test_unknown_key_suggests_closest(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown config key 'inner\.alfa'.*'inner\.alpha'"):
        load_config(Root, "x", None, ["inner.alfa=1"])
    user = tmp_path / "u.yaml"
    user.write_text("cont: 2\n")
    with pytest.raises(ConfigError, match=rf"{user}.*'count'"):
        load_config(Root, "x", user)


@pytest.mark.parametrize("override, message", [
    ("count=two", "expected an integer"),
    ("flag=3", "expected true or false"),
    ("inner=1", "is a section"),
    ("novalue", "expected key=value"),
])
def test_bad_values(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_config(Root, "x", None, [override])


def test_missing_and_invalid_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(Root, "x", tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(Root, "x", bad)


def test_shipped_yaml_equals_dataclass_defaults() -> None:
    """configs/calibrate.yaml documents the defaults; it must not drift from the code."""
    shipped = yaml.safe_load(default_config_path("calibrate").read_text())
    assert shipped == config_to_dict(CalibrateConfig())


def test_calibrate_config_validation() -> None:
    with pytest.raises(ConfigError, match="unknown model"):
        load_config(CalibrateConfig, "calibrate", None, ["model.candidates=[pinhole, magic]"])
    with pytest.raises(ConfigError, match="alpha"):
        load_config(CalibrateConfig, "calibrate", None, ["rectify.alpha=3"])


def test_experts_streets_config_loads_over_the_defaults() -> None:
    """configs/experts-streets.yaml (documented in docs/experts.md) names only known keys and
    changes what it says; the defaults it leaves alone stay the shipped model's."""
    from frogcli.pipelines.train_experts import ExpertsConfig

    path = default_config_path("experts").with_name("experts-streets.yaml")
    streets = load_config(ExpertsConfig, "experts", path, [])
    default = load_config(ExpertsConfig, "experts", None, [])
    assert default.data.extra_negatives == () and default.composite.copies == 0
    assert streets.data.extra_negatives == ("negatives-daimler", "../peds-seq/tud-campus")
    assert (streets.data.street_negatives, streets.train.max_per_image,
            streets.composite.copies) == (24, 100, 1)
    assert streets.split == default.split and streets.seed == default.seed
