# A grid on a SLURM cluster: one array job, one task per grid point (submitit).
#   python recipes/esr_o2o.py -m experiment=paper_dmc hydra/launcher=slurm hydra.launcher.partition=<name>
# Every setting below can be overridden the same way (hydra.launcher.<key>=<value>).
# Preempted (SIGUSR2, SIGTERM) jobs checkpoint and are requeued; a job lost without a result (its step
# killed, a node lost) fails its point once the others ended, and the same command resumes it: docs/grids.md.
# Tested on a single-node cluster: bash .ci/slurm/cluster.sh start && make test-slurm
defaults:
  - submitit_slurm

partition: null          # SLURM partition (null: the cluster's default)
timeout_min: 1440        # wall-clock limit per job; a job that reaches it checkpoints and is requeued
cpus_per_task: 4         # also the job's intra-op threads (threads=null reads SLURM_CPUS_PER_TASK)
gpus_per_node: 0         # the default device=cpu; a GPU grid: hydra.launcher.gpus_per_node=1 device=cuda
mem_gb: 16
array_parallelism: 64    # grid points running at once
max_num_timeout: 20      # requeues after a time limit or a preemption before the job gives up
signal_delay_s: 120      # SIGUSR2 this long before the limit: the run checkpoints and submitit requeues it
