# PPO on ExoFault-v0 in rl_zoo3's own format (its train script reads this file):
#   python -m rl_zoo3.train --algo ppo --env ExoFault-v0 --gym-packages exo_gym \
#     --conf-file baselines/hyperparams/rl_zoo3/ppo.yml
# The agent acts at 100 Hz on unit actions mapped to the torque limits, as the pure
# `ExoFault-v0` entry of ../ppo.yml; the zoo evaluates `policy_kwargs` as Python, the
# project's own files (../*.yml, baselines/train.py) hold plain values only. The env is
# `gym.make("ExoFault-v0")` (the `nominal` scenario; `--env-kwargs scenario:"'paper'"`
# for another), not the tune suite's randomisation: see docs/rl.md for when to use which.
ExoFault-v0:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 1
  env_wrapper:
    - exo_gym.rl.wrappers.NormalizedTorque
    - exo_gym.rl.wrappers.ActionHold:
        k: 10
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-0.5, ortho_init=True)"
