"""A trivial pythonfmu controller for benchmarks/cosim_throughput.py: the same interface shape as
CraneBrakePlanner (e-stop + 4 real inputs, a real command and a Boolean out) but almost no work per step."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.variables import Boolean, Real


class BenchTrivialController(Fmi2Slave):
    author = "cranebrake benchmarks"
    description = "Trivial proportional controller (benchmark baseline)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.e_stop = False
        self.a_ref = 0.0
        self.v_trolley = 0.0
        self.theta = 0.0
        self.dtheta = 0.0
        self.gain = 2.0
        self.a_cmd = 0.0
        self.register_variable(Boolean("e_stop", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete))
        for name in ("a_ref", "v_trolley", "theta", "dtheta"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("a_cmd", causality=Fmi2Causality.output, getter=self._command))
        self.register_variable(Boolean("braking", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, getter=lambda: self.e_stop))

    def _command(self):
        return -self.gain * self.v_trolley if self.e_stop else self.a_ref

    def do_step(self, current_time, step_size):
        return True
