"""The Beaglebone side of the MBot: wheel-speed control, odometry and gyrodometry over a `Board`."""
