"""A test FMU that discards communication steps longer than 0.25 ms (to exercise the
master's retry), otherwise integrates dx/dt = u exactly."""
import sys

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_KEEP = []  # balances pythonfmu 0.7.0's extra release of the module dict per instance


class PickyIntegrator(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _KEEP.append(vars(sys.modules[type(self).__module__]))
        self.u, self.x = 1.0, 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("x", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        if step_size > 2.5e-4 + 1e-15:
            return False
        self.x += self.u * step_size
        return True
