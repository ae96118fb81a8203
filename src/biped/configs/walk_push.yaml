# Push fine-tuning: the shipped walking policy (models/walk.zip) fine-tuned on 8-s episodes with one push of 1-3 N·s
# each (docs/rl.md "Push recovery"), on the shipped policy's own task: configs/walk.yaml with the 0.5-rad hip bound
# and the clock-pace penalty it was trained with.
init_from: walk.zip
algo: ppo
backend: sbx
n_envs: 16
vec_env: batch                # the envs as one MuJoCo batch on every core (biped.envs.walk_batch)
timesteps: 3000000
seed: 0
env:
  mount: planar
  friction_low: 0.5
  friction_high: 1.0
  episode_duration: 8.0           # short episodes, one push each: more pushes per hour of training
  task:
    command: {low: 0.0, high: 0.5, levels: 11}     # m/s, one reference gait per level; 0.23 = configs/gait.yaml
    fast_gait: {speed: 0.5, period: 1.2, hip_height_ratio: 0.875, double_support_fraction: 0.1, start_duration: 1.5}
    action: {mode: residual, bound: [0.5, 0.3, 0.3], timing: 0.5}   # rad at |a| = 1 (hip, knee, ankle); clock pace ±50 %
    observation: [joint_pos, joint_vel, imu_quat, imu_gyro, imu_accel, foot_touch, prev_action, command, clock,
                  gait_ref]
    reward: {tracking: 1.0, tracking_sigma: 0.15, alive: 0.5, lateral: 10.0, vertical: 2.0, orientation: 2.0,
             pitch: 1.0, roll: 1.0, yaw: 1.0, vertical_accel: 0.005, control: 0.02, action_rate: 0.02,
             pace: 10.0}
    randomization:
      mass_scale: {low: 0.9, high: 1.1}         # x each link's mass and inertia
      motor_strength: {low: 0.85, high: 1.15}   # x each servo's torque
      latency: {low: 0.0, high: 0.02}           # s, up to one control step
      noise: {joint_pos: 0.005, joint_vel: 0.1, imu_quat: 0.01, imu_gyro: 0.05, imu_accel: 0.3}
      push: {per_episode: 1, impulse: {low: 1.0, high: 3.0}, duration: 0.1}   # N·s on the waist, ± x
    reset_noise: 0.02
hyper:
  learning_rate: 0.0001
  gamma: 0.99
  batch_size: 512                # PPO minibatch
  net_arch: [256, 256]
  activation: tanh
  ppo: {n_steps: 128, n_epochs: 10, gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0, vf_coef: 0.5,
        max_grad_norm: 1.0, log_std_init: -2.0}
checkpoint_freq: 100000
keep_buffers: 1
eval_freq: 50000
eval_episodes: 16               # validation episodes, one batch (env i from eval_seed + i)
eval_seed: 1000000
torch_threads: 1
