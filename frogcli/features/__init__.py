"""Image features: HOG on person windows."""
