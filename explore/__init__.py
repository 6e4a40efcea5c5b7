"""Frontier exploration, return home and the mission runner."""
