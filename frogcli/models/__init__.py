"""Learned models: each with fit / predict and to/from an HDF5 artefact."""
