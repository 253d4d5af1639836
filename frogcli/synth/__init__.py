"""Synthetic data generators (images seen through known cameras) for tests and demos."""
