# Plant simulator: the scenario flown and how it is played.
plant_simulator:
  ros__parameters:
    manoeuvre: sine
    amplitude: 0.01          # m
    dynamic_pressure: 20000.0  # Pa
    load_offset: 0.0
    noise_std: 0.00001       # m
    quantisation: 0.0        # m
    sample_period: 0.01      # s
    fault_time: 15.0         # s, negative = no disconnection
    duration: 30.0           # s
    seed: 0
    time_scale: 1.0          # 1 real time, >1 faster, 0 as fast as possible
    publish_clock: false     # publish /clock (simulated time)
    wait_for_pipeline: false # start once a fault model and a detector are up
    keep_alive: false        # stay up after the flight
