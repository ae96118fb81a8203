# Payload and incline randomization: a payload of U(0, 1) kg on the waist and a floor incline of U(-6, 6) degrees
# per episode added to the walking task's randomization (docs/ROBUSTNESS.md, "What it shows"). An attempt at the
# robustness suite's slope and payload cells, kept so it can be rerun; not the shipped task. Its figures were
# measured on the walking task's earlier recipe, which the values below restore over configs/walk.yaml: 2M steps of
# 20-s episodes with two pushes of U(0, 2.5) N·s, no recovery trials, no power or pace penalty, a 0.3-rad hip bound,
# a 0.15-m/s tracking width and 2,048 samples per update on 16 envs (10 epochs of minibatches of 512).
base: walk.yaml                 # what follows replaces walk.yaml's values
n_envs: 16
vec_env: dummy                  # the batch has neither a payload nor an incline
timesteps: 2000000
env:
  episode_duration: 20.0
  task:
    action: {bound: [0.3, 0.3, 0.3]}            # rad at |a| = 1 (hip, knee, ankle)
    reward: {tracking_sigma: 0.15, pace: 0.0, power: 0.0}
    randomization:
      payload: {low: 0.0, high: 1.0}            # kg, a point mass on the waist (the robot is 3.9 kg)
      incline: {low: -6.0, high: 6.0}           # degrees, the floor's slope (+ uphill): gravity tilted
      push: {per_episode: 2, impulse: {low: 0.0, high: 2.5}}   # N·s on the waist, ± x
    recovery: null
hyper:
  batch_size: 512
  ppo: {n_steps: 128, n_epochs: 10, target_kl: null}
eval_freq: 50000
eval_episodes: 5                # one env after the other: fewer validation episodes than a batch runs at once
