# NAF hyperparameters for rl-zoo3 (`python -m rl_zoo3.train --algo naf --env ENV --gym-packages sb3_skilltree`
# once NAF is registered in rl-zoo3's ALGOS; `benchmarks/naf_learning.py` reads this file directly).
# Pendulum-v1: tuned on a 2-core CPU (noise type, NAF-P, shared vs separate heads, batch norm; 2 seeds), then
# measured on 3 seeds: mean -169.5 at 15k steps (docs/naf.md). HalfCheetah-v5 without batch norm (the default block)
# gave a mean of 431 (seeds 1729, 325, -761) at 100k steps; lr 3e-4 / 1e-4, separate heads, n-step returns, NAF-P,
# tau 0.001, batch 512 were not better on seed 0; n_critics=2 (clipped double-V) gave 818 (1311, 1865, -721).

Pendulum-v1:
  n_timesteps: 15000
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  learning_rate: !!float 1e-3
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[200, 200])"

# Any other continuous-control env (rl-zoo3 and sb3_skilltree.hyperparams fall back to it), and the block the
# courses and HalfCheetah-v5 build on.
default: &cheetah-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  gamma: 0.99
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  learning_rate: !!float 1e-3
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"

# Batch normalisation (input and hidden layers), DDPG's [400, 300], two updates per env step (the paper's I = 2)
# and rewards scaled by 0.1 for the learner (evaluation returns stay unscaled: rl-zoo3 wraps outside Monitor):
# 4396 at 100k steps on seeds 0-2 (DDPG 4655; 3882 over seeds 0-4), ahead of DDPG from 20k to 90k; unscaled
# 4207, with I = 1 3716, batch norm at [256, 256] 3065, without it 431 (docs/naf.md). Rounds 6-10 there change
# one value each from the unscaled setting (tau, noise scale and type, n_critics, lr both ways, separate heads,
# Huber loss, learning_starts, batch, max_grad_norm), none better; rounds 11-12 try scales 0.3, 0.1, 0.05, 0.03.
# Rounds 13-14 (from this entry): gradient_steps 3 gave 1896 (seeds -595, 5293, 990: mu saturated at the bounds), and
# with mu_regularization 1e-3 2475 (3556, 4464, -597: slower, and seed 2 saturated too), 1e-4 saturated on seed 1;
# 1e-3 with this entry's I = 2 gave 3462 on seed 0 (4666 without).
# Round 15: gradient_steps 3 with the penalty on the tail only (mu_regularization 1.0, mu_regularization_threshold
# 0.96) gave 2427 (3785, -591, 4088: seeds 0 and 2 stayed off the bounds, seed 1 saturated); round 16 adds
# max_log_diag=2.0 to policy_kwargs: 4154 (3792, 4488, 4182; no saturation). Round 17 from this entry: n_steps 3 gave
# 3414 (1786, 4955, 3500), with round 16's penalty and max_log_diag 3975; layer_norm and use_target_network=False
# were behind on seed 0 when stopped. Round 18: on a newer VM this entry gave 4214 (3358, 4963, 4320); Adam beta1 0.5,
# lin_1e-3 and noise_std 0.2 were behind on seed 0; net_arch [512, 512] saturated on seeds 1 and 2 (seed 0 3431), and
# with round 16's penalty and max_log_diag gave 4255 and -216 (a dip from 70k) on seeds 1 and 2. Round 19: DDPG rerun
# on that VM gave 3840 (3452, 4083, 3986), below this entry there; policy_kwargs mu_squash "clip" with mu_regularization
# 1.0 from 0.9 gave 2665 (2784, 4088, 1123), gamma 0.98 3422 on seed 0. Round 20: batch_norm "renorm" led this entry
# from 40k to 90k on that VM, then seed 1 collapsed at 100k: 2630 (4440, -335, 3783); with round 16's stabilisers 3857
# (2141, 4529, 4902), no saturation but slower.
# The courses keep the block above: their experiments in docs/results.md ran with it, and NAF with batch norm
# flipped in every episode on CheetahWalk-v0 with terminate_when_flipped (80k steps, docs/results.md).
HalfCheetah-v5:
  <<: *cheetah-defaults
  gradient_steps: 2
  policy_kwargs: "dict(net_arch=[400, 300], batch_norm=True)"
  env_wrapper:
    - sb3_skilltree.wrappers.ScaleReward:
        scale: 0.1

SkillTree/CheetahWalk-v0:
  <<: *cheetah-defaults

SkillTree/CheetahBox-v0:
  <<: *cheetah-defaults

SkillTree/CheetahSlope-v0:
  <<: *cheetah-defaults

SkillTree/CheetahSlopeRunUp-v0:
  <<: *cheetah-defaults

SkillTree/CheetahSteps-v0:
  <<: *cheetah-defaults
