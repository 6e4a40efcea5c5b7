"""Map files: the course's .map, ROS map_server YAML + PGM, one loader by suffix, images and the `mbot map` command."""
