"""Image features: dense HOG maps."""
