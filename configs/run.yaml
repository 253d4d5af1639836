# Defaults of `frog run` (override with --config FILE or --set section.key=value, e.g.
# --set disparity.method=frog --set detect.orientation_per_frame=5).
fps: 10.0                 # frame rate (Hz) when file names carry no timestamps (seqinfo.ini wins)
threads: 2                # threads scoring the scale levels (1: the main thread only)
disparity:                # the matcher (see configs/disparity.yaml for every key)
  method: frog-fast       # frog-fast: half resolution; frog: full resolution, ~5x slower
  max_disparity: 128      # px at full resolution: 2 m at f B = 256 px m
  frog:
    fill: false           # holes stay holes: no support there, depths are medians of valid px
    median: 3
rois:                     # people standing on the ground plane
  depth_min_m: 2.0
  depth_max_m: 25.0
  depths: 46              # foot depths (camera Z)
  depth_spacing: log      # log: a constant share of the depth per step (5.8 %); or linear
  height_min_m: 1.2
  height_max_m: 2.0
  heights: 16
  scale_step: 1.06        # ratio of consecutive scale levels (one HOG pass each)
  block_stride: 8         # grid of window origins in a level image (the HOG block stride)
  max_outside: 0.15       # share of a window allowed past the image top or bottom (padded)
  max_outside_x: 0.5      # ... past the left or right border: people walking in or out
  box_aspect: 0.41        # width / height of the support box
support:                  # depth support: share of the box with the disparity of its depth
  min_share: 0.3
  tolerance_px: 1.0       # disparity tolerance (px, full resolution)
  body_depth_m: 0.35      # depth tolerance around the feet (body, pitch)
  downscale: 4            # support maps at 1/4 resolution
  inner_width: 0.6        # share of the box width (centred) that is checked
  min_valid: 0.3          # less valid disparity in the box (hidden from the right camera by
                          #   someone nearer, textureless): not judged by depth, unverified
  unverified_probability: 0.9  # ... and then counts only with this P(person) (the mono floor)
nms:                      # mean-shift NMS over (x, y, log scale), weighted by P(person)
  sigma_x: 6.0            # px at the model size (48x96)
  sigma_y: 12.0
  sigma_log_scale: 0.2624 # log 1.3
  min_probability: 0.5    # windows below do not enter
  iterations: 50
  merge_distance: 1.0     # modes closer than this (in bandwidths) are one
  max_inside: 1.0         # drop a mode this much inside a stronger, larger one (1: never;
                          #   stereo: it is a person behind another, verify judges parts)
detect:
  orientation_per_frame: 1   # orientation terms per frame (~100 ms each; new tracks first)
  dense_scale_step: 1.1      # monocular without ground: pyramid factor
  dense_min_height: 96.0     # px, smallest sliding window
  box_aspect: 0.41           # width / height of the reported person box
  stereo_inner: 0.4          # share of the box width whose median disparity gives depth
  stereo_rows: [0.1, 0.9]    # rows of the box (from its top) of that median
  stereo_window: 0.3         # ... of the pixels within 30 % of the feet's disparity on the plane
  mono_min_probability: 0.9  # monocular (no stereo check): NMS and births need this P(person)
  mono_report_misses: 4      # monocular: tracks reported for at most 4 missed frames in a row
  mono_max_outside_x: 0.0    # monocular: windows stay inside the sides (padding makes people)
  mono_max_inside: 0.7       # monocular: a mode 70 % inside a stronger, larger one is a part
  motion_kappa: 8.0          # walking tracks: pdf times a von Mises around the walking direction
                             #   (concentration 1/sigma² of the heading from the velocity, at most)
  appearance_trust: 0.6      # the orientation term's pdf mixed with uniform (40 %) before that:
                             #   alone it is within 45 deg for ~60 % of people in scenes
  motion_min_speed: 0.3      # m/s: standing people keep their appearance alone
  motion_min_age: 1          # frames
tracker:
  gate_probability: 0.99     # chi-square gate, 3 dof
  existence_gain: 0.3        # p <- (1 - g) p + g P(person) when matched
  miss_gain: 0.15            # missed: p <- (1 - g) p: about 1 s of occlusion from p = 0.95
  occluded_miss_gain: 0.05   # missed behind nearer tracks (>= occluded_share of the box): ~3 s
  occluded_share: 0.5
  report_misses: null        # report a coasting track for at most N missed frames (null: all)
  birth_gain: null           # a new track starts at g P(person) (null: existence_gain)
  confirm: 0.4               # confirmed once p > 0.4 (latched)
  delete: 0.2                # deleted when a miss takes p below 0.2
  birth_probability: 0.5     # unmatched detections at or above start tracks
  accel_m_s2: 1.5            # person acceleration (m/s^2), white-acceleration model
  scale_accel: 0.3           # height acceleration, share of the height (1/s^2)
  assumed_person_height_m: 1.7
  sigma_xy: 0.05             # measured centre x / foot row noise, share of the height
  sigma_s: 0.07              # measured height noise, share of the height
  initial_speed_m_s: 1.5
  initial_scale_rate: 0.5
  aspect_gain: 0.2
  orientation_process_var: 0.05
  orientation_measurement_var: 0.04
  sigma_deg: 45.0
verify:                      # stereo check of a detection's extent (head at its depth, nothing above)
  enabled: true
  min_head_share: 0.2        # share of the head band (top 15 % of the box) at the detection's depth
  max_above_share: 0.5       # share of the band above the head at that depth (poles, walls)
  head_band: 0.15
  above_band: 0.3
  inner_width: 0.4           # share of the box width (centred) checked
  refine_top: true           # the box top moves to where the pixels of its depth begin
  max_head_ratio: 0.85       # head width / shoulder width at the depth (columns, signs: ~1)
  shape_min_height_px: 60.0  # boxes shorter than this skip the head check
  min_valid: 0.3             # bands with less valid disparity are not judged (holes: no evidence)
ground_filter:               # each track's floor position: constant velocity in (X, Z)
  accel_m_s2: 1.0            # a person's acceleration on the floor (m/s^2)
  stereo_sigma: 0.02         # a stereo position's error, share of the depth
  plane_sigma: 0.04          # a ground-plane position's (the feet's row), share of the depth
  initial_speed_m_s: 1.5
