# WSRL (Zhou et al., ICLR 2025, "Efficient Online RL Fine-Tuning Need Not Retain Offline Data";
# docs/method.md section 5): Cal-QL pre-training on an ensemble of LayerNorm critics (its --use_redq),
# a warm-up of the pre-trained policy, then online-only SAC on the same networks, the TD target the min
# of 2 sampled members of 10 (the project's RLPD ensemble), critic_updates critic steps per actor step.
# Sources per row: docs/settings.md.
defaults:
  - calql
  - /algo_wsrl_schema@_here_  # after calql: it extends cql's schema
  - _self_
name: wsrl
num_members: 10          # WSRL wsrl_config.py / ensemble_config.py: critic_ensemble_size 10
subsample: 2             # WSRL: critic_subsample_size 2
num_random: 2            # adapted (WSRL, CORL: 10): at 10, Cal-QL's term makes an update 18-34x ESR's (docs/settings.md)
critic_updates: 4        # WSRL launch scripts: --utd 4 (critic steps per env step; the actor 1)
alpha_init: 1.0          # WSRL sac_config.py: temperature_init 1.0
finetune_data: online    # no offline data retained online (WSRL's point)
warmup_frames: ${.warmup_per_scale.${scale_name}}
warmup_per_scale: {tiny: 250, demo: 1000, small: 1000, medium: 5000, paper: 5000}  # WSRL --warmup_steps 5000; esr_pex_warmup's
