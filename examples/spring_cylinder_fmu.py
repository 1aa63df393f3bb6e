"""A plant that is not ours, for the example "controller in someone else's model".

A bigger cylinder (bore 32 mm, rod 12 mm, stroke 200 mm) with a 2 kg slide, written
independently of the project's plant: isothermal chambers, a simple orifice law
(flow proportional to sqrt of the pressure drop), two proportional valves with
first-order spools, viscous friction, fixed-step RK4 inside doStep.  It follows the
same conventions as the controller FMU (positive x extends the rod; 0..10 V, 5 V closed;
absolute pressures), as any plant driven by that controller must.
"""
import math
import sys

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_KEEP = []  # pythonfmu 0.7.0 releases the module dict once per instance: hold one reference each


class SpringCylinder(Fmi2Slave):
    description = "Example plant: 32 mm cylinder, 2 kg slide, simple valves (not the project's plant)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _KEEP.append(vars(sys.modules[type(self).__module__]))
        self.bore, self.rod, self.stroke = 0.032, 0.012, 0.200
        self.mass, self.damping = 2.0, 80.0
        self.ps, self.patm, self.rt = 600e3, 101325.0, 287.0 * 293.15
        self.area_valve, self.v0 = 8e-6, 8e-6
        self.u_valve_a = self.u_valve_b = 5.0
        self.x, self.v, self.pa, self.pb, self.za, self.zb = 0.1, 0.0, 250e3, 270e3, 0.0, 0.0
        self.x_meas, self.pa_meas, self.pb_meas, self.f_loadcell = self.x, self.pa, self.pb, 0.0
        for name, c, d in (("u_valve_a", Fmi2Causality.input, "valve a command (V)"),
                           ("u_valve_b", Fmi2Causality.input, "valve b command (V)")):
            self.register_variable(Real(name, causality=c, variability=Fmi2Variability.continuous, description=d))
        for name in ("x_meas", "pa_meas", "pb_meas", "f_loadcell"):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, description=name))

    def to_xml(self, model_options=dict()):
        """pythonfmu writes Outputs without ``dependencies``, which FMI 2.0 reads as "depends
        on every input"; these outputs depend on the states only, so say so."""
        root = super().to_xml(model_options)
        for unknown in root.find("ModelStructure").find("Outputs"):
            unknown.set("dependencies", "")
        return root

    def _flow(self, z, p):
        k = self.area_valve * 0.04 / math.sqrt(293.15)     # a simple orifice law
        if z >= 0:
            return z * k * math.copysign(math.sqrt(abs(self.ps - p) * self.ps), self.ps - p)
        return z * k * math.copysign(math.sqrt(abs(p - self.patm) * p), p - self.patm)

    def _rhs(self, s, za_cmd, zb_cmd):
        x, v, pa, pb, za, zb = s
        aa = math.pi / 4 * self.bore ** 2
        ab = aa - math.pi / 4 * self.rod ** 2
        va, vb = self.v0 + aa * x, self.v0 + ab * (self.stroke - x)
        f = pa * aa - pb * ab - self.patm * (aa - ab) - self.damping * v
        if (x <= 0 and f < 0) or (x >= self.stroke and f > 0):
            f, v = 0.0, 0.0
        return [v, f / self.mass,
                (self.rt * self._flow(za, pa) - pa * aa * v) / va,     # isothermal chambers
                (self.rt * self._flow(zb, pb) + pb * ab * v) / vb,
                (za_cmd - za) / 0.002, (zb_cmd - zb) / 0.002]            # 2 ms spools

    def do_step(self, current_time, step_size):
        za_cmd = max(-1.0, min(1.0, (self.u_valve_a - 5.0) / 5.0))
        zb_cmd = max(-1.0, min(1.0, (self.u_valve_b - 5.0) / 5.0))
        s = [self.x, self.v, self.pa, self.pb, self.za, self.zb]
        n = max(1, int(round(step_size / 1e-4)))
        h = step_size / n
        for _ in range(n):                                             # fixed-step RK4
            k1 = self._rhs(s, za_cmd, zb_cmd)
            k2 = self._rhs([a + h / 2 * b for a, b in zip(s, k1)], za_cmd, zb_cmd)
            k3 = self._rhs([a + h / 2 * b for a, b in zip(s, k2)], za_cmd, zb_cmd)
            k4 = self._rhs([a + h * b for a, b in zip(s, k3)], za_cmd, zb_cmd)
            s = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(s, k1, k2, k3, k4)]
            s[0] = min(max(s[0], 0.0), self.stroke)
        self.x, self.v, self.pa, self.pb, self.za, self.zb = s
        self.x_meas, self.pa_meas, self.pb_meas = self.x, self.pa, self.pb
        return True
