# Residual PPO on the PFTC in rl_zoo3's own format: the agent's correction is bounded to
# +-10 % of the torque limits around the PFTC's torque (the PFTC runs at the env's 1 kHz
# inside the wrapper, with the shipped parameters), held for 10 env steps (100 Hz), as
# the `ExoFault-v0-residual` entry of ../ppo.yml.
#   python -m rl_zoo3.train --algo ppo --env ExoFault-v0 --gym-packages exo_gym \
#     --conf-file baselines/hyperparams/rl_zoo3/ppo_residual.yml
ExoFault-v0:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 1
  env_wrapper:
    - exo_gym.rl.wrappers.ResidualController:
        fraction: 0.1
        controller: pftc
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.0, ortho_init=True)"
