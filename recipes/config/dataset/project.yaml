# A dataset this project collects (recipes/collect_dataset.py): Minari id esr/<family>-<task>/<level>-v0.
kind: project
namespace: esr           # Minari namespace of project datasets; each scale sets its own (esr-demo, esr-small, esr-medium, esr)
level: medium-replay     # DMC: medium | medium-replay | expert | replay; Meta-World has one level, scripted
# source, root (null: the project id, $MINARI_DATASETS_PATH) and collect ({}) keep the schema's defaults
collect_if_missing: false  # collect when missing: one job of a grid collects, the others wait (a file lock)
collect_frames: 20000    # TD3 frames when collecting (UTDS used 2M)
collect_seed: 0          # seed of the collection run, the same for every run of a grid (not the run's seed)
drop_invalid: false      # drop NaN/Inf transitions with a warning instead of stopping
