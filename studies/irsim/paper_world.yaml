# An IR-SIM world for the paper's scenario (lfsmc scenario paper), docs/integration.md:
#
#   lfsmc irsim studies/irsim/paper_world.yaml paper --out irsim.npz [--display]
#
# lfsmc's controllers drive the two robots in IR-SIM's own loop; the robots start at the
# scenario's leader.pose and follower.pose (the states below are the same values).
world:
  height: 2.4
  width: 2.4
  offset: [-1.2, -1.2]
  step_time: 0.005          # = the scenario's sim.ts: the period the integrators advance by
  sample_time: 0.05         # draw every 10th step (20 frames per second of run time)
  collision_mode: unobstructed   # IR-SIM's default, stop, halts a robot that touches another

robot:
  - name: leader
    kinematics: {name: diff}
    shape: {name: circle, radius: 0.1}   # the wheelbase is 0.2 m
    state: [0.5, -0.2, 1.5707963267948966]
    color: royalblue
    # the wheels' limit of docs/robustness.md (0.9 of the motors' no-load speed): |v| <=
    # 1.4985 m/s, |omega| <= 2 * 1.4985 / 0.2 rad/s; IR-SIM's defaults (1 m/s, 1 rad/s)
    # would clip the follower's transient (it asks up to 1.73 rad/s)
    vel_max: [1.4985, 14.985]
    vel_min: [-1.4985, -14.985]
  - name: follower
    kinematics: {name: diff}
    shape: {name: circle, radius: 0.1}
    state: [0.1, -0.4, 1.5707963267948966]
    color: darkorange
    vel_max: [1.4985, 14.985]
    vel_min: [-1.4985, -14.985]
