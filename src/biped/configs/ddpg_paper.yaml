# The paper's DDPG (§IV-B1): actor and critic MLPs 256-128 ReLU, lr 1e-3 for both, gamma 0.99, replay buffer
# 100,000, batch 64, tau 0.001, Ornstein-Uhlenbeck exploration, 1M timesteps, friction U(0.5, 1.0),
# reward eq. (4) with Table III's weights. Not in the paper (our choices): OU sigma/theta, learning_starts,
# eight envs with one gradient step per transition (eight after each step of the eight: the paper's update-to-data
# ratio at 2.4-2.7 times the env steps/s of one env, docs/speed.md), checkpoint and evaluation cadence.
# backend: sbx (JAX) trains the same DDPG with these same hyperparameters (critic lr included) about twice as fast
# on CPU as sb3 (PyTorch, benchmarks/bench_train.py); `biped train --backend sb3` gives the PyTorch one.
algo: ddpg
backend: sbx
n_envs: 8
timesteps: 1000000
seed: 0
env:
  mount: planar
  action_mode: position
  friction_low: 0.5
  friction_high: 1.0
  episode_duration: 20.0
  reward: {forward: 100.0, lateral: 10.0, vertical: 50.0, orientation: 20.0, pitch: 1.0, roll: 1.0, yaw: 1.0,
           vertical_accel: 5.0, control: 0.005, healthy: 0.0}
hyper:
  learning_rate: 0.001
  gamma: 0.99
  buffer_size: 100000
  batch_size: 64
  tau: 0.001
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 1
  net_arch: [256, 128]
  activation: relu
  noise: {kind: ornstein_uhlenbeck, sigma: 0.2, theta: 0.15, dt: 0.01}
checkpoint_freq: 50000
keep_buffers: 2
eval_freq: 25000
eval_episodes: 5
eval_seed: 1000000
torch_threads: 1
