# Push fine-tuning: the shipped walking policy (models/walk.zip) fine-tuned on 8-s episodes with one push of 1-3 N·s
# each (docs/rl.md "Push recovery"), on the shipped policy's own task: configs/walk.yaml with the 0.5-rad hip bound
# and the clock-pace penalty it was trained with.
base: walk.yaml                 # what follows replaces walk.yaml's values
init_from: walk.zip
timesteps: 3000000
env:
  episode_duration: 8.0           # short episodes, one push each: more pushes per hour of training
  task:
    action: {bound: [0.5, 0.3, 0.3]}   # rad at |a| = 1 (hip, knee, ankle)
    reward: {pace: 10.0}
    randomization:
      push: {per_episode: 1, impulse: {low: 1.0, high: 3.0}}   # N·s on the waist, ± x
hyper:
  learning_rate: 0.0001
