# frog train-experts --config configs/experts-streets.yaml: the person term against road
# scenes, a campus and generated streets as well as the photos, and the orientation term on
# people pasted onto foreign backgrounds. Measured against the shipped experts (the defaults,
# configs/experts.yaml) on their validation splits and on the main job: it meets the issue-23
# window targets (miss at FPPW 1e-3 / 1e-2: photos 3.97 / 1.12 %, Daimler road scenes 1.12 /
# 0.62 %, TUD-Campus strips 1.12 / 0.25 %, generated streets 2.85 / 0.62 %), but VIPeR
# orientation falls from 14.9 to 17.2 deg and, in frog run, recall on generated sequences and
# on TUD-Campus falls (its posteriors sit lower: the pipeline's thresholds would need
# re-choosing), so it is not the default. Needs the Daimler negatives and TUD-Campus under
# ../shared/data.
data:
  extra_negatives:
  - negatives-daimler         # grey road scenes without pedestrians
  - ../peds-seq/tud-campus    # the frames' strips outside every widened gt box
  street_negatives: 24        # generated person-free streets
train:
  max_per_image: 100          # a cap: ~460 images of five sources, no texture dominates
composite:
  copies: 1                   # labelled crops also pasted onto person-free images (orientation term)
