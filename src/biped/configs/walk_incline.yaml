# Payload and incline randomization: configs/walk.yaml's task and budget, with a payload of U(0, 1) kg on the waist
# and a floor incline of U(-6, 6) degrees per episode added to its randomization (docs/RESULTS.md, "What it does not
# do"). An attempt at the robustness suite's slope and payload cells, kept so it can be rerun; not the shipped task.
base: walk.yaml                 # what follows replaces walk.yaml's values
vec_env: dummy
env:
  task:
    randomization:
      payload: {low: 0.0, high: 1.0}            # kg, a point mass on the waist (the robot is 3.9 kg)
      incline: {low: -6.0, high: 6.0}           # degrees, the floor's slope (+ uphill): gravity tilted
eval_episodes: 5
