"""Replay a logged HIL run: the robot's recorded answers as a plant unit.

``ReplayPlantUnit(frames.log)`` returns, at each communication point, the outputs the
adapter gave the master in the logged run, and checks that the commands it gets are
the ones that run sent (same controller, same answers: same commands).  The received
bytes are decoded again and every sample taken from telemetry is checked against them,
so a log that does not hold what the run saw is refused.
"""

import math

from ..cosim.units import Unit, input_positions
from ..errors import ConfigError, CosimError
from ..model.interface import PLANT_OUTPUT_NAMES
from . import protocol as P
from .adapter import SerialPlantUnit
from .link import frame_log_error, read_frame_log


def read_log(path):
    """Parse a frame log: (samples, commands, decoded messages, notes).

    ``samples[k]`` are the outputs at communication point k with the latest TELEMETRY
    before them, ``commands[k]`` the first COMMAND written after sample k (None if the
    run ended there).
    """
    samples, commands, notes, decoded = [], [], [], []
    latest = None
    for n, kind, data in read_frame_log(path):
        if kind == "rx":
            decoded.extend(data)
            for m in data:
                if m.type == P.TELEMETRY:
                    latest = m
        elif kind == "tx":
            if data.type == P.COMMAND and len(commands) < len(samples) and len(samples):
                commands.append(data)
        elif kind == "sample":
            k, values = data[0], data[1][:len(PLANT_OUTPUT_NAMES)]
            if k != len(samples) or len(values) != len(PLANT_OUTPUT_NAMES):
                raise frame_log_error(path, n, "samples out of order")
            samples.append((values, latest))
            while len(commands) < len(samples) - 1:
                commands.append(None)
        elif kind == "note":
            notes.append(data)
    if not samples:
        raise ConfigError(f"frame log '{path}' holds no samples; is it a HIL frame log?")
    while len(commands) < len(samples):
        commands.append(None)
    return samples, commands, decoded, notes


class ReplayPlantUnit(Unit):
    """A logged robot run as the plant unit (``--plant replay:PATH``)."""

    has_link_stats = True

    def __init__(self, path, name="plant", strict=False):
        self.path = str(path)
        self.name = name
        self.strict = strict
        self.mismatches = []

    def variables(self):
        return dict(SerialPlantUnit.VARIABLES)

    def start(self, start_time, parameters):
        self.samples, self.commands, self.decoded, self.notes = read_log(self.path)
        for k, (values, tm) in enumerate(self.samples):
            if tm is None:
                raise ConfigError(f"frame log '{self.path}': sample {k} precedes any telemetry")
            if P.pose_valid(tm.fields["status"]):
                pose = [tm.fields[n] for n in ("x", "y", "theta")]
                if any(abs(a - b) > 1e-12 for a, b in zip(pose, values[:3], strict=False)):
                    raise ConfigError(f"frame log '{self.path}': sample {k} does not match its telemetry")
        self.k = 0
        self.mismatches = []
        self._inputs = (0.0, 0, 0)

    def bind(self, inputs, outputs):
        super().bind(inputs, outputs)
        self._slots = input_positions(inputs, ("F_d", "brake_1", "brake_2"))
        self._out_index = [PLANT_OUTPUT_NAMES.index(n) for n in outputs]

    def set_inputs(self, values):
        self._inputs = [values[i] if i is not None else 0 for i in self._slots]

    def do_step(self, t, h):
        if self.k + 1 >= len(self.samples):
            stops = [n for n in self.notes if n.startswith("stopped at")]
            why = stops[0] if stops else "end of the log"
            raise CosimError(f"replay of '{self.path}' ends at step {self.k} (t={t:.2f} s): {why}")
        cmd = self.commands[self.k]
        F, b1, b2 = self._inputs
        brakes = (P.BRAKE_1 if b1 else 0) | (P.BRAKE_2 if b2 else 0)
        if cmd is not None and (cmd["brakes"] != brakes or not math.isclose(
                cmd["F_d"], P.f32(float(F)), rel_tol=0, abs_tol=1e-6)):
            self.mismatches.append(self.k)
            if self.strict:
                raise CosimError(f"replay diverged at step {self.k}: commanded F_d={F:.4g} brakes={brakes}, "
                                 f"the log has F_d={cmd['F_d']:.4g} brakes={cmd['brakes']}")
        self.k += 1

    def get_outputs(self):
        values = self.samples[self.k][0]
        return [values[i] for i in self._out_index]

    def link_stats(self):
        return {"replayed_steps": self.k, "replay_mismatches": len(self.mismatches),
                "first_mismatch": self.mismatches[0] if self.mismatches else None}

    def metadata(self):
        return {"kind": "HIL replay", "frame_log": self.path}
