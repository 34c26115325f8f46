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
      seed: range(3,8)
      algo: esr_pex,esr_pex_copy,esr_pex_reinit,esr_pex_warmup,pex,wsrl
      env: reacher,reacher_tl_tr,reacher_bl_br,reacher_tr_tl,reacher_br_tr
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
    - hydra.sweep.subdir=${grid_point_dir:'seed','algo','env'}
    task:
    - experiment=expansion_screen_reacher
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
    cwd: /work/grid46
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/grid46/recipes/config
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: expansion_screen_reacher
      scale: small
      dataset: project
      algo: pex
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
  name: pex
  agent: null
  finetune_data: symmetric
  random_frames: null
  lr: 0.0003
  tau: 0.005
  gamma: 0.99
  expectile: ${.per_hparams.${env.hparams}.expectile}
  temperature: ${.per_hparams.${env.hparams}.temperature}
  per_hparams:
    locomotion:
      expectile: 0.7
      temperature: 10.0
    antmaze:
      expectile: 0.9
      temperature: 10.0
  inv_temperature: 10.0
dataset:
  kind: project
  namespace: esr-small
  level: medium-replay
  source: null
  root: null
  collect_if_missing: true
  collect_frames: 20000
  collect_seed: 0
  drop_invalid: false
  collect:
    td3:
      hidden: 256
      batch_size: 256
      init_random_frames: 4000
      frames_per_batch: 1000
      lr: 0.0003
network:
  num_members: 6
  sf_cells:
  - 128
  - 128
  head_cells:
  - 128
  actor_cells:
  - 128
  - 128
  critic_cells:
  - 128
  - 128
pretrain:
  steps: 4000
  batch_size: 256
  eval_every: 2000
  log_every: 200
  checkpoint_every: 2000
finetune:
  data: auto
  frames: 8000
  frames_per_batch: 500
  segment_episodes: 2
  utd_ratio: 1.0
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 1000
eval:
  episodes: 5
logger:
  extra: null
  project: torchrl_esr
  group: null
  kwargs: {}
scale_name: small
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
experiment_name: expansion_screen_reacher
