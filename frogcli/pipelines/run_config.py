"""Configuration of ``frog run`` (``configs/run.yaml``): the detect section and the whole
run's settings, one section per stage."""

from __future__ import annotations

from dataclasses import dataclass, field

from frogcli.errors import ConfigError
from frogcli.features.support import SupportConfig, VerifyConfig
from frogcli.geometry.disparity import DisparityConfig, FrogConfig
from frogcli.geometry.rois import RoiConfig
from frogcli.models.ground_filter import GroundFilterConfig
from frogcli.models.tracker import TrackerConfig
from frogcli.pipelines.nms import NmsConfig


@dataclass(frozen=True)
class DetectSection:
    """Detection settings of ``frog run`` (section ``detect``).

    Attributes
    ----------
    orientation_per_frame : int
        Orientation terms run per frame at most (the learned patch features cost ~100 ms a
        window on one core here): on the tracks matched this frame that have never had one,
        then those whose last is the oldest; the others' weights are predicted by their
        filters. 0: no orientation.
    dense_scale_step : float
        Pyramid factor of the sliding window (monocular, no ground plane).
    dense_min_height : float
        Smallest window height (px) of the sliding window.
    box_aspect : float
        Width / height of the reported person box.
    stereo_inner : float
        Share of the box width (centred) whose disparity gives the stereo position.
    stereo_rows : (float, float)
        The rows (shares of the box height from its top) whose median disparity is the
        detection's.
    mono_min_probability : float
        Without disparity (monocular) no stereo check removes the classifier's false
        positives, so NMS and track births need this P(person) at least (TUD-Campus, a plain
        sliding window: MOTA -0.53 at 0.5 -> 0.11 at 0.9, HOTA 0.24 -> 0.27).
    mono_report_misses : int
        Monocular: tracks are reported for at most this many missed frames in a row (the
        smaller of it and ``tracker.report_misses``): without the stereo check the tracks
        are noisier and their predictions drift off the person sooner (TUD-Campus with a
        ground, MOTA / HOTA: all 0.33 / 0.34, 4 frames 0.43 / 0.32, 2 frames 0.41 / 0.29).
    mono_max_inside : float
        Monocular: the most ``nms.max_inside`` can be. Without the stereo check a weaker,
        smaller mode mostly inside a stronger one is a part (legs, a head) and goes; in
        stereo it is mostly a farther person behind a nearer one, and the verify stage
        judges parts (generated seeds 11 / 12, MOTA: 0.80 / 0.75 at 0.7, 0.83 / 0.78 off).
    mono_max_outside_x : float
        Monocular: the most ``rois.max_outside_x`` can be: nothing but P(person) judges a
        window padded past a side, and the replicated border makes false people there
        (TUD-Campus with a ground, MOTA 0.33 at 0 against 0.19 at 0.5).
    motion_kappa : float
        A walking track's orientation pdf is multiplied by a von Mises density around its
        walking direction (people face the way they walk: the cue the appearance lacks
        most, front against back), of concentration ``1 / sigma²``, ``sigma`` the walking
        direction's uncertainty (rad) from the floor filter's velocity covariance
        (``sigma_speed / speed``), at most ``motion_kappa``; 0: appearance only.
    appearance_trust : float
        How far the orientation term's pdf is believed when the walking direction is
        fused with it: mixed with the uniform pdf as ``trust * pdf + (1 - trust) / 360``.
        Measured on the people of generated scenes (seeds 11-14, 231 detections), the term
        alone is within 45° for about 60 % of them (MAE 57°; VIPeR crops: 95 % 4-class):
        in front of other backgrounds it answers "front" confidently, and at 1.0 a
        walking-away person's wrong confident front beat the direction of walking
        (orientation error of matched tracks at 1.0 / 0.8 / 0.6: 26 / 20 / 17° on seed 11,
        21 / 18 / 17° on seed 14, seeds 12 and 13 within 1°).
    motion_min_speed : float
        The walking direction counts from this speed on the floor (m/s) and a track age of
        ``motion_min_age`` frames; the concentration already falls with the velocity's
        uncertainty, so the gates only keep standing people out (generated seeds 11-14,
        orientation error at 0.5 m/s and 5 frames 30 / 9 / 20 / 24°, at 0.3 and 1:
        26 / 8 / 18 / 21°).
    motion_min_age : int
    stereo_window : float
        That median takes the pixels within a factor ``1 + stereo_window`` of the disparity
        the plane gives the box's feet, when at least 15 % of them are: an occluded person's
        box holds the nearer occluder, whose plain median took the person for it (held-out
        generated sequence: occluded people at 9 m measured at 4.8 m and were rejected).
    """

    orientation_per_frame: int = 1
    dense_scale_step: float = 1.1
    dense_min_height: float = 96.0
    box_aspect: float = 0.41
    stereo_inner: float = 0.4
    stereo_rows: tuple[float, float] = (0.1, 0.9)
    stereo_window: float = 0.3
    mono_min_probability: float = 0.9
    mono_report_misses: int = 4
    mono_max_inside: float = 0.7
    mono_max_outside_x: float = 0.0
    motion_kappa: float = 8.0
    appearance_trust: float = 0.6
    motion_min_speed: float = 0.3
    motion_min_age: int = 1

    def __post_init__(self) -> None:
        if self.mono_report_misses < 0:
            raise ConfigError(f"detect.mono_report_misses {self.mono_report_misses}: "
                              "expected >= 0")
        if not 0 <= self.appearance_trust <= 1:
            raise ConfigError(f"detect.appearance_trust {self.appearance_trust}: "
                              "expected 0..1")
        if not 0 < self.mono_max_inside <= 1:
            raise ConfigError(f"detect.mono_max_inside {self.mono_max_inside}: expected 0..1")
        if not 0 <= self.mono_max_outside_x <= 0.5:
            raise ConfigError(f"detect.mono_max_outside_x {self.mono_max_outside_x}: "
                              "expected 0..0.5")


@dataclass(frozen=True)
class RunConfig:
    """Configuration of ``frog run`` (``configs/run.yaml``).

    Attributes
    ----------
    fps : float
        Frame rate (Hz) for timestamps when the file names carry none (a MOTChallenge
        ``seqinfo.ini`` beside the images takes precedence).
    threads : int
        Threads of the scale-level scoring (1: in the main thread).
    disparity : DisparityConfig
        The matcher: ``frog-fast`` (half resolution, ~5x faster than ``frog``) without the
        hole filling, which the stages do not need (a hole is no evidence either way, and a
        person's depth is a median of valid pixels), and a 3x3 median: a quarter less time.
    rois, support, nms, verify, detect, tracker, ground_filter
        The stages' settings. The tracker forgets more slowly than it learns (a miss takes
        15 % of the existence probability, a detection moves it 30 % of the way): people
        walk behind pillars and each other for a second (held-out generated sequences,
        seeds 11 / 12: MOTA 0.70 / 0.65 -> 0.76 / 0.64, IDF1 0.66 / 0.72 -> 0.78 / 0.70).
    """

    fps: float = 10.0
    threads: int = 2
    disparity: DisparityConfig = field(default_factory=lambda: DisparityConfig(
        method="frog-fast", frog=FrogConfig(fill=False, median=3)))
    rois: RoiConfig = field(default_factory=RoiConfig)
    support: SupportConfig = field(default_factory=SupportConfig)
    nms: NmsConfig = field(default_factory=NmsConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    detect: DetectSection = field(default_factory=DetectSection)
    tracker: TrackerConfig = field(default_factory=lambda: TrackerConfig(miss_gain=0.15))
    ground_filter: GroundFilterConfig = field(default_factory=GroundFilterConfig)

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise ConfigError(f"fps {self.fps}: must be positive")
        if self.threads < 1:
            raise ConfigError(f"threads {self.threads}: must be at least 1")
