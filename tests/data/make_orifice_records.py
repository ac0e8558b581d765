#!/usr/bin/env python3
"""Make the synthetic orifice-test records in this folder.

Independent of cuffsim's Rust code on purpose: its own ISO 6358 law and a fixed-step classical
Runge-Kutta (RK4) integrator at h = 2e-6 s (the fit uses an adaptive Dormand-Prince method), so
a fit that recovers the parameters checks the fit, not an integrator against itself.

The test: a rigid chamber of V = 0.25 L, isothermal at 293.15 K, discharging through the
orifice to the atmosphere (101325 Pa). The orifice: C = 1.2e-9 m^3/(s Pa), b = 0.42, m = 0.55,
laminar branch above r = 0.999 (docs/model.md section 2), rho0 = 1.185 kg/m^3, K_T = 1.

Records (1 kHz samples, columns time_s and p1_pa = chamber gauge pressure in Pa):
- orifice-discharge-300kpa.csv        from 300 kPa gauge, 6 s, no noise (choked phase present)
- orifice-discharge-300kpa-noisy.csv  the same plus noise
- orifice-discharge-45kpa.csv         from 45 kPa gauge, 4 s, no noise (no choked phase)
- orifice-discharge-45kpa-noisy.csv   the same plus noise

Noise model: independent Gaussian noise of standard deviation 500 Pa (0.5 % of a 100 kPa full
scale, the class of the paper's MPX5100DP sensors) added to every pressure sample, from Python's
random.Random with the seeds below.

Run: python3 tests/data/make_orifice_records.py   (a few seconds; writes the four files)
"""
import math
import random
from pathlib import Path

P_ATM = 101325.0
R = 287.05
T = 293.15
RHO0 = 1.185
V = 0.25e-3
C = 1.2e-9
B = 0.42
M = 0.55
R_LAM = 0.999
SIGMA = 500.0


def shape(r):
    x = (r - B) / (1.0 - B)
    return max(0.0, 1.0 - x * x) ** M


K_LAM = C * RHO0 * shape(R_LAM) / (1.0 - R_LAM)


def flow(p_up, p_down):
    """ISO 6358 mass flow, kg/s, from p_up to p_down (absolute, p_up >= p_down)."""
    r = p_down / p_up
    if r <= B:
        return C * RHO0 * p_up
    if r <= R_LAM:
        return C * RHO0 * p_up * shape(r)
    return K_LAM * p_up * (1.0 - r)


def rate(p):
    """dP/dt of the chamber at absolute pressure p."""
    q = -flow(p, P_ATM) if p >= P_ATM else flow(P_ATM, p)
    return R * T / V * q


def record(p0_gauge, duration, h=2e-6, fs=1000):
    steps_per_sample = round(1.0 / (fs * h))
    p = P_ATM + p0_gauge
    out = [(0.0, p - P_ATM)]
    for i in range(1, round(duration * fs) + 1):
        for _ in range(steps_per_sample):
            k1 = rate(p)
            k2 = rate(p + 0.5 * h * k1)
            k3 = rate(p + 0.5 * h * k2)
            k4 = rate(p + h * k3)
            p += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out.append((i / fs, p - P_ATM))
    return out


def write(name, rows, seed=None):
    rng = random.Random(seed) if seed is not None else None
    path = Path(__file__).with_name(name)
    with path.open("w") as f:
        f.write("time_s,p1_pa\n")
        for t, p in rows:
            if rng is not None:
                p += rng.gauss(0.0, SIGMA)
            f.write(f"{t!r},{p!r}\n")


if __name__ == "__main__":
    high = record(300e3, 6.0)
    write("orifice-discharge-300kpa.csv", high)
    write("orifice-discharge-300kpa-noisy.csv", high, seed=6358)
    low = record(45e3, 4.0)
    write("orifice-discharge-45kpa.csv", low)
    write("orifice-discharge-45kpa-noisy.csv", low, seed=8778)
