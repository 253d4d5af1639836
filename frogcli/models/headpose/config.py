"""How a head-pose forest is trained (:class:`ForestConfig`): kept apart so that the
growing code and the forest itself both read it without importing each other."""

from __future__ import annotations

from dataclasses import dataclass

from frogcli.errors import ConfigError

WEIGHTINGS = ("interleaved", "linear", "exponential")


@dataclass(frozen=True)
class ForestConfig:
    """How a forest is trained.

    Attributes
    ----------
    n_trees, max_depth, min_samples : int
        Trees; a node becomes a leaf at ``max_depth`` or below ``min_samples`` patches.
    patch : int
        Patch side (px).
    max_rect : int
        Largest rectangle side in a test (px).
    pool : int
        Random rectangles of the test pool: a node's tests are pairs of pool rectangles,
        and a training patch keeps only the mean depth of each (2 bytes per rectangle).
    n_tests, n_thresholds : int
        Random rectangle pairs per node and thresholds per pair.
    split_samples : int
        A node with more patches picks its test on this many of them, drawn at random (the
        chosen test then splits all of them): the top levels cost no more than the rest.
    weighting : str
        ``interleaved``, ``linear`` or ``exponential``.
    alpha, t_p : float
        Linear weighting: ``U_C + alpha * max(p_head - t_p, 0) * U_R``.
    lam : float
        Exponential weighting: ``U_C + (1 - exp(-depth / lam)) * U_R``.
    tree_share : float
        Share of the patches each tree is trained on (drawn without replacement).
    seed : int
        Every random choice; the same seed and patches, the same forest.
    """

    n_trees: int = 10
    max_depth: int = 15
    min_samples: int = 20
    patch: int = 80
    max_rect: int = 40
    pool: int = 2048
    n_tests: int = 800
    n_thresholds: int = 8
    split_samples: int = 4096
    weighting: str = "linear"
    alpha: float = 1.0
    t_p: float = 0.8
    lam: float = 5.0
    tree_share: float = 0.8
    seed: int = 0

    def check(self) -> None:
        """Raise :class:`ConfigError` on values that cannot train."""
        if self.weighting not in WEIGHTINGS:
            raise ConfigError(f"forest.weighting {self.weighting!r} is not one of "
                              f"{', '.join(WEIGHTINGS)}")
        if self.max_rect < 1 or self.max_rect > self.patch:
            raise ConfigError(f"forest.max_rect {self.max_rect} must be in 1..patch "
                              f"({self.patch})")
        if min(self.n_trees, self.n_tests, self.n_thresholds, self.min_samples) < 1:
            raise ConfigError("forest.n_trees, n_tests, n_thresholds and min_samples must "
                              "be at least 1")
        if self.pool < 2:
            raise ConfigError(f"forest.pool {self.pool}: a test needs two rectangles")
        if self.split_samples < self.min_samples:
            raise ConfigError(f"forest.split_samples {self.split_samples} must be at least "
                              f"min_samples ({self.min_samples})")
        if not 0 < self.tree_share <= 1:
            raise ConfigError(f"forest.tree_share {self.tree_share} must be in (0, 1]")
