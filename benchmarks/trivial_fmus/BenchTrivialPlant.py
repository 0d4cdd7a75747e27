"""A trivial pythonfmu plant for benchmarks/cosim_throughput.py: the same interface shape as
CranePlant (one real input, six real outputs) with one explicit Euler step of work per step."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.variables import Real


class BenchTrivialPlant(Fmi2Slave):
    author = "cranebrake benchmarks"
    description = "Trivial double integrator (benchmark baseline)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a_trolley = 0.0
        self.v0 = 0.27
        self.x_trolley = 0.0
        self.v_trolley = 0.27
        self.theta = 0.0
        self.dtheta = 0.0
        self.x_payload = 0.0
        self.v_payload = 0.27
        self.register_variable(Real("a_trolley", causality=Fmi2Causality.input))
        self.register_variable(Real("v0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for name in ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.v_trolley = self.v_payload = self.v0

    def do_step(self, current_time, step_size):
        self.x_trolley += self.v_trolley * step_size
        self.v_trolley += self.a_trolley * step_size
        self.x_payload, self.v_payload = self.x_trolley, self.v_trolley
        return True
