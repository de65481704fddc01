# Detector node. The detector's own parameters (threshold, windows, ...) take
# the values of the preset unless they are set here.
/**:  # any node name, so that -p name:=value on the command line wins
  ros__parameters:
    preset: tuned            # tuned | paper | residual
    staleness_timeout: 2.0   # s (wall clock) without an input before it is stale
    pairing_queue: 1000      # samples waiting for their partners, at most
    use_dynamic_pressure: false  # take air_data/dynamic_pressure (tuned: load scaled by it)
