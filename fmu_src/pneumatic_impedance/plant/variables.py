"""Declarations of every plant FMU variable (defaults and sources: docs/parameters.md)."""
from __future__ import annotations

from ..declarations import Declarations, Var

P, C, I, O = "parameter", "calculatedParameter", "input", "output"
ANR_DENSITY = 1.185
"""kg/m^3 of air at ANR reference conditions (ISO 8778: 20 degC, 100 kPa, 65 % RH)."""
L_PER_MIN = 1e-3 / 60.0
"""One litre per minute in m^3/s."""

PLANT_VARIABLES = Declarations((
    # --- geometry (paper: Festo SLT-20-150) ---
    Var("bore", P, "m", "Cylinder bore (paper, SLT-20-150); at least 1 mm", 0.020, 1e-3, 1.0, group="geometry"),
    Var("rod_diameter", P, "m", "Piston rod diameter (paper)", 0.008, 0.0, 1.0, strict_min=True, group="geometry"),
    Var("stroke", P, "m", "Stroke; end stops at 0 and here (paper); at least 1 mm", 0.150, 1e-3, 10.0, group="geometry"),
    Var("dead_volume_a", P, "m3", "Dead volume of chamber a: ports plus ~0.3 m of 4 mm tube (est., 3e-6..8e-6; at least 0.1 cm3: ports and fittings)", 5e-6, 1e-7, 1e-2, group="geometry"),
    Var("dead_volume_b", P, "m3", "Dead volume of chamber b (est., 3e-6..8e-6)", 5e-6, 1e-7, 1e-2, group="geometry"),
    # --- air supply and gas ---
    Var("p_supply", P, "Pa", "Supply pressure, absolute (est.; 722e3 for sensitivity)", 620e3, 2e4, 2e6, nominal=1e5, group="gas"),
    Var("p_atm", P, "Pa", "Atmospheric (exhaust) pressure, absolute", 101325.0, 1e4, 2e5, nominal=1e5, group="gas"),
    Var("kappa", P, "1", "Ratio of specific heats of air, k in (15)-(16) (1.05..1.7: polyatomic to monatomic gases)", 1.4, 1.05, 1.7, group="gas"),
    Var("gas_r", P, "J/(kg.K)", "Gas constant of air R (50..5000: from SF6 to helium)", 287.0, 50.0, 5000.0, group="gas"),
    Var("gas_temperature", P, "K", "Air temperature T (supply and chambers) (150..600 K)", 293.15, 150.0, 600.0, group="gas"),
    Var("r_fill", P, "1", "Polytropic coefficient of the inflow term of (6) (Richer & Hurmuzlu 2000)", 1.4, 1.0, 2.0, group="gas"),
    Var("r_exhaust", P, "1", "Polytropic coefficient of the outflow term of (6)", 1.0, 1.0, 2.0, group="gas"),
    Var("r_volume", P, "1", "Polytropic coefficient of the volume-change term of (6)", 1.2, 1.0, 2.0, group="gas"),
    Var("flow_linear_ratio", P, "1", "Pressure ratio above which Psi is linearised to zero at ratio 1 (regularisation of (15))", 0.995, 0.9, 1.0, strict_max=True, group="gas"),
    # --- valves (Festo MPYE-5-1/8-LF) ---
    Var("valve_area_max", P, "m2", "Maximum effective orifice area Cf*A of each valve (fit to 350 l/min ANR nominal flow; 7.9e-6 if fit to choked flow)", 6.3e-6, 1e-9, 1e-3, nominal=1e-6, group="valve"),
    Var("valve_frequency", P, "Hz", "Spool dynamics: undamped natural frequency of the 2nd-order model (catalogue -3 dB 95 Hz)", 95.0, 1.0, 1e4, group="valve"),
    Var("valve_damping", P, "1", "Spool dynamics: damping ratio", 0.7, 0.01, 10.0, group="valve"),
    Var("valve_leakage", P, "m3/s", "Null leakage of a whole valve at 6 bar, ANR volume flow drawn from the supply with the ports blocked (manual: at most 20 l/min); each 3-way half leaks supply -> chamber -> exhaust through two equal orifices", 20 * L_PER_MIN, 0.0, 1e-2, nominal=1e-4, group="valve"),
    Var("valve_hysteresis", P, "1", "Spool hysteresis, fraction of the spool stroke (catalogue 0.4 %)", 0.004, 0.0, 0.5, group="valve"),
    # --- piston and friction (18) ---
    Var("moving_mass", P, "kg", "Moving mass M: piston, slide, fixture, load cell (est., 0.4..1.0; at least 1 g)", 0.6, 1e-3, 1e3, group="piston"),
    Var("viscous_friction", P, "N.s/m", "Viscous friction B (est., 20..60)", 30.0, 0.0, 1e5, group="piston"),
    Var("coulomb_friction_pos", P, "N", "Coulomb friction magnitude when moving in +x (est.)", 3.0, 0.0, 1e4, group="piston"),
    Var("coulomb_friction_neg", P, "N", "Coulomb friction magnitude when moving in -x (est.; the paper found it dominant)", 8.0, 0.0, 1e4, group="piston"),
    Var("breakaway_ratio", P, "1", "Breakaway (static) friction as a multiple of the Coulomb friction of the same direction", 1.3, 1.0, 10.0, group="piston"),
    Var("end_stop_stiffness", P, "N/m", "Stiffness of the end stops at 0 and at the stroke (est.; at least 1e4 N/m, or the stop lets the piston through)", 1e6, 1e4, 1e10, group="piston"),
    Var("end_stop_damping", P, "N.s/m", "Damping of the end stops (est.)", 500.0, 0.0, 1e5, group="piston"),
    # --- environment ---
    Var("wall_on", P, "1", "Built-in wall present", False, type="Boolean", group="environment"),
    Var("wall_position", P, "m", "Wall position (paper: about 55.6 mm)", 0.0556, -1.0, 11.0, group="environment"),
    Var("wall_stiffness", P, "N/m", "Wall contact stiffness (est., 1e5..1e6: aluminium fixture via load cell)", 3e5, 0.0, 1e10, strict_min=True, group="environment"),
    Var("wall_damping", P, "N.s/m", "Wall contact damping; the wall pushes, never pulls", 50.0, 0.0, 1e5, group="environment"),
    # --- sensors ---
    Var("noise_on", P, "1", "Add Gaussian sensor noise (seeded, reproducible)", False, type="Boolean", group="sensors"),
    Var("noise_seed", P, "1", "Seed of the sensor noise generator", 1, 0, 2**31 - 1, type="Integer", group="sensors"),
    Var("quantization_on", P, "1", "Quantise the sensor readings", False, type="Boolean", group="sensors"),
    Var("x_noise_std", P, "m", "Position sensor noise, standard deviation (est. 10..20 um)", 15e-6, 0.0, 1.0, group="sensors"),
    Var("x_quantum", P, "m", "Position quantum (150 mm over 16 bit)", 0.150 / 65536, 0.0, 1.0, group="sensors"),
    Var("p_noise_std", P, "Pa", "Pressure sensor noise, standard deviation (0.25 % of 0..200 psig)", 3447.0, 0.0, 1e6, group="sensors"),
    Var("p_quantum", P, "Pa", "Pressure quantum (1379 kPa over 16 bit)", 1379e3 / 65536, 0.0, 1e6, group="sensors"),
    Var("p_sensor_max", P, "Pa", "Pressure sensor full scale, gauge (PX202-200GV: 200 psig); readings are absolute, clipped to [p_atm, p_atm + this]", 1379e3, 0.0, 1e8, strict_min=True, group="sensors"),
    Var("f_noise_std", P, "N", "Load cell noise, standard deviation (est.)", 0.2, 0.0, 1e4, group="sensors"),
    Var("f_quantum", P, "N", "Load cell quantum (est.)", 0.05, 0.0, 1e4, group="sensors"),
    # --- fault injection (each applied from the first communication point at or after its time) ---
    Var("fault_supply_time", P, "s", "Supply pressure drops to atmospheric from this time (1e9: never)", 1e9, 0.0, 1e9, group="faults"),
    Var("fault_valve_a_stuck_time", P, "s", "Spool of valve a sticks at its command of this time (1e9: never)", 1e9, 0.0, 1e9, group="faults"),
    Var("fault_x_freeze_time", P, "s", "Position reading freezes at its value of this time (1e9: never)", 1e9, 0.0, 1e9, group="faults"),
    Var("fault_x_spike_time", P, "s", "Position reading jumps by fault_x_spike for one communication step (1e9: never)", 1e9, 0.0, 1e9, group="faults"),
    Var("fault_x_spike", P, "m", "Size of the position spike", 0.1, -1.0, 1.0, group="faults"),
    # --- initial state ---
    Var("x0", P, "m", "Initial position", 0.075, 0.0, 10.0, group="initial"),
    Var("v0", P, "m/s", "Initial velocity (pneumatic cylinders: a few m/s at most)", 0.0, -10.0, 10.0, group="initial"),
    Var("pa0", P, "Pa", "Initial pressure of chamber a (absolute); within (p_atm/1000, 10 p_supply)", 101325.0, 100.0, 2e7, nominal=1e5, group="initial"),
    Var("pb0", P, "Pa", "Initial pressure of chamber b (absolute); within (p_atm/1000, 10 p_supply)", 101325.0, 100.0, 2e7, nominal=1e5, group="initial"),
    # --- integration ---
    Var("rtol", P, "1", "Relative tolerance of the error-controlled integration inside doStep", 1e-6, 1e-12, 1e-2, group="numerics"),
    Var("max_internal_step", P, "s", "Largest internal integration step (at least 10 us)", 1e-3, 1e-5, 1.0, group="numerics"),
    Var("max_internal_steps", P, "1", "Internal steps (and events) allowed in one doStep; beyond that the step is rolled back and discarded (too stiff); at most 1e6, so that a doStep ends within seconds", 100000, 1, 1e6, type="Integer", group="numerics"),
    # --- derived from the parameters above (docs/parameters.md lists them too) ---
    Var("area_a", C, "m2", "Cap-side piston area Aa (from bore)", group="derived"),
    Var("area_rod", C, "m2", "Rod area Ar (from rod_diameter)", group="derived"),
    Var("area_b", C, "m2", "Rod-side piston area Ab = Aa - Ar", group="derived"),
    Var("flow_c1", C, "", "C1 of (16) (0.040418 for air), in s K^0.5/m: no unit attribute, FMI units have integer SI exponents", group="derived"),
    Var("flow_c2", C, "", "C2 of (16) (0.156174 for air), in s K^0.5/m: no unit attribute, FMI units have integer SI exponents", group="derived"),
    Var("flow_cr", C, "1", "Critical pressure ratio Cr of (16) (0.5283 for air)", group="derived"),
    Var("valve_leak_area", C, "m2", "Effective area of each of the four leak orifices of a valve (from valve_leakage)", group="derived"),
    Var("valve_nominal_flow", C, "m3/s", "Nominal flow of valve_area_max at 6 bar in, 1 bar drop, ANR (catalogue: 350 l/min +-10 % = 5.83e-3 m3/s)", group="derived"),
    # --- inputs ---
    Var("u_valve_a", I, "V", "Command of valve a (0..10 V, 5 V closed; >5 V supply to chamber a)", 5.0, 0.0, 10.0, group="inputs"),
    Var("u_valve_b", I, "V", "Command of valve b (0..10 V, 5 V closed; >5 V supply to chamber b)", 5.0, 0.0, 10.0, group="inputs"),
    Var("f_ext", I, "N", "External force on the piston from a user's environment model (+ pushes toward +x)", 0.0, -1e5, 1e5, group="inputs"),
    # --- sensor outputs (what the controller may use) ---
    Var("x_meas", O, "m", "Measured position (linear potentiometer)", group="sensors"),
    Var("pa_meas", O, "Pa", "Measured pressure of chamber a, absolute", None, 0.0, nominal=1e5, group="sensors"),
    Var("pb_meas", O, "Pa", "Measured pressure of chamber b, absolute", None, 0.0, nominal=1e5, group="sensors"),
    Var("f_loadcell", O, "N", "Load cell: measured contact force, compression >= 0 (not for the paper's controller)", None, 0.0, group="sensors"),
    # --- true values, for analysis ---
    Var("x", O, "m", "True position", group="truth"),
    Var("v", O, "m/s", "True velocity", group="truth"),
    Var("a", O, "m/s2", "True acceleration", depends_on=("f_ext",), group="truth"),
    Var("pa", O, "Pa", "True pressure of chamber a, absolute", None, 0.0, nominal=1e5, group="truth"),
    Var("pb", O, "Pa", "True pressure of chamber b, absolute", None, 0.0, nominal=1e5, group="truth"),
    Var("mdot_a", O, "kg/s", "True mass flow into chamber a", nominal=1e-3, group="truth"),
    Var("mdot_b", O, "kg/s", "True mass flow into chamber b", nominal=1e-3, group="truth"),
    Var("f_act", O, "N", "Actuator force Pa Aa - Pb Ab - Patm Ar", group="truth"),
    Var("f_contact", O, "N", "True wall contact force, >= 0 (the wall only pushes)", None, 0.0, group="truth"),
    Var("f_friction", O, "N", "Friction force on the piston (viscous + Coulomb, or static while stuck)", depends_on=("f_ext",), group="truth"),
    Var("spool_a", O, "1", "Spool opening of valve a, -1..1 (+: supply to chamber)", group="truth"),
    Var("spool_b", O, "1", "Spool opening of valve b, -1..1", group="truth"),
    Var("stuck", O, "1", "1 while the piston sticks (static friction holds it), else 0", None, 0, 1, type="Integer", group="truth"),
))


def check_combination(p: dict) -> None:
    """Refuse parameters each in range but inconsistent together (one line naming the cause;
    ``PlantModel`` refuses a rod as wide as the bore and a supply at or below p_atm)."""
    if not 0.0 <= p["x0"] <= p["stroke"]:
        raise ValueError(f"x0 = {p['x0']:g} m lies outside the stroke [0, {p['stroke']:g}] m")
    lo, hi = 1e-3 * p["p_atm"], 10.0 * p["p_supply"]   # the plant's physical pressure range
    for name in ("pa0", "pb0"):
        if not lo < p[name] < hi:
            raise ValueError(f"{name} = {p[name]:g} Pa lies outside the physical range "
                             f"(p_atm/1000, 10 p_supply) = ({lo:g}, {hi:g}) Pa")
