# Defaults of `frog calibrate` (override with --config FILE or --set section.key=value).
corners:
  use_sb: true            # findChessboardCornersSB first ...
  fallback: true          # ... then the classic detector + cornerSubPix
  workers: 2              # threads for detection and cross-validation
  # sub-pixel refinements tried; the corners the lens models fit best win.
  #   detector          the detector's corners as they are
  #   subpix:W[:B]      cv2.cornerSubPix, half-window W after a Gaussian blur of sigma B
  #   saddle:W[:B]      saddle point of a quadratic fitted to the blurred image in window W
  # (W and B are fractions of the square size in px)
  refinements: [detector, "subpix:0.15", "subpix:0.25", "subpix:0.35", "subpix:0.5",
                "saddle:0.1:0.03", "saddle:0.15:0.03", "saddle:0.25:0.03"]
  # fronto-parallel re-localisation of the corners (Datta et al. 2009), kept if it helps
  frontal_refinement: true
  frontal_px_per_square: 60
  frontal_refinements: ["subpix:0.3", "subpix:0.4", "subpix:0.3:0.033", "subpix:0.4:0.033",
                        "saddle:0.15:0.03", "saddle:0.25:0.03"]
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
