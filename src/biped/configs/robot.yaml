# The 6-DoF biped, described once. Units: m, kg, rad, N·m, rad/s.
# Dimensions: paper §III-B (Fusion 360 model). Masses, foot thickness, ankle height and actuator limits are not in
# the paper; they are chosen for a ~4 kg robot driven by Dynamixel servos (docs/robot.md explains each).
name: biped6

dimensions:
  waist_width: 0.10     # hip axis to hip axis (paper: waist 0.1 m wide)
  waist_depth: 0.08
  waist_height: 0.06
  thigh_length: 0.30    # paper
  shank_length: 0.30    # paper
  link_width: 0.04
  foot_length: 0.15     # paper
  foot_width: 0.08      # paper
  foot_thickness: 0.02
  ankle_height: 0.04    # ankle axis above the sole
  heel_length: 0.05     # ankle axis to heel; the toe is 0.10 m ahead of the ankle

masses:                 # kg, uniform boxes; total 3.9 kg
  waist: 1.5            # pelvis plate, battery and electronics
  thigh: 0.6            # link plus the knee servo
  shank: 0.4            # link plus the ankle servo
  foot: 0.2

# Every joint is driven by the same servo, a real part for a ~4 kg biped with 0.3 m links (docs/robot.md):
# ROBOTIS Dynamixel XM540-W150 on a 4S LiPo (14.8 V). Datasheet: stall torque 8.9 N·m (14.8 V, 5.5 A),
# no-load speed 66 rpm = 6.91 rad/s, gear ratio 152.3:1, 165 g. The rotor inertia is not published: 4.6 g·cm² is
# assumed (a 22 mm coreless motor), so the reflected inertia (armature) is 4.6e-7 · 152.3² = 0.0107 kg·m².
# The model is MuJoCo's dcmotor: the motor constant and resistance follow from voltage, stall torque and no-load
# speed; the supply voltage bounds the drive (the DC-motor line tau <= stall·(1 - qdot/no_load_speed)) and the current
# limit |torque| <= stall torque.
actuators:
  xm540_w150:
    model: ROBOTIS Dynamixel XM540-W150, 14.8 V
    voltage: 14.8           # V
    stall_torque: 8.9       # N·m
    no_load_speed: 6.91     # rad/s
    gear_ratio: 152.3
    rotor_inertia: 4.6e-7   # kg·m², motor side

# All joints turn about +y (left): + hip = thigh back (extension), + knee = flexion, + ankle = toes down.
# damping and frictionloss are the gearbox's own (viscous, N·m·s/rad, and dry, N·m); the motor's back-EMF
# damping comes from the actuator above.
joints:
  hip:   {lower: -1.6, upper: 0.8, actuator: xm540_w150, damping: 0.05, frictionloss: 0.0}
  knee:  {lower: 0.0,  upper: 2.3, actuator: xm540_w150, damping: 0.05, frictionloss: 0.0}
  ankle: {lower: -0.9, upper: 0.9, actuator: xm540_w150, damping: 0.05, frictionloss: 0.0}

# Physics step of the MuJoCo model (implicitfast integrator; the servo's P and D are integrated implicitly).
simulation:
  timestep: 0.002         # s (benchmarks/bench_servo.py: the dcmotor servo walks at 2 ms as at 1 ms)

contact:
  friction: 1.0         # floor sliding friction (the RL env randomizes it per episode)
