# frog train-headpose / frog headpose defaults (must equal TrainHeadPoseConfig in
# frogcli/pipelines/headpose/train.py; a test checks).

# the regression forest (Fanelli et al.): trees, depth limit, smallest node that is split,
# patch side (px), largest test rectangle side (px), random rectangles of the test pool
# (a patch keeps the mean depth of each: 2 bytes apiece), random pool-rectangle pairs x
# thresholds per node, patches a big node picks its test on, gain weighting (interleaved |
# linear: U_C + alpha max(p_head - t_p, 0) U_R | exponential: U_C + (1 - exp(-depth / lam))
# U_R), share of the patches per tree, and the seed of every random choice (renders,
# patches, pool, trees): same seed, same forest
forest:
  n_trees: 10
  max_depth: 15
  min_samples: 20
  patch: 80
  max_rect: 40
  pool: 2048
  n_tests: 800
  n_thresholds: 8
  split_samples: 4096
  weighting: linear
  alpha: 1.0
  t_p: 0.8
  lam: 5.0
  tree_share: 0.8
  seed: 0
# training patches per frame centred on the head / elsewhere; frames without a head mask
# (real ones) count a pixel as head within head_radius_mm of the true centre; mirror: also
# the horizontally mirrored frame (pitch, -yaw, -roll), twice the poses per render
patches:
  n_head: 20
  n_other: 10
  head_radius_mm: 100.0
  mirror: true
# renders of frog train-headpose --synthetic and frog synth headpose: pose ranges (deg,
# uniform in +-), head-centre depth (m), per-axis head scale, smooth deformation (share of
# the head size), torso and neck, clutter boxes, sensor: noise (mm at 1 m, grows with z^2),
# 1/8 px disparity quantisation, blob holes (share of pixels), holes along depth edges
# (px), holes where the surface is seen at a grazing angle (cosine below)
synth:
  yaw_deg: 75.0
  pitch_deg: 60.0
  roll_deg: 40.0
  distance_m: [0.7, 1.6]
  head_scale: [0.9, 1.1]
  deform: 0.06
  torso: true
  clutter: [0, 3]
  noise_mm_at_1m: 1.5
  quantise: true
  blob_holes: 0.01
  edge_hole_px: 1
  grazing_cos: 0.12
# inference (Fanelli's config.txt and code): patch stride (px), background beyond
# max_depth_mm (Fanelli: 1300, for people at ~1 m; renders reach 1.6 m), largest leaf
# offset-variance trace that votes (mm^2), p(head) of a voting
# leaf and mean p(head) of a voting patch, clustering radius 236.4 / cluster_ratio mm,
# mean-shift radius 236.4 / ms_ratio mm, votes a head needs (x trees / stride^2; Fanelli:
# 400, too many for our forests' sparser votes), mean-shift
# iterations and seeds, clusters, heads per frame, share of the lowest-trace votes averaged,
# floor (deg^2) added to the leaves' angle variances of the precision-weighted angle mean
# (0: the plain mean, Fanelli's; his trees have no variances and always get it)
inference:
  stride: 8
  max_depth_mm: 2000.0
  max_variance: 500.0
  prob_threshold: 1.0
  mean_prob_threshold: 0.9
  cluster_ratio: 1.4
  ms_ratio: 5.0
  head_threshold: 100.0
  ms_iterations: 10
  ms_seeds: 8
  max_clusters: 20
  max_heads: 1
  keep_share: 1.0
  angle_floor_deg2: 16.0
