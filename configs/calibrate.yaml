# Defaults of `frog calibrate` (override with --config FILE or --set section.key=value).
corners:
  use_sb: true            # findChessboardCornersSB first ...
  fallback: true          # ... then the classic detector + cornerSubPix
  workers: 2              # threads for detection and cross-validation
  # cornerSubPix half-windows tried, as fractions of the square size in px; chosen by
  # cross-validated reprojection error together with the lens model
  window_fractions: [0.15, 0.25, 0.35, 0.5]
  # fronto-parallel re-localisation of the corners (Datta et al. 2009), kept if it helps
  frontal_refinement: true
  frontal_px_per_square: 60
  frontal_window_fractions: [0.25, 0.3, 0.35, 0.4]
model:
  candidates: [pinhole, rational, fisheye]   # --model overrides with one of them
  cv_folds: 5
  simpler_tolerance: 0.03   # a richer model must predict held-out views this much better
reject:
  max_ratio: 3.0            # a view is dropped when its RMS exceeds max(max_ratio * median,
  mad_factor: 6.0           #   median + mad_factor * 1.4826 * MAD) ...
  max_fraction: 0.25        # ... at most this share of the views ...
  min_views: 5              # ... keeping at least this many
  rounds: 3
rectify:
  alpha: 0.0                # 0: only valid pixels (zoomed), 1: every source pixel kept
