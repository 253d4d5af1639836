"""The head-pose forest (Fanelli et al.'s discriminative random regression forests): its
settings (:mod:`.config`), training patches (:mod:`.patches`), growing (:mod:`.grow`), the
forest with inference and files (:mod:`.forest`) and Fanelli's text trees (:mod:`.fanelli`).
The public names are importable from here.
"""

from frogcli.models.headpose.config import WEIGHTINGS, ForestConfig
from frogcli.models.headpose.forest import (
    DEFAULT_FILE,
    FOREST_FORMAT,
    FOREST_FORMAT_VERSION,
    HeadPoseForest,
)
from frogcli.models.headpose.grow import objective, regression_entropy, split_gains
from frogcli.models.headpose.patches import (
    MEAN_SCALE,
    PatchSet,
    concat_patches,
    rect_pool,
    sample_patches,
)

__all__ = [
    "DEFAULT_FILE", "FOREST_FORMAT", "FOREST_FORMAT_VERSION", "MEAN_SCALE", "WEIGHTINGS",
    "ForestConfig", "HeadPoseForest", "PatchSet", "concat_patches", "objective",
    "rect_pool", "regression_entropy", "sample_patches", "split_gains",
]
