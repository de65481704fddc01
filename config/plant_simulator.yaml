# Plant simulator: the scenario flown (hydrofdi_ros/scenario.py) and how it is played.
/**:  # any node name, so that -p name:=value on the command line wins
  ros__parameters:
    manoeuvre: roll           # steps | ramps | roll | calm | mixed | resolution (Remark 2)
    load_form: hinge          # hinge | eq6
    amplitude: 0.006          # m, rod command amplitude
    trim: 0.0                 # m
    dynamic_pressure: 12000.0 # Pa
    load_offset: 8000.0       # N, load at zero deflection
    load_exponent: 1.0        # alpha of eq. (6)
    noise_std: 0.00002        # m, position sensor noise
    quantisation: 0.000005    # m, position sensor step (0: none)
    sample_period: 0.1        # s
    fault_time: 22.0          # s, negative = no disconnection
    duration: 60.0            # s
    flow_gain_factor: 1.0     # actual / nominal flow gain of the plant
    damping_factor: 1.0       # actual / nominal quadratic damping
    viscous_friction: 0.0     # N s/m
    coulomb_friction: 0.0     # N
    seed: 0
    time_scale: 1.0           # 1 real time, >1 faster, 0 as fast as possible
    publish_clock: false      # publish /clock (simulated time)
    wait_for_pipeline: false  # start once a fault model and a detector are up
    keep_alive: false         # stay up after the flight
    load_rate: 0.0            # 1/s, the load (and air data) scaled by 1 + load_rate t
