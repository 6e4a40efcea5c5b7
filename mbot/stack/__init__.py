"""The whole stack: its processes launched live, in one simulated process, and with faults injected."""
