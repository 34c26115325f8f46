hydra:
  run:
    dir: .
  sweep:
    dir: multirun/${experiment_name}
    subdir: ${hydra.job.override_dirname}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 1
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      seed: range(5)
      algo: esr_pex,esr_pex_copy,esr_pex_reinit,esr_pex_warmup,wsrl
      env: walker_run_jump
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '%(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    grid_launch:
      _target_: torchrl_esr.grid_launch.GridLaunch
  output_subdir: null
  overrides:
    hydra:
    - hydra/launcher=local
    - hydra.launcher.n_jobs=1
    - hydra.mode=MULTIRUN
    - hydra.sweep.subdir=${grid_point_dir:'seed','algo'}
    task:
    - experiment=expansion_screen_walker
    - threads=1
  job:
    name: esr_o2o
    chdir: false
    override_dirname: ''
    id: ???
    num: ???
    config_name: esr_o2o
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - resume
        - progress
        - threads
        - experiment
        - experiment_name
        - logger.extra
        - logger.kwargs
        - dataset.root
        - shared_pretraining
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/grid46w
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/grid46w/recipes/config
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: expansion_screen_walker
      scale: medium
      dataset: project
      algo: esr
      env: reacher
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: stdout
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: local
      hydra/output: default
  verbose: false
env:
  name: reacher
  backup_entropy: true
  bc_coef: 0.0
  reward_shift: 0.0
  hparams: locomotion
algo:
  name: esr
  agent: esr
  finetune_data: null
  random_frames: null
  warmup_frames: null
  warmup_per_scale: null
  lr: 0.0003
  tau: 0.005
  gamma: 0.99
  num_members: ${network.num_members}
  ensemble: full
  head: mlp
  head_layers: null
  sf_layer_norm: true
  feature: observation
  target: independent
  next_features_for_q: target
  term_reduction: sum
  backup_entropy: ${env.backup_entropy}
  sr_grad_from_q: false
  bc_coef: ${env.bc_coef}
  alpha_init: 1.0
  fixed_alpha: false
  target_entropy: auto_half
  sequential_updates: false
  carry_optimizer_state: false
  reset_alpha: false
  reinit_actor: false
  reinit_qvalue: false
  optimism_beta: 0.0
  optimism_updates: null
  finetune_sr: false
  policy_expansion: null
  expansion_inv_temperature: null
dataset:
  kind: project
  namespace: esr-medium
  level: medium-replay
  source: null
  root: null
  collect_if_missing: true
  collect_frames: 100000
  collect_seed: 0
  drop_invalid: false
  collect:
    td3:
      hidden: 256
      batch_size: 256
      init_random_frames: 10000
      frames_per_batch: 1000
      lr: 0.0003
network:
  num_members: 6
  sf_cells:
  - 64
  - 64
  head_cells:
  - 64
  actor_cells:
  - 64
  - 64
  critic_cells:
  - 64
  - 64
pretrain:
  steps: 100000
  batch_size: 256
  eval_every: 5000
  log_every: 500
  checkpoint_every: 5000
finetune:
  data: auto
  frames: 50000
  frames_per_batch: 500
  segment_episodes: 2
  utd_ratio: 0.5
  random_frames: 0
  warmup_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 5000
eval:
  episodes: 5
logger:
  extra: null
  project: torchrl_esr
  group: null
  kwargs: {}
scale_name: medium
paper_budget: null
seed: 0
device: cpu
threads: 1
compile: false
progress: false
run_dir: runs/${env.name}/${algo.name}/seed${seed}-${now:%Y%m%d-%H%M%S}
resume: null
pretrained: null
pretrained_normalization: dataset
shared_pretraining: ${hydra:sweep.dir}/.pretrained
experiment_name: expansion_screen_walker
