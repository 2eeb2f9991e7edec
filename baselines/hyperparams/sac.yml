# SAC hyperparameters for ExoFault-v0, read by baselines/train.py: one entry per env id or
# variant, plain values only (rl_zoo3 reads its own format: rl_zoo3/*.yml).
# Reserved keys (task and wrappers): n_timesteps (agent steps), policy, agent_hz, residual,
# normalize (VecNormalize), env_kwargs, suite, n_envs; all others are SAC arguments.
ExoFault-v0:
  n_timesteps: 50000
  policy: MlpPolicy
  agent_hz: 100
  residual: null
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu

ExoFault-v0-residual:
  n_timesteps: 50000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: pftc}
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu
    log_std_init: -2.0

# Pure SAC on the batched vector env: 18 copies (each tune scenario twice); every vector
# step adds 18 transitions and takes gradient_steps updates (SB3: per env step of the
# VecEnv), so 2 updates per 18 transitions instead of one per transition on one env. The
# buffer holds every transition of a 5 M env-step budget (500 000 agent steps).
ExoFault-v0-vec:
  n_timesteps: 500000
  policy: MlpPolicy
  agent_hz: 100
  residual: null
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 18
  vec_env: true
  learning_rate: 3.0e-4
  buffer_size: 500000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: relu
