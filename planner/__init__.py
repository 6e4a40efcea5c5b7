"""Path planning: obstacle distance grid and A*."""
