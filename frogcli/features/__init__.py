"""Image features: HOG on person windows, dense HOG maps for face patch experts."""
