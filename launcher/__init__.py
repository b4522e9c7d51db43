"""The launcher: owns the lifetimes of the plant, autopilot and ground-station processes of one run."""
