"""End-to-end jobs that chain io, geometry, features and models."""
