"""Stand-in for rcpy.motor: `set(channel, duty)` with duty in [-1, 1] on channels 1..4 (0 = all)."""

import rcpy


def _channels(channel):
    if channel not in range(0, 5):
        raise ValueError(f"motor channel {channel} is not 0..4")
    return (1, 2, 3, 4) if channel == 0 else (channel,)


def set(channel, duty):
    if not -1.0 <= duty <= 1.0:
        raise ValueError(f"duty {duty} is outside [-1, 1]")
    for c in _channels(channel):
        rcpy.cape.set_duty(c, duty)


def set_free_spin(channel):
    for c in _channels(channel):
        rcpy.cape.set_duty(c, 0.0)


def set_brake(channel):
    for c in _channels(channel):
        rcpy.cape.set_duty(c, 0.0)


class Motor:
    def __init__(self, channel, duty=None):
        self.channel = channel
        if duty is not None:
            self.set(duty)

    def set(self, duty):
        set(self.channel, duty)

    def free_spin(self):
        set_free_spin(self.channel)

    def brake(self):
        set_brake(self.channel)


motor1, motor2, motor3, motor4 = Motor(1), Motor(2), Motor(3), Motor(4)
