# Defaults of `frog disparity` and compute_disparity (override with --config FILE or
# --set section.key=value, e.g. --set frog.downscale=2).
method: frog              # frog (ours: SGBM + left border + background fill) or sgbm (OpenCV)
max_disparity: 128        # searched range [0, N) px, rounded up to a multiple of 16
sgbm:                     # the `sgbm` method: OpenCV StereoSGBM, 3-way mode
  block_size: 5
  p1: 8                   # P1 = p1 * channels * block_size^2
  p2: 32                  # P2 = p2 * channels * block_size^2
  uniqueness: 10          # percent margin of the best cost over the second
  disp12_max_diff: 1      # left-right consistency tolerance (px), -1 disables
  speckle_window: 100     # largest speckle removed (px)
  speckle_range: 2        # disparity spread within a speckle (px)
  pre_filter_cap: 63
  mode: sgbm_3way         # sgbm_3way, sgbm, hh, hh4
frog:                     # the default method
  matcher:                # SGBM on the padded grey pair
    block_size: 3
    p1: 8
    p2: 32
    uniqueness: 10
    disp12_max_diff: 1
    speckle_window: 100
    speckle_range: 2
    pre_filter_cap: 63
    mode: sgbm_3way
  pad_left: true          # match the left border too (pad by the range)
  border_window: 0.025    # left of a row's first match: extrapolate the line of the matches
                          #   in this share of the width (0: plain fill)
  fill: true              # fill rejected pixels from the background side of the row
  fill_median: 0.02       # median over the filled pixels only (breaks up streaks), side as a
                          #   share of the image width; 0: none
  median: 5               # median after the fill (0, 3 or 5)
  downscale: 1            # 2: match at half resolution (about 5x faster, a little worse)
  gray: true              # match grey levels
