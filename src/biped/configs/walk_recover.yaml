# Push-recovery training (biped/BipedPushRecovery-v0, docs/rl.md "Push recovery"): the shipped walking policy
# (models/walk.zip) fine-tuned on its own task, with each walk's push tried four times from the state just before
# it, each trial 2.5 s long: about half the training steps follow a push of 1.5-2.5 N·s, where the walking task
# spends a few per cent of them after a push that strong. Everything else is configs/walk_push.yaml's (the shipped
# policy's 0.5-rad hip bound and clock-pace penalty).
base: walk_push.yaml            # what follows replaces walk_push.yaml's values
timesteps: 6000000
env:
  episode_duration: 10.0          # one push per walk, tried recovery.trials times
  task:
    randomization:
      push: {impulse: {low: 1.5, high: 2.5}}   # N·s on the waist, ± x
    recovery: {trials: 4, after_s: 2.5}   # pushes tried from each walk's pre-push state; s after each push
