"""The FMI 3.0 twin (pythonfmu3) of benchmarks/trivial_fmus/BenchTrivialPlant.py (one explicit Euler
step of a double integrator per step, the same arithmetic)."""
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability
from pythonfmu3.variables import Float64


class Fmi3TrivialPlant(Fmi3Slave):
    author = "cranebrake tests"
    description = "Trivial double integrator (FMI 3.0 twin of the benchmark baseline)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.a_trolley = 0.0
        self.v0 = 0.27
        self.x_trolley = 0.0
        self.v_trolley = 0.27
        self.theta = 0.0
        self.dtheta = 0.0
        self.x_payload = 0.0
        self.v_payload = 0.27
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("a_trolley", causality=Fmi3Causality.input))
        self.register_variable(Float64("v0", causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed))
        for name in ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload"):
            self.register_variable(Float64(name, causality=Fmi3Causality.output))

    def exit_initialization_mode(self):
        self.v_trolley = self.v_payload = self.v0

    def do_step(self, current_time, step_size):
        self.x_trolley += self.v_trolley * step_size
        self.v_trolley += self.a_trolley * step_size
        self.x_payload, self.v_payload = self.x_trolley, self.v_trolley
        return True
