# The paper's DDPG (configs/ddpg_paper.yaml's hyper-parameters: 256-128 ReLU networks, lr 1e-3, gamma 0.99, replay
# buffer 100,000, batch 64, tau 0.001, Ornstein-Uhlenbeck exploration, 1M steps) on the pure walking task of
# configs/walk_pure.yaml, from scratch: does the paper's algorithm walk once the task asks for walking?
# Not the paper's: 16 batched envs with 4 updates per 16 transitions (the paper: one per transition, 4 times the
# updates), and no warm start (it is PPO's; docs/pure.md).
base: walk_pure.yaml           # its task, envs, validation and checkpoints; what follows replaces walk_pure.yaml's
algo: ddpg
timesteps: 1000000
warm_start: null               # PPO's (docs/pure.md): the paper's DDPG learns from scratch
env:
  task:
    command: {levels: 11}        # the command levels, fast gait and tracking weight and width its figures in
    fast_gait: {stride_ratio: 0.9375}     # docs/pure.md were measured with
    reward: {tracking: 2.0, tracking_sigma: 0.1}
hyper:
  learning_rate: 0.001
  gamma: 0.99
  buffer_size: 100000
  batch_size: 64
  tau: 0.001
  learning_starts: 1000
  train_freq: 16
  gradient_steps: 4
  net_arch: [256, 128]
  activation: relu
  noise: {kind: ornstein_uhlenbeck, sigma: 0.2, theta: 0.15, dt: 0.01}
