"""Fin servo of the AUV: first-order lag -> rate limit -> deflection limit, integrated exactly.

One fin (rudder or stern plane) with angle delta [rad] and command c [rad]:

    delta' = sat_R((c - delta) / T),   |delta| <= L (the deflection stops)

sat_R clips to [-R, R]. The order of the chain is the design note's
(docs/design/fin-limited-design.md, "0.1 s lag -> 0.52 rad/s rate limit ->
+-0.349 rad"): the lag sets the wanted rate, the servo's rate limit caps it, and the
mechanical stops hold the angle inside +-L (the stops act on the angle itself, so the
fin leaves the stop as soon as the command comes back, with no actuator windup).

Under a command held over a step the solution is closed form (the whole step is
integrated exactly, whatever h):
- while |c - delta| > R T the fin ramps at the rate R towards c, for the time
  t_r = (|c - delta_0| - R T) / R;
- then the lag's exponential: c - delta(t) = (c - delta(t_r)) exp(-(t - t_r) / T);
  with T = 0 (no lag) the fin ramps at R until it reaches c and stays there;
- the trajectory is monotone towards c, so the stops clip it: if c lies beyond +-L the
  fin stops at the limit at the time it reaches it (from the ramp or from the
  exponential, whichever phase that falls in).
``step`` also returns the exact mean of the angle over the step, the input that drives
the plane's zero-order-hold map (auv_cosim.plant_fmu.auv_plant.model.AuvPlane): the fin angle is
then exact at every communication point and the plane state is second-order accurate
in h (the mean captures the integral of delta; what remains is int e^(A(h-s)) b
(delta(s) - mean) ds = O(h^3 |A b| |delta'|) per step, O(h^2) over a run).

Defaults of the AuvPlant FMU: R = 0.52 rad/s (30 deg/s, a common AUV fin-servo slew
rate, also the design note's figure) and T = 0.1 s (the fin time constant T_delta of
Fossen's REMUS 100 model, PythonVehicleSimulator remus100.py, in its recent versions;
early versions had 1.0 s). Plain Python, stdlib math only; a step allocates nothing.
"""
import math


def _sign(value):
    return 1.0 if value > 0.0 else -1.0 if value < 0.0 else 0.0


class FinActuator:
    """One fin: lag T, rate limit R, stops at +-L, angle saved and restored with the plant."""

    def __init__(self, limit, rate_limit, time_constant, angle=0.0):
        """limit L [rad] in (0, inf), rate_limit R [rad/s] in (0, inf), time_constant T [s] in [0, inf)
        (0: no lag), angle: the initial fin angle [rad], clipped to the stops."""
        for name, value, low in (("fin_limit", limit, "0 <"), ("fin_rate_limit", rate_limit, "0 <")):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} = {value!r} must be positive and finite ({low} {name} < inf)")
        if not (math.isfinite(time_constant) and time_constant >= 0.0):
            raise ValueError(f"fin_time_constant = {time_constant!r} must be non-negative and finite "
                             "(0 <= fin_time_constant < inf; 0: no lag)")
        self.limit = limit  # L, rad
        self.rate_limit = rate_limit  # R, rad/s
        self.time_constant = time_constant  # T, s
        self.ramp_band = rate_limit * time_constant  # R T, rad: beyond it the rate limit binds
        self.angle = self.clip(angle)  # delta, rad, in [-L, L]

    def clip(self, value):
        limit = self.limit
        return limit if value > limit else -limit if value < -limit else value

    # -- the free trajectory towards c from delta_0 (no stops) ---------------------------------
    def _ramp_time(self, gap):
        """t_r: how long the rate limit binds for an initial gap |c - delta_0|."""
        return (gap - self.ramp_band) / self.rate_limit if gap > self.ramp_band else 0.0

    def _free_angle(self, delta0, command, t):
        """delta(t) of the rate-limited lag from delta0 under the held command."""
        gap, direction = abs(command - delta0), _sign(command - delta0)
        ramp = self._ramp_time(gap)
        if t <= ramp:
            return delta0 + direction * self.rate_limit * t
        if self.time_constant == 0.0:
            return command
        remaining = min(gap, self.ramp_band)  # |c - delta| when the exponential starts
        return command - direction * remaining * math.exp(-(t - ramp) / self.time_constant)

    def _free_integral(self, delta0, command, t):
        """int_0^t delta(s) ds of the free trajectory, in closed form."""
        gap, direction = abs(command - delta0), _sign(command - delta0)
        ramp = self._ramp_time(gap)
        ramping = min(t, ramp)
        integral = delta0 * ramping + 0.5 * direction * self.rate_limit * ramping * ramping
        tail = t - ramping
        if tail > 0.0:
            integral += command * tail
            if self.time_constant > 0.0:
                remaining = min(gap, self.ramp_band)
                integral += direction * remaining * self.time_constant * math.expm1(-tail / self.time_constant)
        return integral

    def _time_to_reach(self, delta0, command, level):
        """When the free trajectory reaches level, strictly between delta0 and the command (or at delta0)."""
        gap, distance = abs(command - delta0), abs(level - delta0)
        ramp = self._ramp_time(gap)
        if distance <= self.rate_limit * ramp:  # on the ramp (always, when T = 0: the ramp reaches c)
            return distance / self.rate_limit
        remaining = min(gap, self.ramp_band)
        return ramp + self.time_constant * math.log(remaining / abs(command - level))

    # -- one communication step -----------------------------------------------------------------
    def step(self, command, h):
        """Move the fin over h [s] under the held command [rad]; the mean angle over the step [rad].

        The angle at the end of the step is left in ``angle``. Both are exact (closed form above);
        the final clip only guards against rounding at the stops.
        """
        delta0 = self.angle
        stop = self.limit if command > self.limit else -self.limit if command < -self.limit else None
        hit = self._time_to_reach(delta0, command, stop) if stop is not None else h
        if hit < h:
            integral = self._free_integral(delta0, command, hit) + stop * (h - hit)
            self.angle = stop
        else:
            integral = self._free_integral(delta0, command, h)
            self.angle = self.clip(self._free_angle(delta0, command, h))
        return self.clip(integral / h)

    def save(self):
        return self.angle

    def restore(self, angle):
        self.angle = angle
