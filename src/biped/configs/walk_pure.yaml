# The pure walking task (docs/rl.md "The pure walking task"): the policy's action is the six joint targets of the
# servos, nothing planned is added at run time. The spline gait is only a motion to imitate in the reward
# (reward.imitation) and the source of the clock and of the target speed; the observation is the onboard sensors,
# the command and the clock, as in the walking task.
algo: ppo
backend: sbx
n_envs: 16
vec_env: batch                # the envs as one MuJoCo batch on every core (biped.envs.walk_batch)
timesteps: 3500000              # PPO's, after the warm start's 200,000: the fast walk is learned last
seed: 0
env:
  mount: planar
  friction_low: 0.5
  friction_high: 1.0
  episode_duration: 10.0         # s: one push per walk, each tried again (recovery) from the state before it
  task:
    command: {low: 0.0, high: 0.5, levels: 6}      # m/s, one reference gait per level (0, 0.1, 0.23, 0.3, 0.4, 0.5);
    # 0.23 = configs/gait.yaml. Six levels, not eleven: the fast walk gets a sixth of the episodes (docs/pure.md)
    fast_gait: {speed: 0.5, stride_ratio: 0.625, hip_height_ratio: 0.875, double_support_fraction: 0.1, start_duration: 1.5}
    # 0.8-s steps at 0.5 m/s (0.4-m strides): replayed as targets, this reference walks there with no fall; with
    # 1.2-s steps (0.6-m strides) it falls (docs/pure.md)
    action: {mode: pure, bound: [1.2, 1.0, 1.2], ramp: true, feed_forward: 0.0}   # rad at |a| = 1 about the
    # standing pose (hip, knee, ankle); each new target reached along a ramp over the control step, no step for the
    # PID (docs/pure.md "How the targets drive the servos")
    observation: [joint_pos, joint_vel, imu_quat, imu_gyro, imu_accel, foot_touch, prev_action, command, clock]
    reward: {tracking: 3.0, tracking_sigma: 0.15, imitation: 2.0, imitation_sigma: 0.5, alive: 0.5, lateral: 10.0,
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
  learning_rate: 0.0001           # small steps: the first PPO updates must not undo the warm start (docs/pure.md);
  # with sbx it then adapts to keep each minibatch's KL divergence near ppo.target_kl
  gamma: 0.99
  batch_size: 512                # PPO minibatch
  net_arch: [128, 128]
  activation: tanh
  ppo: {n_steps: 512, n_epochs: 10, gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0, vf_coef: 0.5,
        max_grad_norm: 1.0, log_std_init: -3.0, target_kl: 0.01}
warm_start: {steps: 200000, noise: 0.05, epochs: 10, learning_rate: 0.001, batch_size: 512}
checkpoint_freq: 100000
keep_buffers: 1
eval_freq: 100000
eval_episodes: 64               # validation episodes, one batch (env i from eval_seed + i): the best model's choice
eval_seed: 1000000
torch_threads: 1
