# Defaults of `frog synth stereo-sequence` (override with --config FILE or --set section.key=value).
fps: 10.0
rig:                        # rectified rig over the floor
  height_m: 1.2
  pitch_deg: 4.0            # optical axis below the horizon
  roll_deg: 0.0
  focal_px: 1000.0          # at 1400 px width, scaled with --size
  baseline_m: 0.2
people:
  count: [6, 10]            # people in view at once (target redrawn every retarget_s)
  depth_m: [3.0, 20.0]      # depth range of "in view"; they enter at most 1 m farther
  height_m: [1.55, 1.95]
  speed_mps: [0.8, 1.6]
  mirror_share: 0.5         # crops mirrored (angle -> 360 - angle)
  near_m: 1.2               # closer on the floor: walked past the rig, dropped
  retarget_s: 4.0
scene:
  building_depth_m: [22.0, 40.0]   # building fronts, beyond the people
  crates: 4
  clutter: 12               # posts, bins, pillars, standing signs in turn
  clutter_depth_m: [3.0, 19.0]
sensor:
  noise_sigma: 2.0          # Gaussian, grey levels
  gain_difference: 0.03     # right camera gain 1 +- this
  blur_sigma_px: 0.5
