"""The Pi side of driving: follow a robot_path_t with rotate-translate-rotate or smooth pose feedback."""
