"""The RPLidar A1: its serial protocol, the driver, and the node and command that publish LIDAR."""
