"""The server's return-map analysis as numpy results: fixed points, multipliers, sweeps.

Each function takes a server (an endpoint string, or an open wheelgait.Client to reuse its
session) and keyword arguments; `parameters` and `simulation` are dicts (or
wheelgait.config.Parameters / Simulation) validated like the environment config. Unset values
take Table I / II and the analysis tolerance 1e-10 (not the environment's 1e-8).

    fp = fixed_point("tcp://127.0.0.1:5555", solve_T_set=True, dtheta_minus=1.5)
    fp.T_set            # 1.1284205476...
    m = multipliers("tcp://127.0.0.1:5555", T_set=fp.T_set, guess=fp.states[0, [0, 2, 3]])
    s = sweep("tcp://127.0.0.1:5555", dtheta1_first=(0.8, 1.6, 50), T_set=(0.9, 1.3, 40))
    s.difference.shape  # (50, 40): rows dtheta1_first, columns T_set
"""
import contextlib
import dataclasses
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ._replies import outcome_names
from ._proto import pb
from .client import Client
from .config import Parameters, Simulation, _fill, _from_dict

NEWTON_KEYS = ("tolerance", "fd_step", "max_iterations", "max_step", "max_halvings",
               "periodic_tolerance")


@dataclass
class FixedPoint:
    """A period-n orbit of the return map."""

    converged: bool
    status: str  #: wheelgait::NewtonStatus, e.g. "converged"
    message: str
    iterations: int
    residual: float
    period: int
    T_set: float  #: [s]
    dtheta_minus: float  #: [rad/s]
    states: np.ndarray  #: (period, 4) post-impact [θ1, θ2, θ̇1, θ̇2] per orbit point
    periods: np.ndarray  #: (period,) stride times [s]
    early_contact: np.ndarray  #: (period,) bool


@dataclass
class Multipliers:
    """The linearized return map at an orbit."""

    orbit: FixedPoint
    jacobian: np.ndarray  #: (3, 3) of the map on (θ1, θ̇1, θ̇2)
    eigenvalues: np.ndarray  #: (3,) complex
    multiplier_1d: Optional[float]  #: of the 1-D map θ̇1 -> θ̇1, when defined
    spectral_radius: float
    stable: bool


@dataclass
class Sweep:
    """One stride from every point of a dtheta1_first x T_set grid (Fig. 3 / 4); every array is
    (n_dtheta1_first, n_T_set)."""

    dtheta1_first: np.ndarray  #: θ̇1^(1) [rad/s]
    T_set: np.ndarray  #: [s]
    outcome: np.ndarray  #: names: "impact", "lift_off", ...
    early_contact: np.ndarray  #: bool
    dtheta1_second: np.ndarray  #: θ̇1^(2) [rad/s]
    difference: np.ndarray  #: θ̇1^(2) - θ̇1^(1) [rad/s]
    period: np.ndarray  #: [s]
    fz_min: np.ndarray  #: [N]


@contextlib.contextmanager
def _client(server, timeout, request_timeout):
    if isinstance(server, Client):
        yield server
    else:
        from ._common import resolve_endpoint

        client = Client(resolve_endpoint(server), timeout=timeout,
                        request_timeout=request_timeout)
        try:
            yield client
        finally:
            client.close()


def _common_fields(message, parameters, simulation):
    if parameters is not None:
        _fill(message.parameters, _from_dict(Parameters, _as_dict(parameters), "parameters."),
              "parameters")
    if simulation is not None:
        _fill(message.simulation, _from_dict(Simulation, _as_dict(simulation), "simulation."),
              "simulation")


def _as_dict(value):
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value


def _fixed_point_request(T_set, guess, solve_T_set, dtheta_minus, period, parameters,
                         simulation, newton):
    request = pb.FixedPointRequest(period=int(period), solve_T_set=bool(solve_T_set))
    _common_fields(request, parameters, simulation)
    if newton:
        for key, value in newton.items():
            if key not in NEWTON_KEYS:
                raise ValueError("unknown newton option %r; allowed: %s" %
                                 (key, ", ".join(NEWTON_KEYS)))
            setattr(request.newton, key, value)
    if solve_T_set:
        if guess is not None:
            raise ValueError("solve_T_set=True starts from the Eq. (20) state: no guess")
        request.dtheta_minus = float(dtheta_minus)
        if T_set is not None:
            request.T_set = float(T_set)
    else:
        if T_set is None:
            raise ValueError("a fixed point at fixed T_set needs T_set (or solve_T_set=True)")
        request.T_set = float(T_set)
        if guess is not None:
            guess = np.asarray(guess, dtype=np.float64)
            if guess.shape != (3,):
                raise ValueError("guess must be (theta1, dtheta1, dtheta2), got shape %s" %
                                 (guess.shape,))
            request.guess.extend(guess.tolist())
        request.dtheta_minus = float(dtheta_minus)
    return request


def _orbit(m):
    period = int(m.get("period", 0)) or 1
    states = m["states"]
    return FixedPoint(
        converged=bool(m.get("converged", False)), status=m.get("status", ""),
        message=m.get("message", ""), iterations=int(m.get("iterations", 0)),
        residual=float(m.get("residual", 0.0)), period=period, T_set=float(m.get("T_set", 0.0)),
        dtheta_minus=float(m.get("dtheta_minus", 0.0)),
        states=states.reshape(-1, 4) if states.size else np.zeros((0, 4)),
        periods=m["periods"], early_contact=m["early_contact"].astype(bool))


def fixed_point(server, *, T_set=None, guess=None, solve_T_set=False, dtheta_minus=1.5,
                period=1, parameters=None, simulation=None, newton=None, timeout=5.0,
                request_timeout=300.0):
    """A period-`period` orbit: at fixed T_set from guess (θ1, θ̇1, θ̇2) (default: the Eq. (20)
    start with dtheta_minus), or (solve_T_set=True) the T_set at which the Eq. (20) start with
    dtheta_minus returns to itself. -> FixedPoint (check .converged)."""
    request = _fixed_point_request(T_set, guess, solve_T_set, dtheta_minus, period, parameters,
                                   simulation, newton)
    with _client(server, timeout, request_timeout) as client:
        return _orbit(client.call("fixed_point", request, fast=True))


def multipliers(server, *, fd_step=None, T_set=None, guess=None, solve_T_set=False,
                dtheta_minus=1.5, period=1, parameters=None, simulation=None, newton=None,
                timeout=5.0, request_timeout=300.0):
    """Solves the orbit as fixed_point() does (it must converge: else InvalidArgument) and
    returns its multipliers (central differences with fd_step, default 1e-6)."""
    orbit = _fixed_point_request(T_set, guess, solve_T_set, dtheta_minus, period, parameters,
                                 simulation, newton)
    request = pb.MultipliersRequest(orbit=orbit)
    if fd_step is not None:
        request.fd_step = float(fd_step)
    with _client(server, timeout, request_timeout) as client:
        m = client.call("multipliers", request, fast=True)
    return Multipliers(
        orbit=_orbit(m["orbit"]), jacobian=m["jacobian"].reshape(3, 3),
        eigenvalues=m["eigenvalue_real"] + 1j * m["eigenvalue_imag"],
        multiplier_1d=m.get("multiplier_1d"), spectral_radius=float(m.get("spectral_radius", 0)),
        stable=bool(m.get("stable", False)))


def axis_values(name, value):
    """A sweep axis (min, max, n) checked: floats and a positive int, or ValueError naming it."""
    try:
        low, high, n = value
    except (TypeError, ValueError):
        raise ValueError("%s must be (min, max, n), got %r" % (name, value))
    if int(n) != n or n < 1:
        raise ValueError("%s: n must be a positive int, got %r" % (name, n))
    return (float(low), float(high), int(n))


def _axis(name, value):
    low, high, n = axis_values(name, value)
    return pb.SweepAxis(min=low, max=high, n=n)


def sweep(server, *, dtheta1_first, T_set, parameters=None, simulation=None, timeout=5.0,
          request_timeout=300.0):
    """One stride from each point of the grid dtheta1_first = (min, max, n) [rad/s] x
    T_set = (min, max, n) [s] (n = 1 for a single value, as Fig. 4). -> Sweep of 2-D arrays."""
    request = pb.SweepRequest(dtheta1_first=_axis("dtheta1_first", dtheta1_first),
                              T_set=_axis("T_set", T_set))
    _common_fields(request, parameters, simulation)
    shape = (request.dtheta1_first.n, request.T_set.n)
    with _client(server, timeout, request_timeout) as client:
        m = client.call("sweep", request, fast=True)
    return Sweep(
        dtheta1_first=m["dtheta1_first"].reshape(shape), T_set=m["T_set"].reshape(shape),
        outcome=outcome_names(m["outcome"]).reshape(shape),
        early_contact=m["early_contact"].astype(bool).reshape(shape),
        dtheta1_second=m["dtheta1_second"].reshape(shape),
        difference=m["difference"].reshape(shape), period=m["period"].reshape(shape),
        fz_min=m["fz_min"].reshape(shape))
