"""
The full fourth-order actuator (eqs. 1-6), vectorised over flight conditions.

States, per flight condition: valve spool x_s, pressure difference ΔP, rod
velocity v and rod position x.

    T_S dx_s/dt = -x_s + i,                     i = sat(K_p (u - x))   (1, 15)
    C_H(x) dΔP/dt = Q_f - S v - C_l ΔP                                 (2)
    Q_f = S K_ci x_s sqrt((ΔP_ext - sgn(x_s) ΔP) / ΔP_ref)              (3)
    M dv/dt = S ΔP - F_f(v) - F_L(x, v)                                (4)
    F_f = K_d v|v| + B_v v + F_c tanh(v / v_ε)                         (5)

1/C_H = B/(V_1 + S x) + B/(V_2 - S x), with V_1, V_2 the chamber volumes at
the centred rod. Eq. (3) is written in the normalised form of eq. (14) (so
that K_ci is the flow gain of the reduced model) and made symmetric: when the
spool opens the other way the chambers swap roles. C_l is a small cross-port
leakage; B_v and F_c are frictions the Fault Model does not contain.

At the disconnection instant t_f the aerodynamic load and the surface mass no
longer act on the rod (M drops from rod + surface to rod alone).

Integration: the pressure dynamics are stiff (the hydraulic mode is at
0.4-6 krad/s). Each sub-step is Verwer's two-stage Rosenbrock method ROS2
(L-stable, second order for any Jacobian approximation), with the Jacobian of
the whole state; the command is held over a sample (zero-order hold).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .aero_load import VELOCITY_SCALE, AeroLoad
from .parameters import (ActuatorParameters, ParameterSpec, check_array_range,
                         validate_fields)

GAMMA = 1.0 + 1.0 / np.sqrt(2.0)

#: Ranges of the plant's own parameters (one value for the whole batch). Positive where
#: the model divides by them (time constant, capacity, mass); wide, but finite.
PLANT_PARAMETER_SPECS: dict[str, ParameterSpec] = {
    'servo_time_constant': ParameterSpec(1e-5, 1.0, 'servo-valve time constant T_S, s'),
    'bulk_modulus': ParameterSpec(1e7, 1e11, 'bulk modulus B of the fluid, Pa'),
    'chamber_volume': ParameterSpec(1e-7, 0.1, 'chamber volume V_1 = V_2 at the centred rod,'
                                    ' m^3'),
    'rod_mass': ParameterSpec(1e-2, 1e4, 'rod + piston mass, kg'),
    'surface_mass': ParameterSpec(1e-3, 1e5, 'equivalent surface mass at the rod, kg'),
    'leakage': ParameterSpec(0.0, 1e-9, 'cross-port leakage C_l, m^3/(s Pa)'),
    'seal_friction': ParameterSpec(0.0, 1e5, 'Coulomb friction of the rod seals, N'),
    'sensor_bias': ParameterSpec(-1e-3, 1e-3, 'constant bias of the monitored position sensor'
                                 ' (the loop does not see it), m'),
    'sensor_scale': ParameterSpec(-0.1, 0.1, 'relative scale error of the monitored position'
                                  ' sensor (the loop does not see it)'),
    'load_rate': ParameterSpec(-1.0, 1.0, 'relative change of the aerodynamic load per second'
                               ' (a dynamic pressure that changes), 1/s'),
}
#: Ranges of the parameters that vary between flights (a value, or an array over the batch);
#: a :class:`~hydrofdi_ros.scenario.Scenario` carries them.
PER_FLIGHT_PARAMETER_SPECS: dict[str, ParameterSpec] = {
    'flow_gain_factor': ParameterSpec(0.5, 1.5, 'actual / nominal flow gain of the plant'),
    'damping_factor': ParameterSpec(0.5, 1.5, 'actual / nominal quadratic damping of the plant'),
    'viscous_friction': ParameterSpec(0.0, 1e5, 'viscous friction not in the Fault Model, N s/m'),
    'coulomb_friction': ParameterSpec(0.0, 1e4, 'Coulomb friction not in the Fault Model, N'),
}


@dataclass(frozen=True)
class PlantParameters:
    """
    Physical parameters of the full model beyond the reduced model's.

    Sources (public figures for A320-class aileron servo-controls):
    servo-valve time constant 1-3 ms; bulk modulus 1.0-1.5 GPa; chamber volumes
    about 7e-5 m³; equivalent surface mass at the rod up to about 1000 kg.
    The rod + piston mass, leakage and frictions are not public: chosen. The rod
    seals always rub (``seal_friction``, Coulomb, N): without any friction the
    hydraulic mode in the position loop is unstable at rest (+4 ± 463j 1/s),
    and 50 N makes it decay. ``sensor_bias`` and ``sensor_scale`` are the
    monitored sensor's calibration errors, which the loop does not see (a
    monitoring sensor apart from the loop's, such as the second coil of a dual
    LVDT): it reads (1 + sensor_scale)·x + sensor_bias, plus its noise.
    ``load_rate`` (1/s) scales the whole aerodynamic load (eq. 6 and F_0) by
    max(0, 1 + load_rate·t): a flight that accelerates or decelerates, where
    every other flight holds its dynamic pressure.
    Fields that vary between flights accept arrays over the batch. Values out of
    :data:`PLANT_PARAMETER_SPECS` or :data:`PER_FLIGHT_PARAMETER_SPECS` raise
    :class:`~hydrofdi_ros.parameters.ParameterError` naming the field.
    """

    servo_time_constant: float = 2e-3
    bulk_modulus: float = 1.2e9
    chamber_volume: float = 7e-5
    rod_mass: float = 10.0
    surface_mass: float = 800.0
    leakage: float = 1e-14
    seal_friction: float = 50.0
    sensor_bias: float = 0.0
    sensor_scale: float = 0.0
    load_rate: float = 0.0
    flow_gain_factor: float | np.ndarray = 1.0
    damping_factor: float | np.ndarray = 1.0
    viscous_friction: float | np.ndarray = 0.0
    coulomb_friction: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        validate_fields(self, PLANT_PARAMETER_SPECS)
        for name, spec in PER_FLIGHT_PARAMETER_SPECS.items():
            object.__setattr__(self, name, check_array_range(name, getattr(self, name), spec))

    def monitored(self, position: np.ndarray) -> np.ndarray:
        """Return what the monitored sensor reads at the rod position x (m), before its noise."""
        return (1.0 + self.sensor_scale) * position + self.sensor_bias


def load_scale(plant: PlantParameters, t: float | np.ndarray) -> float | np.ndarray:
    """Return the aerodynamic load's scale at time t (s): max(0, 1 + load_rate·t)."""
    return np.maximum(0.0, 1.0 + plant.load_rate * np.asarray(t, dtype=float))[()]


@dataclass(frozen=True)
class PlantRun:
    """Noise-free samples of a plant simulation."""

    t: np.ndarray             #: sample stamps (s), shape (n,)
    position: np.ndarray      #: true rod position at the stamps (m), shape (batch, n)
    disconnected: np.ndarray  #: ground truth per sample, shape (batch, n)


class _Plant:
    """Right-hand side and Jacobian of the full model for one batch."""

    def __init__(self, actuator: ActuatorParameters, plant: PlantParameters,
                 load: AeroLoad, batch: int) -> None:
        a = actuator
        self.a, self.p, self.load = a, plant, load
        ones = np.ones(batch)
        self.kci = a.flow_gain * plant.flow_gain_factor * ones
        self.kd = a.damping_coefficient * plant.damping_factor * ones
        self.bv = plant.viscous_friction * ones
        self.fc = (plant.coulomb_friction + plant.seal_friction) * ones
        self.connected = np.ones(batch, dtype=bool)
        self.load_scale = 1.0

    def mass(self) -> np.ndarray:
        return self.p.rod_mass + np.where(self.connected, self.p.surface_mass, 0.0)

    def load_force(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.where(self.connected, self.load_scale * self.load.force(x, v), 0.0)

    def flow(self, xs: np.ndarray, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Valve flow per unit area (m/s) and the square-root term."""
        drive = (np.maximum(self.a.supply_pressure - np.sign(xs) * dp, 1.0)
                 / self.a.reference_pressure)
        root = np.sqrt(drive)
        return self.kci * xs * root, root

    def inverse_capacity(self, x: np.ndarray) -> np.ndarray:
        s, v0, b = self.a.piston_area, self.p.chamber_volume, self.p.bulk_modulus
        return b / (v0 + s * x) + b / (v0 - s * x)

    def friction(self, v: np.ndarray) -> np.ndarray:
        return self.kd * v * np.abs(v) + self.bv * v + self.fc * np.tanh(v / VELOCITY_SCALE)

    def rhs(self, z: tuple[np.ndarray, ...], u: np.ndarray) -> tuple[np.ndarray, ...]:
        xs, dp, v, x = z
        a = self.a
        i = np.clip(a.position_gain * (u - x), -a.control_input_limit, a.control_input_limit)
        q, _ = self.flow(xs, dp)
        s = a.piston_area
        return ((i - xs) / self.p.servo_time_constant,
                (s * q - s * v - self.p.leakage * dp) * self.inverse_capacity(x),
                (s * dp - self.friction(v) - self.load_force(x, v)) / self.mass(),
                v)

    def jacobian(self, z: tuple[np.ndarray, ...], u: np.ndarray) -> dict[str, np.ndarray]:
        """
        Return the non-zero Jacobian entries, omitting the weak dependence of C_H on x.

        Order of the state: (x_s, ΔP, v, x); J[3][2] = 1.
        """
        xs, dp, v, x = z
        a, p = self.a, self.p
        s = a.piston_area
        unsat = np.abs(a.position_gain * (u - x)) < a.control_input_limit
        _, root = self.flow(xs, dp)
        c = self.inverse_capacity(x)
        m = self.mass()
        th = np.tanh(v / VELOCITY_SCALE)
        dfx, dfv = self.load.slopes(x, v)
        dfx = np.where(self.connected, self.load_scale * dfx, 0.0)
        dfv = np.where(self.connected, self.load_scale * dfv, 0.0)
        return {
            '00': np.full(xs.shape, -1.0 / p.servo_time_constant),
            '03': np.where(unsat, -a.position_gain / p.servo_time_constant, 0.0),
            '10': s * self.kci * root * c,
            '11': -(s * self.kci * np.abs(xs) / (2.0 * a.reference_pressure * root)
                    + p.leakage) * c,
            '12': -s * c,
            '21': s / m,
            '22': -(2.0 * self.kd * np.abs(v) + self.bv
                    + self.fc * (1.0 - th * th) / VELOCITY_SCALE + dfv) / m,
            '23': -dfx / m,
        }

    def jacobian_matrix(self, z: tuple[np.ndarray, ...], u: np.ndarray) -> np.ndarray:
        """Return the Jacobian as (batch, 4, 4) matrices, for external solvers and analysis."""
        entries = self.jacobian(z, u)
        jac = np.zeros((z[0].shape[0], 4, 4))
        for key, value in entries.items():
            jac[:, int(key[0]), int(key[1])] = value
        jac[:, 3, 2] = 1.0
        return jac

    def initial_state(self, u0: np.ndarray) -> tuple[np.ndarray, ...]:
        """Rest at the first command, the pressure holding the load, the valve feeding the leak."""
        a = self.a
        x0 = np.asarray(u0, dtype=float) * np.ones_like(self.kci)
        dp0 = self.load_force(x0, np.zeros_like(x0)) / a.piston_area
        root = np.sqrt(np.maximum(a.supply_pressure - np.abs(dp0), 1.0) / a.reference_pressure)
        xs0 = self.p.leakage * dp0 / (a.piston_area * self.kci * root)
        return (xs0, dp0, np.zeros_like(x0), x0 - xs0 / a.position_gain)


class _LinearSolve:
    """
    Solve (I - c J) k = r for the sparse Jacobian of :meth:`_Plant.jacobian`.

    The system is solved per batch element.
    """

    def __init__(self, j: dict[str, np.ndarray], c: float) -> None:
        self.c, self.j = c, j
        self.w00 = 1.0 - c * j['00']
        self.w11 = 1.0 - c * j['11']
        self.b0 = c * c * j['03'] / self.w00
        self.b1 = (c * j['10'] * self.b0 + c * j['12']) / self.w11
        self.den = 1.0 - c * j['22'] - c * j['21'] * self.b1 - c * c * j['23']

    def __call__(self, r: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        c, j = self.c, self.j
        a0 = (r[0] + c * j['03'] * r[3]) / self.w00
        a1 = (r[1] + c * j['10'] * a0) / self.w11
        k2 = (r[2] + c * j['21'] * a1 + c * j['23'] * r[3]) / self.den
        return (a0 + self.b0 * k2, a1 + self.b1 * k2, k2, r[3] + c * k2)


def simulate_plant(actuator: ActuatorParameters, plant: PlantParameters, load: AeroLoad,
                   command: np.ndarray, sample_period: float,
                   fault_time: float | np.ndarray = np.inf, max_step: float = 1e-3) -> PlantRun:
    """
    Simulate the full plant following ``command`` samples (batch, n), held over each sample.

    The rod position is sampled at t_k = k·sample_period before u_k is applied.
    ``fault_time`` (s, per condition; inf for none) disconnects the surface at
    the first sub-step boundary at or after it.
    """
    u = np.atleast_2d(np.asarray(command, dtype=float))
    batch, n = u.shape
    fault_time = np.broadcast_to(np.asarray(fault_time, dtype=float), (batch,))
    sys = _Plant(actuator, plant, load, batch)
    n_sub = max(1, int(np.ceil(sample_period / max_step - 1e-9)))
    h = sample_period / n_sub
    z = sys.initial_state(u[:, 0])
    t = np.arange(n) * sample_period
    x_out = np.empty((batch, n))
    disc = np.empty((batch, n), dtype=bool)
    for k in range(n):
        x_out[:, k] = z[3]
        sys.connected = t[k] < fault_time
        disc[:, k] = ~sys.connected
        uk = u[:, k]
        for j in range(n_sub):
            sys.connected = t[k] + j * h < fault_time
            sys.load_scale = load_scale(plant, t[k] + j * h)
            solve = _LinearSolve(sys.jacobian(z, uk), GAMMA * h)
            k1 = solve(sys.rhs(z, uk))
            f2 = sys.rhs(tuple(zi + h * ki for zi, ki in zip(z, k1)), uk)
            k2 = solve(tuple(fi - 2.0 * ki for fi, ki in zip(f2, k1)))
            z = tuple(zi + 1.5 * h * a1 + 0.5 * h * a2 for zi, a1, a2 in zip(z, k1, k2))
    return PlantRun(t=t, position=x_out, disconnected=disc)
