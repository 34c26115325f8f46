# python recipes/esr_o2o.py [env=<pair>] [algo=<method>] [scale=tiny|demo|small|medium|paper] [dataset=<source>] [key=value ...]
# python recipes/esr_o2o.py -m experiment=<grid> [hydra/launcher=local|slurm]
# Offline pre-training on M_i's dataset, then online fine-tuning on M_j.
defaults:
  - esr_o2o_schema              # the typed schema (torchrl_esr.config.schema): unknown keys, wrong types and choices stop the run
  - env: reacher
  - algo: esr
  - dataset: project
  - scale: demo
  - _self_
  - optional experiment: null   # a grid (recipes/config/experiment/); run it with -m
  - override hydra/job_logging: stdout

seed: 0
device: cpu            # cpu, cuda (cuda:N) or auto: where the learner trains (the envs stay on the CPU)
compile: false         # torch.compile the update, both phases: pays for runs of thousands of updates (docs/speed.md)
progress: true         # tqdm bars
run_dir: runs/${env.name}/${algo.name}/seed${seed}-${now:%Y%m%d-%H%M%S}   # single runs; grids use the sweep folder
pretrained_normalization: dataset  # dataset: the pre-training must come from this dataset | saved: use its saved statistics
experiment_name: adhoc # a grid's folder under multirun/ (each experiment config names its own)
# resume, pretrained, shared_pretraining, threads and logger.extra/group/kwargs keep the schema's defaults
# (torchrl_esr/config/schema.py; --help lists every setting with its value and doc)
logger:                # CSV metrics are always written under run_dir/logs
  project: torchrl_esr # W&B project

hydra:
  run:
    dir: .             # Hydra makes no folder: the run makes run_dir itself, and a start that fails leaves none behind
  sweep:
    dir: multirun/${experiment_name}   # no timestamp: a requeued or repeated grid finds its folders again
    subdir: ${hydra.job.override_dirname}  # replaced in every grid by grid_launch: named by the swept keys only
  callbacks:
    grid_launch:       # a point's folder named by the keys the sweep varies; SLURM jobs lost without a result fail
      _target_: torchrl_esr.grid_launch.GridLaunch
  job:
    chdir: false
    config:
      override_dirname:  # Hydra's folder names, kept by grids started before grid_launch (benchmarks/results)
        kv_sep: "="
        item_sep: ","
        exclude_keys: [resume, progress, threads, experiment, experiment_name, logger.extra, logger.kwargs, dataset.root, shared_pretraining]
  output_subdir: null  # the run writes its own config.yaml and overrides.yaml, never over another run's
