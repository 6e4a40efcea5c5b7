"""The report's experiments as commands: motor calibration, step test, drive-square, headless scenarios."""
