# AWAC (Nair et al., 2020): advantage-weighted actor, SAC-style twin-Q TD critic (ESR_SPEC section 5).
name: awac
awac_lambda: 0.1         # ESR_SPEC / CORL AntMaze
max_weight: 100.0        # clamp of exp(A / lambda); CORL exp_adv_max
lr: 3.0e-4               # CORL
tau: 0.005               # CORL
gamma: 0.99
