# python recipes/esr_o2o.py [env=<pair>] [algo=<method>] [scale=demo|small|paper] [dataset=<source>] [key=value ...]
# Offline pre-training on M_i's dataset, then online fine-tuning on M_j.
defaults:
  - env: reacher
  - algo: esr
  - dataset: project
  - scale: demo
  - _self_

seed: 0
device: cpu
threads: null          # intra-op threads; null = PyTorch's default
compile: false         # torch.compile the gradient step
progress: true         # tqdm bars
run_dir: runs/${env.name}/${algo.name}/seed${seed}-${now:%Y%m%d-%H%M%S}
resume: false          # continue the run in run_dir from its last checkpoint
pretrained: null       # path to a pretrained.pt: skip offline pre-training
logger:                # CSV metrics are always written under run_dir/logs
  extra: null          # also log to: tensorboard | wandb
  kwargs: {}           # passed to that logger (e.g. wandb_kwargs)

hydra:
  run:
    dir: ${run_dir}
  job:
    chdir: false
  output_subdir: .hydra
