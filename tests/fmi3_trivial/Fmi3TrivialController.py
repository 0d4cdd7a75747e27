"""The FMI 3.0 twin (pythonfmu3) of benchmarks/trivial_fmus/BenchTrivialController.py: the same variables
and arithmetic, so our master's loop must give the same rows through its FMI 2.0 and FMI 3.0 calls."""
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability
from pythonfmu3.variables import Boolean, Float64


class Fmi3TrivialController(Fmi3Slave):
    author = "cranebrake tests"
    description = "Trivial proportional controller (FMI 3.0 twin of the benchmark baseline)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.e_stop = False
        self.a_ref = 0.0
        self.v_trolley = 0.0
        self.theta = 0.0
        self.dtheta = 0.0
        self.gain = 2.0
        self.a_cmd = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Boolean("e_stop", causality=Fmi3Causality.input,
                                       variability=Fmi3Variability.discrete))
        for name in ("a_ref", "v_trolley", "theta", "dtheta"):
            self.register_variable(Float64(name, causality=Fmi3Causality.input))
        self.register_variable(Float64("gain", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.fixed))
        self.register_variable(Float64("a_cmd", causality=Fmi3Causality.output, getter=self._command))
        self.register_variable(Boolean("braking", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.discrete, getter=lambda: self.e_stop))

    def _command(self):
        return -self.gain * self.v_trolley if self.e_stop else self.a_ref

    def do_step(self, current_time, step_size):
        return True
