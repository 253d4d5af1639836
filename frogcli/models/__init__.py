"""Learned models: the 3-D point distribution model, HOG patch experts and DRMF."""
