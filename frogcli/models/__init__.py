"""Learned models: each with fit / predict (or fit / fitter) and to/from an HDF5 artefact."""
