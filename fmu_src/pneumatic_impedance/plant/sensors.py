"""Sensor models: noise (seeded, reproducible), quantisation and range clipping."""
from __future__ import annotations

import random


class Sensors:
    """Position, two pressure sensors and the load cell, sampled at communication points."""

    def __init__(self, p: dict):
        self.noise_on = bool(p["noise_on"])
        self.quantization_on = bool(p["quantization_on"])
        self.std = (p["x_noise_std"], p["p_noise_std"], p["p_noise_std"], p["f_noise_std"])
        self.quantum = (p["x_quantum"], p["p_quantum"], p["p_quantum"], p["f_quantum"])
        self.p_atm = p["p_atm"]
        self.ranges = ((0.0, p["stroke"]),
                       (p["p_atm"], p["p_atm"] + p["p_sensor_max"]),
                       (p["p_atm"], p["p_atm"] + p["p_sensor_max"]),
                       (0.0, float("inf")))
        self.seed = p["noise_seed"]

    def new_generator(self) -> random.Random:
        """The noise generator at its seed (it is part of the plant's state)."""
        return random.Random(self.seed)

    def read(self, rng: random.Random, x: float, pa: float, pb: float, f_contact: float):
        """Measured (x, pa, pb, f_loadcell) from the true values, the noise drawn from ``rng``."""
        if not (self.noise_on or self.quantization_on):     # only the clipping to the ranges
            (x_lo, x_hi), (a_lo, a_hi), (b_lo, b_hi), (f_lo, f_hi) = self.ranges   # written out: every step
            return [x_lo if x < x_lo else (x_hi if x > x_hi else x),
                    a_lo if pa < a_lo else (a_hi if pa > a_hi else pa),
                    b_lo if pb < b_lo else (b_hi if pb > b_hi else pb),
                    f_lo if f_contact < f_lo else (f_hi if f_contact > f_hi else f_contact)]
        out = []
        for i, value in enumerate((x, pa, pb, f_contact)):
            if self.noise_on and self.std[i] > 0.0:
                value += rng.gauss(0.0, self.std[i])
            q = self.quantum[i]
            if self.quantization_on and q > 0.0:
                offset = self.p_atm if i in (1, 2) else 0.0   # gauge sensors: quantise gauge value
                value = offset + q * round((value - offset) / q)
            lo, hi = self.ranges[i]
            out.append(lo if value < lo else (hi if value > hi else value))
        return out
