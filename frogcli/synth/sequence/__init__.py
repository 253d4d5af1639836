"""Generated stereo pedestrian sequences with ground truth, for testing ``frog run``.

A static rectified rig looks at a street: a paved floor, building fronts far behind, crates
and person-like clutter (posts, bins, pillars, standing signs). Every surface is ray-cast
exactly in both views and textured as a function of the 3D point it shows, so the two views
agree and the disparity is ``f B / Z`` everywhere. People are real person crops as upright
billboards standing on the floor (fronto-parallel to the rig, so a crop looks as it was
taken), projected into each view by the homography of their 3D quad, blended with a soft
person-shaped mask (a silhouette prior refined by GrabCut, then feathered), depth-tested
against the scene and each other, and painted far to near.

A person walks so that its orientation relative to the viewing ray stays the crop's angle
(0 = facing the camera = walking towards it, 90 = walking to the image's right, 180 = away),
so its path bends as the ray turns. People enter where their path comes into view (the
sides, far away, or from behind the rig) and are dropped once out of it; each crop serves at
most one track. Sensor: a slight blur, a gain difference between the cameras and Gaussian
noise.

The layout written is the ``SEQ`` folder of the project's spec: ``left/``, ``right/``,
``rig.yaml``, ``ground.yaml``, ``seqinfo.ini``, ``gt/gt.txt``, ``gt/people.jsonl``,
``gt/provenance.json``.

The generator is split by what each part holds: :mod:`.config` (settings and the rig),
:mod:`.street` (the static scene), :mod:`.crowd` (crops, masks, walking people),
:mod:`.render` (compositing and sensor) and :mod:`.writer` (the folder); the public names
are importable from here.
"""

from frogcli.synth.sequence.config import (
    FOCAL_PER_WIDTH,
    PeopleConfig,
    RigConfig,
    SceneConfig,
    SensorConfig,
    StereoSequenceConfig,
    floor_to_camera,
    rig_pose,
    sequence_camera,
)
from frogcli.synth.sequence.crowd import (
    Crop,
    Crowd,
    Walker,
    person_mask,
    read_crops,
    walk_direction,
)
from frogcli.synth.sequence.render import PersonTruth, apply_sensor, render_people
from frogcli.synth.sequence.street import (
    Block,
    Column,
    Facade,
    StaticView,
    Street,
    random_street,
    render_street,
)
from frogcli.synth.sequence.writer import SequenceInfo, write_stereo_sequence

__all__ = [
    "FOCAL_PER_WIDTH", "Block", "Column", "Crop", "Crowd", "Facade", "PeopleConfig",
    "PersonTruth", "RigConfig", "SceneConfig", "SensorConfig", "SequenceInfo", "StaticView",
    "StereoSequenceConfig", "Street", "Walker", "apply_sensor", "floor_to_camera",
    "person_mask", "random_street", "read_crops", "render_people", "render_street",
    "rig_pose", "sequence_camera", "walk_direction", "write_stereo_sequence",
]
