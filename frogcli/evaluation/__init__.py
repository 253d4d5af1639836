"""Evaluation: metrics, curves and the dataset kinds of ``frog eval``."""
