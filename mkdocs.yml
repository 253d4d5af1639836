# The frog docs site: `make docs` builds it in strict mode into out/site/ (tests/test_docs.py
# builds it too, so a broken link or a page missing from the nav fails the tests).
site_name: frog
site_description: The perception stack of a guide robot — stereo, ground, pedestrians with
  orientation, faces, head pose
docs_dir: docs
site_dir: out/site
strict: true
use_directory_urls: false
exclude_docs: |
  make_images.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

theme:
  name: material
  font: false          # no web fonts: the site reads offline (on the robot)
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: green

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

nav:
  - Home: index.md
  - The main job:
      - frog run: run.md
      - Where frog run stands: run-status.md
      - frog synth: synth.md
  - Stereo:
      - frog calibrate: calibrate.md
      - frog rectify: rectify.md
      - frog disparity: disparity.md
      - frog ground-plane: ground-plane.md
  - People and faces:
      - Orientation experts (train-experts, classify): experts.md
      - Faces (train-drmf, fit): faces.md
      - Head pose (train-headpose, headpose): headpose.md
  - Evaluation and files:
      - frog eval: eval.md
      - frog info: info.md
      - File formats: formats.md
  - Inside:
      - What is learnt and why: learnt.md
      - Measurements: measurements.md
      - Code layout: layout.md
