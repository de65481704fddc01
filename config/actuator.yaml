# Actuator parameters (INTERFACE.md names, SI units), read by every node:
# the plant simulator, the Fault Model and the detector.
# A320-class aileron servo-control; see hydrofdi_ros/parameters.py for sources.
/**:
  ros__parameters:
    actuator_id: actuator            # joint name in JointState.name
    piston_area: 0.00227             # S, m^2
    supply_pressure: 20700000.0      # dP_ext, Pa (3000 psi)
    reference_pressure: 20700000.0   # dP_ref, Pa
    flow_gain: 0.09                  # K_ci, m/s per unit input
    position_gain: 166.66666666666669  # K_p, 1/m
    damping_coefficient: 290055.55555555556  # K_d, N s^2/m^2
    control_input_limit: 1.0         # saturation of the control input i
