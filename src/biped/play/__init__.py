"""``biped play``: the walking task driven live. :mod:`biped.play.live` is the loop (stepping at the wall clock's
pace, speed commands, pushes, pause, reset, falls) without any window; :mod:`biped.play.viewer` shows it in MuJoCo's
interactive viewer and turns its keys into the loop's actions."""
