"""hydrofdi_ros: energy-balance detection of control surface disconnection."""
