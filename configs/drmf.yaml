# frog train-drmf defaults (must equal DRMFConfig in frogcli/models/drmf/config.py; a test checks).

# seed of every random choice (sampling, perturbations): same data + seed -> same artefact
seed: 0
# also train on the horizontal mirror of every face (doubles the data, pairs left/right views)
mirror: true
# use a seeded sample of at most this many faces (0 = all), for quick trainings
max_faces: 0
# normalised frame: face_size = larger side of the frontal mean's landmark box (px); canvas = side of the warped image (px)
reference:
  face_size: 100.0
  canvas: 176
# 3-D point distribution model: share of variance kept by the non-rigid modes, and their upper bound
pdm:
  variance: 0.95
  max_modes: 40
# HOG patch experts: cell (px), orientation bins, descriptor of patch_cells^2 cells, response map window^2 positions step px apart; logistic C; negatives per face and landmark at >= negative_min_px; faces per view
experts:
  cell: 6
  n_bins: 9
  patch_cells: 5
  window: 11
  step: 2
  C: 0.5
  n_negatives: 12
  negative_min_px: 4.0
  max_samples: 2000
# response-map PCA per landmark: share of variance kept, maps it is learnt from; components per landmark of the HOG-descriptor PCA used by the appearance stages
dictionary:
  variance: 0.85
  max_samples: 3000
  appearance_components: 16
# regression cascade: stages, non-rigid modes regressed (6 rigid + n_nonrigid parameters), ridge or svr, ridge ridge weights to choose from on held-out images (relative to the mean eigenvalue), svr C and epsilon (in units of each output's sd); Algorithm 1: perturbations per face (translation px, rotation deg, relative scale at the reference size, non-rigid sd in units of each mode's sd), RMSE (reference px) below which a sample has converged and is replaced, cap on samples per view; the last appearance_stages stages (all if fewer) also regress from the PCA-projected HOG descriptors at the current points (still linear); the last fine_stages stages (fewer than n_stages) read maps fine_step px apart (same window: a smaller search range) through their own response dictionary (coarse to fine)
cascade:
  n_stages: 5
  n_nonrigid: 10
  regressor: ridge
  alphas:
  - 0.01
  - 0.1
  - 1.0
  - 10.0
  - 100.0
  svr_C: 0.1
  svr_epsilon: 0.1
  n_perturbations: 4
  translation_px: 10.0
  rotation_deg: 5.0
  scale: 0.1
  nonrigid_sd: 0.5
  converged_rmse_px: 1.5
  max_samples: 16000
  appearance_stages: 0
  fine_stages: 0
  fine_step: 1
# three view models by yaw: centres (deg; left, frontal, right), half width of each view's training range (deg), iterations after which only one view goes on (0: the kept views all go to the end) and which (score: the best-scoring one; yaw: the one whose centre is nearest the yaw the best-scoring one estimates); initial shape: box (the view's mean placed in the box) or learnt (least squares from the box's aspect ratio to the view's training parameters); keep: views fitted per face, those nearest the yaw a ridge regressor (weight yaw_ridge) estimates from the canvas HOG pooled over yaw_pool_px squares (0: all); combine: best (the best-scoring fit) or average (the fits' parameters weighted by softmax(score / temperature)); single_within_deg: a face whose estimated yaw is this near a view's centre is fitted with that view only; roll: a ridge (weight roll_ridge, same pooled HOG) estimates the face's roll from the box's canvas, learnt on each face and roll_copies copies rotated by up to roll_range_deg, and beyond roll_min_deg the canvas is rotated by it before fitting
views:
  yaw_deg:
  - -30.0
  - 0.0
  - 30.0
  half_width_deg: 25.0
  select_after: 0
  select: score
  init: learnt
  keep: 2
  combine: average
  temperature: 2.0
  yaw_pool_px: 8
  yaw_ridge: 0.1
  single_within_deg: 5.0
  roll_min_deg: 8.0
  roll_ridge: 0.3
  roll_copies: 2
  roll_range_deg: 40.0
# RLMS baseline: mean-shift kernel width per iteration (reference px), shape-prior weight (px^2); kernel widths (px) and shape-prior weight (px^2) of RLMS iterations over all modes that polish a DRMF fit ([]: none)
rlms:
  sigmas_px:
  - 6.0
  - 4.0
  - 3.0
  - 2.0
  - 2.0
  reg: 5.0
  polish_sigmas_px:
  - 2.0
  polish_reg: 2.0
# free-landmark refinement after the polish (SDM-like, linear): stages, whitened PCA components per landmark of the HOG descriptors at the points, weight of the standardised shape inputs, ridge weights to choose from on held-out images (relative to the mean eigenvalue), DRMF fits per training face (and mirror) it learns from and the relative sd of their box jitter (their errors should be those of the fits it refines: tight and detector boxes); every stage learns also from augment copies of each fit moved by augment_scale times another fit's error (in-sample fits err less than fits of new faces); then aligned_stages more stages in a finer canvas aligned to the refined points (face size and canvas side px, HOG cell px); aligned_mirror: that canvas is placed by a mirror-symmetric template and every aligned stage moves the points by the mean of its move and the move it reads in the mirrored canvas (learnt from both)
refine:
  n_stages: 1
  components: 24
  shape_weight: 10.0
  alphas:
  - 0.1
  - 0.2
  - 0.5
  - 1.0
  - 2.0
  n_fits: 2
  jitter: 0.03
  aligned_stages: 2
  aligned_face_size: 150.0
  aligned_canvas: 190
  aligned_cell: 4
  augment: 2
  augment_scale: 0.7
  aligned_mirror: true
# fit and store the face detector (OpenCV Haar + learnt box map) on at most max_fit_images training images
detector:
  enabled: true
  max_fit_images: 400
