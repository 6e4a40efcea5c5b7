"""Stand-in for rcpy.encoder: `get(channel)` and `set(channel, count=0)` on channels 1..4."""

import rcpy


def _check(channel):
    if channel not in range(1, 5):
        raise ValueError(f"encoder channel {channel} is not 1..4")


def get(channel):
    _check(channel)
    return int(rcpy.cape.encoder_count(channel))


def set(channel, count=0):
    _check(channel)
    rcpy.cape.set_encoder(channel, int(count))


class Encoder:
    def __init__(self, channel, count=None):
        self.channel = channel
        if count is not None:
            self.set(count)

    def get(self):
        return get(self.channel)

    def set(self, count):
        set(self.channel, count)

    def reset(self):
        set(self.channel, 0)


encoder1, encoder2, encoder3, encoder4 = Encoder(1), Encoder(2), Encoder(3), Encoder(4)
