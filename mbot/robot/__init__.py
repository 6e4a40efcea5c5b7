"""The robot side: the firmware loop, the lidar driver, the control board's bridge, and the simulator that stands in for the hardware."""
