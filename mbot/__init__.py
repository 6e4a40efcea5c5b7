"""The MBot robot stack: runtime, robot side (firmware, lidar, simulator) and shared data types."""
