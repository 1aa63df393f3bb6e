"""Declarations of every controller FMU variable."""
from __future__ import annotations

from ..declarations import Declarations, Var
from ..plant.variables import PLANT_VARIABLES

P, I, O = "parameter", "input", "output"
MODES = ("impedance", "pressure", "impedance_loadcell")
"""Controller modes, in the order of the ``mode`` enumeration (1-based)."""


def _model_of(name: str, description: str) -> Var:
    """The controller's estimate of a plant parameter: unit, range and default are the
    plant's declaration (one place for each default), description and group its own."""
    v = PLANT_VARIABLES[name]
    return Var(name, P, v.unit, description, v.start, v.min, v.max, nominal=v.nominal,
               strict_min=v.strict_min, strict_max=v.strict_max, group="model")


ALL_INPUTS = ("x_meas", "pa_meas", "pb_meas", "xd", "xd_dot", "xd_ddot", "f_loadcell",
              "pa_demand", "pb_demand")
"""The valve commands are computed at the sample instant from that instant's inputs."""

CONTROLLER_VARIABLES = Declarations((
    Var("mode", P, "1", "1 = impedance: the paper's law (20) without load cell; 2 = pressure: track "
        "pa_demand/pb_demand (Fig. 4); 3 = impedance_loadcell: classic law (3)-(4) with the load cell",
        1, type="Integer", labels=MODES, group="mode"),
    # --- target impedance (19) ---
    Var("m", P, "kg", "Target inertia m of (19)", 1.0, 1e-3, 1e3, group="impedance", variability="tunable"),
    Var("b", P, "N.s/m", "Target damping b of (19)", 400.0, 0.0, 1e6, group="impedance", variability="tunable"),
    Var("k", P, "N/m", "Target stiffness k of (19)", 1600.0, 0.0, 1e7, group="impedance", variability="tunable"),
    Var("psum", P, "Pa", "Sum of the chamber pressure demands (22): sets the open-loop compliance", 400e3, 1e4, 4e6, nominal=1e5, group="impedance", variability="tunable"),
    # --- plant estimates (20), (25)-(26) ---
    Var("mass_est", P, "kg", "Estimate M~ of the moving mass; at least 1 g, as the plant's moving_mass (the motion loop's gains scale with it)", 0.6, 1e-3, 1e3, group="estimates"),
    Var("viscous_est", P, "N.s/m", "Estimate B~ of the viscous friction", 30.0, 0.0, 1e5, group="estimates"),
    Var("fc_pos_est", P, "N", "Coulomb friction compensated while xd' > 0 (25)-(26); the paper used 0", 3.0, 0.0, 1e4, group="estimates"),
    Var("fc_neg_est", P, "N", "Coulomb friction compensated while xd' < 0 (25)-(26)", 8.0, 0.0, 1e4, group="estimates"),
    # --- geometry and gas estimates (6)-(7), (13)-(17), (23)-(24) ---
    _model_of("bore", "Cylinder bore"),
    _model_of("rod_diameter", "Piston rod diameter"),
    _model_of("stroke", "Stroke"),
    _model_of("dead_volume_a", "Dead volume of chamber a"),
    _model_of("dead_volume_b", "Dead volume of chamber b"),
    _model_of("p_supply", "Supply pressure, absolute"),
    _model_of("p_atm", "Atmospheric pressure, absolute"),
    _model_of("kappa", "Ratio of specific heats k of (15)-(16)"),
    _model_of("gas_r", "Gas constant R"),
    _model_of("gas_temperature", "Air temperature T"),
    Var("r_poly", P, "1", "Thermal coefficient r of (6)-(7) in the controller", 1.2, 1.0, 2.0, group="model"),
    _model_of("flow_linear_ratio", "Pressure ratio above which Psi is linearised (as in the plant)"),
    _model_of("valve_area_max", "Maximum effective valve area Cf*A used by the inversion (17)"),
    # --- sliding-mode pressure loop (8)-(12) ---
    Var("lam", P, "rad/s", "lambda of the sliding surface (8)", 40.0, 0.0, 1e5, group="pressure_loop"),
    Var("K", P, "kg/s", "Switching gain K of (12), a mass flow: the sliding condition (9) needs it above the flow the model (6)-(17) does not know, chiefly the valves' null leakage (catalogue: up to 20 l/min ANR, 4e-4 kg/s, a whole valve)", 1e-3, 0.0, 1.0, group="pressure_loop"),
    Var("boundary_layer_pole", P, "rad/s", "Pole of the boundary layer that smooths sgn(s) in (12) to sat(s/phi): phi = K b / this, with b = r R T / V of (7), so the switching term acts alike at every chamber volume; with (2 lambda + this) / b it sets the loop's gain from pressure noise to the valve", 150.0, 0.0, 1e5, strict_min=True, group="pressure_loop"),
    Var("pressure_observer_cutoff", P, "Hz", "Bandwidth of the chamber pressure observers (pressure_observer.py) whose estimates the pressure loops feed back and the actuator force (18) is computed from: the chamber model (6) driven by the commanded valve flow (13), corrected by the pressure sensor at this bandwidth, so that the sensor's noise is filtered without lagging the loop; below it the loops make the chambers follow the sensor's noise, above it the model's errors stay uncorrected (Fig. 4's amplitude); 0: the readings fed back as they are (the paper)", 15.0, 0.0, 1e5, group="pressure_loop"),
    Var("demand_rate_cutoff", P, "Hz", "Cut-off of the differentiating filter that gives Pd' of (12): the rate of the demand in the pressure mode and for the law (20) as printed or with the load cell; with the reference model, the rate of the part of the demand the reference motion asks for (the part that corrects the measured position is not differentiated: it would carry the position sensor's noise to the valves)", 100.0, 0.0, 1e5, strict_min=True, group="pressure_loop"),
    # --- realisation of the target impedance (reference_model.py) ---
    Var("reference_model", P, "1", "true: the target impedance (19) as a reference model driven by the environment force estimated from the pressures and (18), tracked by a motion loop of bandwidth tracking_bandwidth (load-cell free; its force is (20) where the motion loop tracks; stable over the whole envelope); false: the paper's law (20) applied directly, as printed (stable only for light, weakly damped targets)", True, type="Boolean", group="impedance"),
    Var("tracking_bandwidth", P, "Hz", "Motion loop of the reference model: three real closed-loop poles at this frequency on the estimated mass mass_est (linearised with a sample of delay, a 4 kg target rings at 10 Hz and above; a mass_est above the plant's mass raises the loop's gain alike)", 8.0, 0.0, 50.0, strict_min=True, group="impedance"),
    Var("force_estimate_cutoff", P, "Hz", "Low-pass cut-off of the environment-force estimate that drives the reference model, for targets at least as heavy as mass_est; lighter targets get this times m / mass_est. The estimate closes a loop of gain mass_est / m through the force loop (piston held by friction or a wall): the cut-off, scaled so, keeps that gain below one where the force loop's phase reaches -180 degrees (about 90 Hz)", 20.0, 0.0, 1e3, strict_min=True, group="impedance"),
    # --- valve spool compensation (an addition to the paper; see spool_compensation.py) ---
    Var("valve_compensation", P, "1", "Cancel the estimated spool dynamics with a faster 2nd-order model (not in the paper; false = the paper's controller as printed)", True, type="Boolean", group="valve_compensation"),
    Var("valve_frequency_est", P, "Hz", "Estimated spool natural frequency (catalogue 95 Hz; at least 1 Hz)", 95.0, 1.0, 1e4, group="valve_compensation"),
    Var("valve_damping_est", P, "1", "Estimated spool damping ratio", 0.7, 0.01, 10.0, group="valve_compensation"),
    Var("valve_compensation_frequency", P, "Hz", "Natural frequency the compensated valve is given (below the Nyquist frequency); the compensation's gain above the spool frequency rises to (this / valve_frequency_est)^2, and so does the noise it passes", 200.0, 1.0, 1e5, group="valve_compensation"),
    # --- signal processing ---
    Var("velocity_cutoff", P, "Hz", "Roll-off of the differentiating filter position -> velocity (paper: 100 Hz), for the law (20) as printed, the load-cell law, the pressure mode and the reference model with motion_observer_bandwidth = 0. Below the piston's resonances on a stiff wall (tens to hundreds of Hz), where the velocity feedback, lagged by the sample of delay, the spool and the pressure loops, would act as negative damping", 30.0, 0.0, 1e5, strict_min=True, group="filters"),
    Var("motion_observer_bandwidth", P, "Hz", "Bandwidth of the motion observer (motion_observer.py) of the reference model's motion loop: the plant model (18) driven by the force demand, with an unknown acceleration and its rate (environment force, friction, model error) as states, corrected by the position sensor with four poles at this frequency; it gives the velocity, the position and the environment force estimate in place of the differentiating filters (less lag and less of the sensor's noise); above about 25 Hz it lets the piston ring on a wall of 1e5 N/m, below about 15 Hz a piston held still wanders; 0: the differentiating filters (velocity_cutoff, acceleration_cutoff) and the force (18) of the pressures", 20.0, 0.0, 1e3, group="filters"),
    Var("acceleration_cutoff", P, "Hz", "Roll-off of the differentiating filter velocity -> acceleration (paper: 30 Hz), where the differentiating filters are used (see velocity_cutoff)", 30.0, 0.0, 1e5, strict_min=True, group="filters"),
    Var("computational_delay", P, "1", "true: each sample's valve commands appear one sample period after its measurements, as on a rig (A/D, computation, D/A); outputs never depend on the inputs of the same instant, so every master (Jacobi or Gauss-Seidel, any order, outputs read right after doStep) gets the same trajectory. false: commands written at the sample's own instant (direct feedthrough), for a Gauss-Seidel master that honours the declared dependencies; under a Jacobi master that adds a stale sample", True, type="Boolean", group="timing"),
    Var("sample_period", P, "s", "Controller sample period; samples fall on this grid from the start time, whatever the communication step (inputs held between communication points); at least 10 us (100 kHz, far beyond the valves' bandwidth)", 1e-3, 1e-5, 1.0, group="timing"),
    # --- plausibility monitor and safe state (monitor.py) ---
    Var("monitor_on", P, "1", "Watch the measurements; on an implausible one vent both chambers (valves at 0 V), latched", True, type="Boolean", group="monitor"),
    Var("monitor_x_margin", P, "m", "Position beyond [0, stroke] by more than this is implausible", 0.005, 0.0, 1.0, group="monitor"),
    Var("frozen_timeout", P, "s", "A position unchanged during more than this much reference motion is implausible (frozen sensor), counting only the samples whose stall the pressures do not explain: a stall is explained where the actuator force of the measured pressures presses in the direction of the reference's travel by more than fc_pos_est / fc_neg_est, or the force demand saturates that way, and the pressure readings are not frozen too", 0.5, 0.0, 1e3, strict_min=True, group="monitor"),
    Var("frozen_motion", P, "m", "How far xd must move during a frozen position to trip the monitor", 1e-3, 0.0, 1.0, strict_min=True, group="monitor"),
    Var("tracking_fault_pressure", P, "Pa", "A chamber pressure this far from its demand for longer than tracking_fault_timeout trips the monitor: pressure control lost (stuck valve, lost supply, leak)", 50e3, 0.0, 1e7, strict_min=True, nominal=1e5, group="monitor"),
    Var("tracking_fault_timeout", P, "s", "How long a chamber pressure may stay further than tracking_fault_pressure from its demand before the monitor trips", 0.1, 0.0, 1e3, strict_min=True, group="monitor"),
    Var("oscillation_amplitude", P, "V", "A valve command, as the spool follows it (two lags at valve_frequency_est), swinging back by more than this (peak to peak) against its last extreme is a reversal; reversals of one valve within oscillation_time / 2 of each other, at least four of them over more than oscillation_time, are a sustained valve oscillation (warned once). Default 5 V: half the 0..10 V range, the spool driven from one side of closed (5 V) to the other again and again, a limit cycle; the chatter that sensor noise gives the sliding-mode loop swings it as far only now and then, not four times in a row", 5.0, 0.0, 10.0, strict_min=True, group="monitor"),
    Var("oscillation_time", P, "s", "How long valve reversals of more than oscillation_amplitude must go on (each within half of this of the last) to be a sustained oscillation: only oscillations faster than 1 / oscillation_time count", 0.2, 0.0, 1e3, strict_min=True, group="monitor"),
    Var("vent_on_oscillation", P, "1", "true: a sustained valve oscillation trips the monitor (safe state, fault 5); false: a warning only", False, type="Boolean", group="monitor"),
    # --- inputs ---
    Var("x_meas", I, "m", "Measured position", 0.075, -1.0, 11.0, group="inputs"),
    Var("pa_meas", I, "Pa", "Measured pressure of chamber a, absolute", 101325.0, 0.0, 1e7, nominal=1e5, group="inputs"),
    Var("pb_meas", I, "Pa", "Measured pressure of chamber b, absolute", 101325.0, 0.0, 1e7, nominal=1e5, group="inputs"),
    Var("xd", I, "m", "Desired position", 0.075, -1.0, 11.0, group="inputs"),
    Var("xd_dot", I, "m/s", "Desired velocity", 0.0, -100.0, 100.0, group="inputs"),
    Var("xd_ddot", I, "m/s2", "Desired acceleration", 0.0, -1e5, 1e5, group="inputs"),
    Var("f_loadcell", I, "N", "Measured contact force, compression >= 0 (impedance_loadcell mode only)", 0.0, -1e5, 1e5, group="inputs"),
    Var("pa_demand", I, "Pa", "Pressure demand of chamber a (pressure mode only), absolute", 200e3, 0.0, 1e7, nominal=1e5, group="inputs"),
    Var("pb_demand", I, "Pa", "Pressure demand of chamber b (pressure mode only), absolute", 200e3, 0.0, 1e7, nominal=1e5, group="inputs"),
    # --- outputs ---
    Var("u_valve_a", O, "V", "Command of valve a (0..10 V, 5 V closed)", None, 0.0, 10.0, depends_on=ALL_INPUTS, group="outputs"),
    Var("u_valve_b", O, "V", "Command of valve b (0..10 V, 5 V closed)", None, 0.0, 10.0, depends_on=ALL_INPUTS, group="outputs"),
    Var("fd", O, "N", "Force of the pressure demands Pad Aa - Pbd Ab - Patm Ar: Fd of (20), or of (3) in impedance_loadcell mode, after clamping", depends_on=ALL_INPUTS, group="outputs"),
    Var("pad", O, "Pa", "Pressure demand of chamber a after the split (24) and clamping", None, 0.0, nominal=1e5, depends_on=ALL_INPUTS, group="outputs"),
    Var("pbd", O, "Pa", "Pressure demand of chamber b after the split (24) and clamping", None, 0.0, nominal=1e5, depends_on=ALL_INPUTS, group="outputs"),
    Var("v_est", O, "m/s", "Velocity estimate: the motion observer's, or the differentiating filter's at velocity_cutoff", depends_on=("x_meas",), group="outputs"),
    Var("a_est", O, "m/s2", "Acceleration estimate: the motion observer's (the force demand's through (18) plus its unknown acceleration), or the differentiating filter's at acceleration_cutoff", depends_on=ALL_INPUTS, group="outputs"),
    Var("s_a", O, "Pa", "Sliding surface (8) of chamber a", nominal=1e4, depends_on=ALL_INPUTS, group="outputs"),
    Var("s_b", O, "Pa", "Sliding surface (8) of chamber b", nominal=1e4, depends_on=ALL_INPUTS, group="outputs"),
    Var("force_saturated", O, "1", "0: the force demand is within what the supply and the piston areas give; +1 / -1: it exceeds it in +x / -x and the actuator force saturates", None, -1, 1, type="Integer", depends_on=ALL_INPUTS, group="outputs"),
    Var("fault", O, "1", "0 ok; safe state (both chambers vented) since: 1 a measurement not finite, 2 out of its plausible range, 3 position frozen, 4 pressure tracking lost, 5 valve commands oscillating (only with vent_on_oscillation)", None, 0, 5, type="Integer", depends_on=ALL_INPUTS, group="outputs"),
))


def check_combination(p: dict) -> None:
    """Refuse parameters each in range but inconsistent together (one line naming the cause;
    the controller itself refuses a rod as wide as the bore)."""
    if p["p_supply"] <= p["p_atm"]:
        raise ValueError(f"p_supply = {p['p_supply']:g} Pa must exceed p_atm = {p['p_atm']:g} Pa")
