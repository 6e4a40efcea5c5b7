"""A stand-in for librobotcontrol's `rcpy` package, for tests on machines without a BeagleBone: the same
modules (`rcpy.motor`, `rcpy.encoder`, `rcpy.mpu9250`), calls and units, on a `cape` object that records
what is set and returns scripted readings. Put this folder on PYTHONPATH (or load it by path, as tests/rcpy_rig.py does) to use it; set
`rcpy.cape` to a `ScriptedCape` (or a subclass backed by a simulated robot) before the board opens."""

IDLE = 0
RUNNING = 1
PAUSED = 2
EXITING = 3


class ScriptedCape:
    """Motor duties and states are recorded (`duties`, `log`); encoder counts are `counts`; each IMU read
    returns the next of `imu_samples` (the last one repeats), in rcpy's units (gyro in degrees per second)."""

    def __init__(self, imu_samples=None):
        self.state = PAUSED
        self.duties = {}
        self.counts = {1: 0, 2: 0, 3: 0, 4: 0}
        self.log = []
        self.imu_config = None
        self.imu_samples = list(imu_samples or [{"accel": (0.0, 0.0, 9.81), "gyro": (0.0, 0.0, 0.0),
                                                 "quat": (1.0, 0.0, 0.0, 0.0), "tb": (0.0, 0.0, 0.0),
                                                 "temp": 25.0}])
        self.imu_reads = 0

    def set_duty(self, channel, duty):
        self.duties[channel] = duty
        self.log.append(("motor", channel, duty))

    def encoder_count(self, channel):
        return self.counts[channel]

    def set_encoder(self, channel, count):
        self.counts[channel] = count

    def imu_read(self):
        sample = self.imu_samples[min(self.imu_reads, len(self.imu_samples) - 1)]
        self.imu_reads += 1
        return dict(sample)


cape = ScriptedCape()


def get_state():
    return cape.state


def set_state(state):
    cape.state = state
    cape.log.append(("state", state))


def run():
    set_state(RUNNING)


def exit():
    set_state(EXITING)


def cleanup():
    set_state(EXITING)
