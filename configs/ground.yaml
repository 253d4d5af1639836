# Defaults of `frog ground-plane` (override with --config FILE or --set section.key=value).
ransac:                   # robust floor fit in disparity space (u, v, d)
  iterations: 500
  threshold_px: 1.0       # inlier tolerance in disparity
  max_tilt_deg: 40.0      # floor normal within this of the image's down axis (walls, people out)
  min_height_m: 0.1       # plausible camera heights
  max_height_m: 10.0
  sample_stride: 4        # pixel step of the points taken from each disparity map
  max_points: 200000      # points kept over all frames
  min_inliers: 1000       # fewer floor points: "no floor visible"
  min_inlier_share: 0.05  # ... or a smaller share of the valid points
  refine_rounds: 3        # least-squares refits on the inliers
  gradient_tolerance: 0.3 # local slope must match the floor's within this share
  gradient_window: 9      # px, smoothing and step of that slope
marker_window: 5          # px, window of the median disparity at a triangulated marker
