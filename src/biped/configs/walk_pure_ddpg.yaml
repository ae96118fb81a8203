# The paper's DDPG (configs/ddpg_paper.yaml's hyper-parameters: 256-128 ReLU networks, lr 1e-3, gamma 0.99, replay
# buffer 100,000, batch 64, tau 0.001, Ornstein-Uhlenbeck exploration, 1M steps) on the pure walking task of
# configs/walk_pure.yaml, from scratch: does the paper's algorithm walk once the task asks for walking?
# Not the paper's: 16 batched envs with 4 updates per 16 transitions (the paper: one per transition, 4 times the
# updates), and no warm start (it is PPO's; docs/pure.md).
algo: ddpg
backend: sbx
n_envs: 16
vec_env: batch
timesteps: 1000000
seed: 0
env:
  mount: planar
  friction_low: 0.5
  friction_high: 1.0
  episode_duration: 10.0         # s: one push per walk, each tried again (recovery) from the state before it
  task:
    command: {low: 0.0, high: 0.5, levels: 11}     # m/s, one reference gait per level; 0.23 = configs/gait.yaml
    fast_gait: {speed: 0.5, period: 1.2, hip_height_ratio: 0.875, double_support_fraction: 0.1, start_duration: 1.5}
    action: {mode: pure, bound: [1.2, 1.0, 1.2], ramp: true, feed_forward: 0.0}   # rad at |a| = 1 about the
    # standing pose (hip, knee, ankle); each new target reached along a ramp over the control step, no step for the
    # PID (docs/pure.md "How the targets drive the servos")
    observation: [joint_pos, joint_vel, imu_quat, imu_gyro, imu_accel, foot_touch, prev_action, command, clock]
    reward: {tracking: 2.0, tracking_sigma: 0.1, imitation: 2.0, imitation_sigma: 0.5, alive: 0.5, lateral: 10.0,
             vertical: 2.0, orientation: 2.0, pitch: 1.0, roll: 1.0, yaw: 1.0, vertical_accel: 0.005, control: 0.0,
             action_rate: 0.02, power: 0.06}
    randomization:
      mass_scale: {low: 0.9, high: 1.1}         # x each link's mass and inertia
      motor_strength: {low: 0.85, high: 1.15}   # x each servo's torque
      latency: {low: 0.0, high: 0.02}           # s, up to one control step
      noise: {joint_pos: 0.005, joint_vel: 0.1, imu_quat: 0.01, imu_gyro: 0.05, imu_accel: 0.3}
      push: {per_episode: 1, impulse: {low: 1.0, high: 2.5}, duration: 0.1}   # N·s on the waist, ± x
    recovery: {trials: 2, after_s: 2.5}          # each push tried twice more from the state before it (2.5-s trials)
    reset_noise: 0.02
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
checkpoint_freq: 100000
keep_buffers: 1
eval_freq: 100000
eval_episodes: 64               # validation episodes, one batch (env i from eval_seed + i)
eval_seed: 1000000
torch_threads: 1
