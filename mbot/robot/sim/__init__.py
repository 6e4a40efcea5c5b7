"""The simulated MBot: worlds, robot physics, sensors, and the simulated board and RPLidar devices."""
