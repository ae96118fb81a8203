# The walking task (biped/BipedCommandWalk-v0, docs/rl.md "The walking task"): walk at a commanded speed with the
# hybrid controller of the paper's §VI, the spline gait plus a learned residual, and survive pushes. This command,
# from scratch, trains models/walk.zip (seed 0): `biped train --config configs/walk.yaml --seed 0`.
# Not the paper's setup (that is configs/ddpg_paper.yaml, kept as it was): every value here is our choice.
algo: ppo
backend: sbx
n_envs: 128                   # 128 x 64 steps = 8,192 samples per update, in 4 minibatches of 2,048
vec_env: batch                # the envs as one MuJoCo batch on every core (biped.envs.walk_batch)
timesteps: 6000000
seed: 0
env:
  mount: planar
  friction_low: 0.5
  friction_high: 1.0
  episode_duration: 10.0        # one push per walk, tried again from just before it (recovery, below)
  task:
    command: {low: 0.0, high: 0.5, levels: 11}     # m/s, one reference gait per level; 0.23 = configs/gait.yaml
    fast_gait: {speed: 0.5, stride_ratio: 0.9375, hip_height_ratio: 0.875, double_support_fraction: 0.1, start_duration: 1.5}
    action: {mode: residual, bound: [0.5, 0.3, 0.3], timing: 0.5}   # rad at |a| = 1 (hip, knee, ankle); clock pace ±50 %
    observation: [joint_pos, joint_vel, imu_quat, imu_gyro, imu_accel, foot_touch, prev_action, command, clock,
                  gait_ref]
    reward: {tracking: 1.0, tracking_sigma: 0.1, alive: 0.5, lateral: 10.0, vertical: 2.0, orientation: 2.0,
             pitch: 1.0, roll: 1.0, yaw: 1.0, vertical_accel: 0.005, control: 0.02, action_rate: 0.02,
             pace: 10.0, power: 0.06}     # pace: per (clock rate - 1)^2; power: per W of |torque x joint speed|
    randomization:
      mass_scale: {low: 0.9, high: 1.1}         # x each link's mass and inertia
      motor_strength: {low: 0.85, high: 1.15}   # x each servo's torque
      latency: {low: 0.0, high: 0.02}           # s, up to one control step
      noise: {joint_pos: 0.005, joint_vel: 0.1, imu_quat: 0.01, imu_gyro: 0.05, imu_accel: 0.3}
      push: {per_episode: 1, impulse: {low: 1.0, high: 2.5}, duration: 0.1}   # N·s on the waist, ± x
    recovery: {trials: 2, after_s: 2.5}   # each push tried twice more from the pre-push state; s after each push
    reset_noise: 0.02
hyper:
  learning_rate: 0.0003
  gamma: 0.99
  batch_size: 2048               # PPO minibatch
  net_arch: [256, 256]
  activation: tanh
  ppo: {n_steps: 64, n_epochs: 5, gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0, vf_coef: 0.5,
        max_grad_norm: 1.0, log_std_init: -2.0, target_kl: 0.02}
checkpoint_freq: 100000
keep_buffers: 1
eval_freq: 100000
eval_episodes: 64               # validation episodes, one batch (env i from eval_seed + i)
eval_seed: 1000000
torch_threads: 1
