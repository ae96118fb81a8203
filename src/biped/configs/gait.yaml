# Default gait of the cubic-spline walk (docs/gait.md explains each value). Units: m, s, rad.
# stride_length and period are the paper's (§V: 0.3 m strides, 1.3 s gait cycle).
stride_length: 0.30            # distance between two touchdowns of the same foot
period: 1.30                   # one gait cycle = two steps
double_support_fraction: 0.20  # share of the cycle with both feet down (two double-support phases)
step_height: 0.03              # swing-foot clearance at mid-swing (sole above the floor)
hip_height_ratio: 0.9375        # hip axis height over the straight-leg height (0.60 m of 0.64 m); bent knees keep the IK regular
waist_pitch: 0.0               # commanded waist pitch (+ = leaning forward); the stance hip holds it
zmp_offset: 0.0                # planned ZMP ahead of the stance ankle during single support
start_duration: 1.0            # standing double support before the first lift-off (the CoM gets going)
stop_duration: 1.0             # double support after the last touchdown (the CoM comes to rest)
keyframe_interval: 0.025       # spacing of the joint keyframes the cubic splines pass through
knee: forward                  # IK knee branch
