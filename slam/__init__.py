"""SLAM: occupancy-grid mapping and Monte Carlo localization."""
