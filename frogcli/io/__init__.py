"""Reading and writing files: images, stereo pairs, rigs, artefacts."""
