# Defaults of `frog train-experts` (override with --config FILE or --set section.key=value).
data:
  root: ''                    # '' = $FROG_SHARED_DATA/peds, else ../shared/data/peds
  inria: inria-pos            # 96x160 INRIA crops (64x128 window + 16 px border)
  viper: viper-orientation    # tight 48x128 crops + labels.csv (orientation_deg)
  negatives: negatives        # person-free images (grey ones read as three equal channels)
  extra_negatives: []         # more negative sources, each split by image and reported alone; skipped when absent:
                              # folders of person-free images, or MOTChallenge sequences (their frames' strips
                              # outside every gt box); configs/experts-streets.yaml names Daimler and TUD-Campus
  frame_dilation: 0.25        # gt boxes widened by this share of their width on each side
  frame_min_width: 48         # strips narrower than this (px) are left out
  street_negatives: 0         # generated person-free streets (fronts, crates, posts, bins, pillars, signs), 640x480
  inria_orientation: default  # orientations of INRIA crops: default (our annotation, in the package) | a CSV file,orientation_deg | '' (none)
split:                        # by source image / person / negative image, never mixed
  val_fraction: 0.2           # validation people (reported only)
  calib_fraction: 0.15        # held-out people for the Platt scalings
  neg_val_fraction: 0.25      # validation negative images
  neg_calib_fraction: 0.15    # calibration negative images
  val_negatives: 50000        # random validation windows (FPPW denominator)
  seed: 0
window:                       # the window convention, stored in the artefact
  width: 48
  height: 96
  person_fraction: 0.75       # person height / window height (INRIA 64x128)
  aspect_tolerance: 0.08      # |w/h - 1/2| <= 1/2 * this counts as 1:2
hog:                          # OpenCV HOGDescriptor on the window (Daimler layout: 1980 dims)
  block: 16
  stride: 8
  cell: 8
  nbins: 9
train:
  C: 0.1                      # LinearSVC regularisation
  random_negatives: 12000     # random multi-scale background windows
  max_rounds: 4               # bootstrapping rounds at most ...
  min_fp_drop: 0.1            # ... stopping when the mined false positives fall by less
  mine_threshold: -1.0        # SVM margin of a hard negative
  max_per_image: 300          # hard negatives per image and round (a cap; 100 with the ~460 images of experts-streets.yaml)
  stride: 8                   # dense scan step (px) ...
  scale_step: 1.2             # ... and pyramid factor
  diagonals: drop             # 45/135/225/315 people: drop | both (positives of both neighbours)
  others_weight: 1.0          # people facing >= 90 deg away: negatives of an expert, this weight
  shared_term: true           # a 5th SVM, all people (INRIA too) vs background, in P(person)
  orientation_term: true      # four jointly trained linear orientation experts (multinomial)
  orientation_signed: true    # ... on HOG + signed HOG (18 bins over 0..360 deg)
  orientation_head: true      # ... + the head's HOG and its colour (skin, Lab)
  orientation_colour_weight: 10.0  # scale of the head colour block
  orientation_detail: 2       # the head blocks read the input window at 2x the model size (1: the 48x96 window)
  orientation_classes: 8      # 8 sectors of 45 deg (a diagonal's probability split on both experts) | 4
  orientation_map: chi2       # linear on the features | on their additive chi2 map
  orientation_map_steps: 3    # frequencies of the chi2 map (output 2 * steps - 1 times the dims)
  orientation_C: 0.3
  orientation_temperature_folds: 3  # temperature of the posteriors (and the learned weight), fitted by 3 folds (by person) for orientation_objective (< 2: none)
  orientation_with_calib: true  # the term also learns from the calibration people (it is not calibrated on them)
  orientation_objective: error # what the folds fit the temperature (and the learned weight) for: error (MAE of the ML orientation) | likelihood (of the pdf)
  orientation_learned: true   # a 2nd term on learned features: k-means dictionary of colour patches (Coates et al. 2011)
  orientation_learned_centroids: 256
  orientation_learned_patch: 6        # patch side (px)
  orientation_learned_width: 64       # each box read at this width (height 2x)
  orientation_learned_boxes:          # parts of the detail window (x0, y0, x1, y1 fractions), a dictionary + logistic each
  - [0.219, 0.125, 0.781, 0.875]      # the person (where a padded VIPeR crop has pixels)
  - [0.1667, 0.0833, 0.8333, 0.75]    # the upper body, head to hips
  orientation_learned_grids:          # pooling grids (rows, cols) of the codes
  - [4, 8]
  - [8, 4]
  orientation_learned_samples: 200000 # patches drawn to learn the dictionary
  orientation_learned_C: 0.03
  shift_copies: 1             # shift augmentation: extra copies of every person ...
  shift_px: 2                 # ... moved up to +-2 px in x, +-4 px in y
  max_iter: 3000
composite:                    # orientation people pasted (soft person mask) onto colour person-free images of their part
  copies: 0                   # pasted copies of every labelled tight crop, for the orientation term only
  scale_jitter: 0.08          # person height x (1 +- this) ...
  shift_jitter: 0.04          # ... centre moved by up to this share of the window
  val_copies: 1               # pasted validation people (composite_orientation_* of the validation)
calibration:                  # Platt scalings on held-out people and images
  random_negatives: 10000
  mine_threshold: -1.0        # hard calibration negatives added at this margin
  C: 1.0
  balanced: true              # orientations weighted equally in the mixture-weight fit
  diagonals: drop             # diagonal people: drop | soft (targets 1/2, 1/2 of both neighbours)
  weights: term               # mixture weights: term (its posteriors) | experts (Platt of SVM scores)
sigma_deg: 45.0               # wrapped Gaussian width of each expert in the pdf
seed: 0
