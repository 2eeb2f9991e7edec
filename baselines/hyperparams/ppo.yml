# PPO hyperparameters for ExoFault-v0, read by baselines/train.py: one entry per env id or
# variant, plain values only (rl_zoo3 reads its own format: rl_zoo3/*.yml).
# Reserved keys (task and wrappers): n_timesteps (agent steps), policy, agent_hz, residual,
# normalize (VecNormalize), env_kwargs, suite, n_envs; all others are PPO arguments.
ExoFault-v0:
  n_timesteps: 100000
  policy: MlpPolicy
  agent_hz: 100
  residual: null
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -0.5
    ortho_init: true

# The agent adds a correction bounded to +-10 % of the torque limits to the PFTC's torque;
# the PFTC runs at the env's 1 kHz inside the wrapper. A small initial action spread keeps
# early exploration from throwing the PFTC off balance.
ExoFault-v0-residual:
  n_timesteps: 100000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: pftc}
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true

# The same residual agent around the sliding-mode controller (SMC) instead of the PFTC.
ExoFault-v0-residual-smc:
  n_timesteps: 100000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: smc}
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true

# The residual PFTC agent's recipe on the batched vector env (exo_gym.rl.make_sb3_vec_env):
# 18 copies, each of the tune suite's 9 scenarios twice, stepped together; about the same
# transitions per rollout as the single-env entries (18 x 114 = 2052 against 2048).
ExoFault-v0-residual-vec:
  n_timesteps: 100000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: pftc}
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 18
  vec_env: true
  n_steps: 114
  batch_size: 76
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true

# Pure PPO on the batched vector env: no controller underneath, 18 copies (each tune
# scenario twice), 114 agent steps per copy and rollout (2052 transitions). With its
# fault-aware twin below it is the fault-aware comparison: the two entries differ only in
# fault_features.
ExoFault-v0-vec:
  n_timesteps: 500000
  policy: MlpPolicy
  agent_hz: 100
  residual: null
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 18
  vec_env: true
  n_steps: 114
  batch_size: 76
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -0.5
    ortho_init: true

# ExoFault-v0-vec with the AFTC's fault estimate (7, scaled by the torque limits) and FDI
# flags (7) appended to the observation (exo_gym.rl.features; the shipped AFTC set,
# recorded in full in the run's config).
ExoFault-v0-vec-fault-aware:
  n_timesteps: 500000
  policy: MlpPolicy
  agent_hz: 100
  residual: null
  fault_features: true
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 18
  vec_env: true
  n_steps: 114
  batch_size: 76
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -0.5
    ortho_init: true

# Residual PPO agents on the batched vector env, as ExoFault-v0-residual-vec around the
# sliding-mode controller and around the AFTC (whose observer then runs inside the base
# controller; the agent's observation is the env's).
ExoFault-v0-residual-vec-smc:
  n_timesteps: 500000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: smc}
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 18
  vec_env: true
  n_steps: 114
  batch_size: 76
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true

ExoFault-v0-residual-vec-aftc:
  n_timesteps: 500000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: aftc}
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 18
  vec_env: true
  n_steps: 114
  batch_size: 76
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true
