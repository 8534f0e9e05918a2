"""Reference trajectories x_r and dx_r/dt of the steering and diving planes.

The paper shows a step change in depth and a sinusoidal heading but gives no
numbers; the shapes and their parameters are ours (see the Reference FMU).
A scalar signal y(t) provides y and its first three derivatives:
  constant: y = offset
  steps:    y = offset + amplitude * square wave, switching at start_time and,
            if period > 0, every period after it; each switch passes through
            1/(tau s + 1)^3 in closed form, so y is three times differentiable
  sine:     y = offset + amplitude * sin(omega t + phase)
  steps_limited: the square wave of 'steps', each switch a transition of height
            |amplitude| within |y'| <= rate_limit, |y''| <= acceleration_limit and
            |y'''| <= jerk_limit = acceleration_limit / jerk_time: the time-optimal
            seven-segment profile (jerk +J, 0, -J, cruise, -J, 0, +J; LimitedTransition),
            piecewise cubic in closed form, so y, y', y'' are continuous and y''' is the
            exact (piecewise constant) jerk. A switch comes only after the previous
            transition has ended (period 0 or at least the transition's duration), so the
            limits hold at every instant. The limits are the ones a design leaves the
            fins for the reference (auv_cosim.design: 'auv-cosim design').
The plane references are trajectories of the nominal planes (eqs. 2-5), so that
sigma = 0 means x = x_r:
  steering x_r = [v_r, psi', psi],      dx_r = [v_r', psi'', psi']
  diving   x_r = [z''/c, z'/c, z],      dx_r = [z'''/c, z''/c, z'],  c = depth_sign * u0
(theta = z'/c follows from z' = c theta, eq. 4; q = theta'; the stern plane
acts on q' directly). The sway v_r is not free: eliminating the rudder between
the v' and r' rows of eq. (3) leaves the sway dynamics
  v' = p v + q1 r + q2 r',  p = a11 - b1 a21 / b2,  q1 = a12 - b1 a22 / b2,  q2 = b1 / b2,
stable for the NPS AUV II (p = -0.32 1/s at u0 = 1.8288 m/s). v_r is its
response to the heading: the steady-state sinusoid for 'sine'; for 'steps' and
'steps_limited' the exact response to each smoothed switch, from v_r = 0 before
the first one.
"""
import math

from auv_cosim.plant_fmu.common.summation import left_to_right_sum

SIGNAL_MODES = frozenset({"constant", "steps", "sine", "steps_limited"})
STEP_MODES = frozenset({"steps", "steps_limited"})  # the square waves
SETTLED = 60.0  # a response older than 60 time constants has settled to rounding
# A time this close before a switch is at it [s]. An importer may accumulate its communication points, t += h
# (Ecos: its fixed_step_algorithm's step returns currentTime + stepSize), which at h = 1e-3 puts t = 10 s at
# 10 - 1e-13 and t = 50 s at 50 - 3e-11: without this the switch would come one step late there. 1e-9 s is the
# 1e-6 of a 1e-3 s step within which the FMUs take a communication point for their own (auv_cosim.fmi.slave).
SWITCH_TIME_TOLERANCE = 1e-9
MAX_RECENT_SWITCHES = 100  # 'steps': switches summed per call at most (a shorter period is refused)
SHORTEST_PERIOD = SETTLED / MAX_RECENT_SWITCHES  # of a 'steps' signal, in time constants of its response


def _phi(x):
    """(phi1, phi2, phi3)(x), phi_k(x) = sum_n x^n / (n + k)!, so that int_0^D e^(p w) (D - w)^n dw
    = n! D^(n+1) phi_(n+1)(p D): the exponential-integrator functions phi1 = (e^x - 1)/x, phi2 = (phi1 - 1)/x,
    phi3 = (phi2 - 1/2)/x; by their series where that recurrence would cancel (|x| < 1/2)."""
    if abs(x) < 0.5:
        phi1 = phi2 = phi3 = 0.0
        term = 1.0  # x^n / n!
        for n in range(18):  # |x|^18 / 18! < 1e-21: the rest of the series is below rounding
            phi1 += term / (n + 1)
            phi2 += term / ((n + 1) * (n + 2))
            phi3 += term / ((n + 1) * (n + 2) * (n + 3))
            term *= x / (n + 1)
        return phi1, phi2, phi3
    phi1 = math.expm1(x) / x
    phi2 = (phi1 - 1.0) / x
    return phi1, phi2, (phi2 - 0.5) / x


class LimitedTransition:
    """A rise from 0 to height within |y'| <= rate, |y''| <= acceleration, |y'''| <= jerk, in the least time.

    The seven-segment profile of jerk-limited motion (as in K. D. Nguyen, T.-C. Ng, I.-M. Chen, "On
    algorithms for planning S-curve motion profiles", Int. J. Advanced Robotic Systems 5(1), 2008): jerk
    +J, 0, -J while the rate rises to its peak, 0 at the peak rate (cruise), -J, 0, +J while it falls back
    to 0. The peaks are the limits, or less when the height is too small to reach them. Each segment is a
    cubic in closed form, so y, y', y'' are continuous and y''' is the exact jerk.
    """

    def __init__(self, height, rate, acceleration, jerk):
        self.height = height  # >= 0, in the signal's unit
        self.knots = []  # (age, jerk, y, y', y'') at the start of each segment
        self.duration = 0.0  # s
        if height == 0.0:
            return
        peak_acceleration, peak_rate = self._peaks(height, rate, acceleration, jerk)
        t_jerk = peak_acceleration / jerk  # the acceleration's ramp [s]
        t_held = max(0.0, peak_rate / peak_acceleration - t_jerk)  # acceleration held at its peak [s]
        t_cruise = max(0.0, height / peak_rate - (t_jerk + peak_rate / peak_acceleration))  # at the peak rate [s]
        t = y = dy = ddy = 0.0
        for duration, j in ((t_jerk, jerk), (t_held, 0.0), (t_jerk, -jerk), (t_cruise, 0.0),
                            (t_jerk, -jerk), (t_held, 0.0), (t_jerk, jerk)):
            if duration > 0.0:
                self.knots.append((t, j, y, dy, ddy))
                y += duration * (dy + duration * (0.5 * ddy + duration * j / 6.0))
                dy += duration * (ddy + 0.5 * duration * j)
                ddy += duration * j
                t += duration
        self.duration = t

    @staticmethod
    def _peaks(height, rate, acceleration, jerk):
        """(peak acceleration, peak rate): the limits, or what a transition too short to reach them reaches."""
        peak_acceleration = acceleration if rate * jerk >= acceleration * acceleration else math.sqrt(rate * jerk)
        if rate * (rate / peak_acceleration + peak_acceleration / jerk) <= height:
            return peak_acceleration, rate  # both ramps of the rate fit: it cruises at the rate limit
        # below the rate limit: v (v / A + A / J) = height, the positive root in a form free of cancellation
        ramp = acceleration * acceleration / jerk
        peak_rate = 2.0 * acceleration * height / (ramp + math.sqrt(ramp * ramp + 4.0 * acceleration * height))
        if peak_rate >= ramp:
            return acceleration, peak_rate
        peak_acceleration = (0.5 * height * jerk * jerk) ** (1.0 / 3.0)  # below both: 2 A^3 / J^2 = height
        return peak_acceleration, peak_acceleration * peak_acceleration / jerk

    def at(self, s):
        """(y, y', y'', y''') at the age s of the transition: 0 before it, the height after it."""
        if s < 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if s >= self.duration:
            return self.height, 0.0, 0.0, 0.0
        for start, j, y, dy, ddy in reversed(self.knots):
            if s >= start:
                u = s - start
                return (y + u * (dy + u * (0.5 * ddy + u * j / 6.0)), dy + u * (ddy + 0.5 * u * j),
                        ddy + u * j, j)
        raise AssertionError("the first knot is at age 0")


def _check_limit(label, value):
    """ValueError unless value is a positive finite number."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ValueError(f"{label} = {value!r} must be positive and finite (0 < {label} < inf)")


class Signal:
    """y(t) and its first three derivatives for one of SIGNAL_MODES."""

    def __init__(self, mode, offset=0.0, amplitude=0.0, start_time=0.0, period=0.0, tau=1.0,
                 omega=0.0, phase=0.0, rate_limit=None, acceleration_limit=None, jerk_time=None, name=""):
        """name prefixes the parameter names in messages (name = "depth": depth_period = ...).

        rate_limit [unit/s], acceleration_limit [unit/s2] and jerk_time [s] (the time the acceleration takes
        to ramp to its limit: jerk limit = acceleration_limit / jerk_time) are for 'steps_limited', which
        needs them.
        """
        self.prefix = f"{name}_" if name else ""
        if mode not in SIGNAL_MODES:
            raise ValueError(f"mode {mode!r} is not one of {', '.join(sorted(SIGNAL_MODES))}")
        if mode == "steps" and not tau > 0.0:
            raise ValueError(f"filter time constant tau = {tau!r} must be positive")
        if mode in STEP_MODES and not period >= 0.0:
            raise ValueError(f"step period = {period!r} must not be negative")
        self.mode, self.offset, self.amplitude = mode, offset, amplitude
        self.start_time, self.period, self.tau, self.omega, self.phase = start_time, period, tau, omega, phase
        self.transition = None  # 'steps_limited': the LimitedTransition of every switch
        if mode == "steps":
            self.check_period(SETTLED * tau, f"{SHORTEST_PERIOD:g} time constants of 1/(tau s + 1)^3, "
                                              f"{self.prefix}tau = {tau!r} s")
        if mode == "steps_limited":
            self.transition = self._limited_transition(rate_limit, acceleration_limit, jerk_time)

    def _limited_transition(self, rate, acceleration, jerk_time):
        """The transition of each switch; ValueError if a limit is not positive or the period is too short."""
        for key, value in (("rate_limit", rate), ("acceleration_limit", acceleration), ("jerk_time", jerk_time)):
            _check_limit(self.prefix + key, value)
        _check_limit(f"the jerk limit {self.prefix}acceleration_limit / {self.prefix}jerk_time",
                     acceleration / jerk_time)
        transition = LimitedTransition(abs(self.amplitude), rate, acceleration, acceleration / jerk_time)
        if not math.isfinite(transition.duration):
            raise ValueError(f"{self.prefix}amplitude = {self.amplitude!r}: its transition within the limits "
                             "lasts longer than floating point counts")
        if 0.0 < self.period < transition.duration:
            raise ValueError(f"{self.prefix}period = {self.period!r} must be 0 (a single step) or at least "
                             f"{transition.duration:.6g} s, the duration of one transition of {abs(self.amplitude)!r} "
                             "within the rate, acceleration and jerk limits (a switch waits for the last one)")
        return transition

    def check_period(self, settled_time, explanation):
        """ValueError unless the steps switch at most MAX_RECENT_SWITCHES times while the response settles;
        explanation says where settled_time comes from."""
        shortest = settled_time / MAX_RECENT_SWITCHES
        if 0.0 < self.period < shortest:
            raise ValueError(f"{self.prefix}period = {self.period!r} must be 0 (a single step) or at least "
                             f"{shortest:.6g} s ({explanation})")

    def derivatives(self, t):
        """(y, y', y'', y''') at time t."""
        if self.mode == "constant":
            return self.offset, 0.0, 0.0, 0.0
        if self.mode == "sine":
            a, w = self.amplitude, self.omega
            angle = w * t + self.phase
            try:
                s, c = math.sin(angle), math.cos(angle)
            except ValueError:  # math.sin(inf): omega t overflowed
                raise ValueError(f"sin(omega t + phase) at t = {t!r} with omega = {w!r}: the angle overflows "
                                 "floating point") from None
            return self.offset + a * s, a * w * c, -a * w * w * s, -a * w * w * w * c
        if self.mode == "steps_limited":
            return self._limited_steps(t)
        return self._steps(t)

    def direction(self, sign):
        """+1 or -1: the way a 'steps_limited' switch of the given sign (+1: away from offset) moves y."""
        return sign if self.amplitude >= 0.0 else -sign

    def _limited_steps(self, t):
        """'steps_limited': the last switch's transition from the level it left (every earlier one has ended)."""
        count, last = self.switches(t, 0.0)
        if not count:
            return self.offset, 0.0, 0.0, 0.0
        sign, age = last[-1]
        y, dy, ddy, dddy = self.transition.at(age)
        way = self.direction(sign)
        return self.offset + self.amplitude * ((count - 1) % 2) + way * y, way * dy, way * ddy, way * dddy

    def switches(self, t, settled_time):
        """STEP_MODES: (number of switches up to t, [(sign, age)] of those younger than settled_time and of the
        last one); a switch within SWITCH_TIME_TOLERANCE after t counts, at age 0."""
        if t < self.start_time - SWITCH_TIME_TOLERANCE:
            return 0, []
        if self.period > 0.0:
            count = math.floor((t + SWITCH_TIME_TOLERANCE - self.start_time) / self.period) + 1
            oldest = max(0, count - 1 - math.ceil(settled_time / self.period))
        else:
            count, oldest = 1, 0
        return count, [(1.0 if k % 2 == 0 else -1.0, max(0.0, t - (self.start_time + k * self.period)))
                       for k in range(oldest, count)]

    def _steps(self, t):
        count, recent = self.switches(t, SETTLED * self.tau)
        a = 1.0 / self.tau
        a3 = a * a * a  # not a ** 3: float ** raises OverflowError where * gives inf (a finiteness check reports it)
        y = count % 2  # sum of the switch signs +1, -1, +1, ... once settled
        dy = ddy = dddy = 0.0
        for sign, s in recent:
            decay = math.exp(-a * s)
            a_s = a * s
            y -= sign * decay * (1.0 + a_s + 0.5 * a_s * a_s)
            dy += sign * a * decay * 0.5 * a_s * a_s
            ddy += sign * a3 * decay * (s - 0.5 * a * s * s)
            dddy += sign * a3 * decay * (1.0 - 2.0 * a_s + 0.5 * a_s * a_s)
        amp = self.amplitude
        return self.offset + amp * y, amp * dy, amp * ddy, amp * dddy


class SwayDynamics:
    """v' = p v + q1 r + q2 r': the nominal sway with the rudder eliminated (eq. 3)."""

    def __init__(self, a, b):
        if b[1] == 0.0:
            raise ValueError("b[2] = 0: the rudder does not reach the yaw rate")
        self.p = a[0][0] - b[0] * a[1][0] / b[1]
        self.q1 = a[0][1] - b[0] * a[1][1] / b[1]
        self.q2 = b[0] / b[1]
        if not self.p < 0.0:
            raise ValueError(f"sway dynamics pole p = {self.p!r} is not stable: no bounded v_r")
        self._sine = (None, 0.0, 0.0)  # (heading, Re G, Im G) of the last sine heading
        self._limited = (None, ())  # (transition, J at its knots) of the last 'steps_limited' heading

    def settled_time(self, heading):
        """Age after which the sway response to a switch of a STEP_MODES heading has settled to rounding."""
        if heading.mode == "steps_limited":
            return heading.transition.duration - SETTLED / self.p
        return SETTLED * max(heading.tau, -1.0 / self.p)

    def check_heading(self, heading):
        """ValueError if a STEP_MODES heading switches too often for the sway response to be summed."""
        if heading.mode == "steps":
            heading.check_period(self.settled_time(heading),
                                 f"{SHORTEST_PERIOD:g} time constants of the sway response (1/|p| = "
                                 f"{-1.0 / self.p:.3g} s), {heading.prefix}tau = {heading.tau!r} s")
        if heading.mode == "steps_limited":
            heading.check_period(self.settled_time(heading),
                                 f"{MAX_RECENT_SWITCHES} switches while the sway response settles: the "
                                 f"transition's {heading.transition.duration:.6g} s and {SETTLED:g}/|p| = "
                                 f"{-SETTLED / self.p:.6g} s, p the pole of the sway dynamics")

    def _sine_gain(self, heading):
        """G = A w (q1 + i w q2) / (i w - p): v_r = Re(G e^(i (w t + phase))), computed once per heading."""
        if self._sine[0] is not heading:
            w = heading.omega
            gain = heading.amplitude * w * complex(self.q1, w * self.q2) / complex(-self.p, w)
            self._sine = (heading, gain.real, gain.imag)
        return self._sine[1], self._sine[2]

    def response(self, heading, t, r, dr):
        """(v_r, v_r') driven by the heading signal, whose r = psi' and r' = psi'' at t are given."""
        if heading.mode == "constant":
            v = 0.0
        elif heading.mode == "sine":
            real, imaginary = self._sine_gain(heading)
            angle = heading.omega * t + heading.phase
            v = real * math.cos(angle) - imaginary * math.sin(angle)
        elif heading.mode == "steps_limited":
            _, recent = heading.switches(t, self.settled_time(heading))
            v = left_to_right_sum(heading.direction(sign) * self._limited_switch(heading.transition, s)
                                  for sign, s in recent)
        else:
            _, recent = heading.switches(t, self.settled_time(heading))
            v = heading.amplitude * left_to_right_sum(sign * self._switch(s, 1.0 / heading.tau) for sign, s in recent)
        return v, self.p * v + self.q1 * r + self.q2 * dr

    def _limited_switch(self, transition, s):
        """Sway response to one LimitedTransition of age s, from v = 0: v = q2 r(s) + (q1 + p q2) J(s),
        J(s) = int_0^s e^(p (s - x)) r(x) dx (the integration by parts of _switch), r = the transition's y'.

        On a segment starting at age t_k, r = r_k + a_k u + j_k u^2 / 2 (u = s - t_k), so
        J(s) = e^(p u) J(t_k) + r_k u phi1(p u) + a_k u^2 phi2(p u) + j_k u^3 phi3(p u) (see _phi); after the
        transition r = 0 and J decays as e^(p (s - duration)).
        """
        if s <= 0.0:
            return 0.0
        knots, j_at_knots = self._limited_table(transition)
        if s >= transition.duration:
            return (self.q1 + self.p * self.q2) * math.exp(self.p * (s - transition.duration)) * j_at_knots[-1]
        for (start, jerk, _, rate, acceleration), j_start in zip(reversed(knots), reversed(j_at_knots[:-1])):
            if s >= start:
                u = s - start
                j = self._segment_integral(j_start, u, rate, acceleration, jerk)
                r = rate + u * (acceleration + 0.5 * u * jerk)
                return self.q2 * r + (self.q1 + self.p * self.q2) * j
        raise AssertionError("the first knot is at age 0")

    def _segment_integral(self, j_start, u, rate, acceleration, jerk):
        """J at the age u into a segment that starts with J = j_start and r = rate + acceleration u + jerk u^2/2."""
        phi1, phi2, phi3 = _phi(self.p * u)
        return math.exp(self.p * u) * j_start + u * (rate * phi1 + u * (acceleration * phi2 + u * jerk * phi3))

    def _limited_table(self, transition):
        """(knots, J at every knot and at the end) of a transition, computed once per transition."""
        if self._limited[0] is not transition:
            knots = transition.knots
            ends = [start for start, *_ in knots[1:]] + [transition.duration]
            values = [0.0]
            for (start, jerk, _, rate, acceleration), end in zip(knots, ends):
                values.append(self._segment_integral(values[-1], end - start, rate, acceleration, jerk))
            self._limited = (transition, (knots, tuple(values)))
        return self._limited[1]

    def _switch(self, s, a):
        """Sway response to one unit switch of age s smoothed by 1/(s/a + 1)^3, from v = 0.

        r = g'(s) = a^3 s^2 / 2 e^(-a s); with r' = g'' and an integration by parts
        v = q2 g'(s) + (q1 + p q2) J(s),  J(s) = int_0^s e^(p (s - x)) g'(x) dx
          = a^3 / beta^3 [e^(p s) - e^(-a s) (1 + beta s + (beta s)^2 / 2)],  beta = a + p.
        """
        p, beta = self.p, a + self.p
        a_s = a * s  # products, not **: float ** raises OverflowError where * gives inf
        g1 = 0.5 * a * a_s * a_s * math.exp(-a_s)
        bs = beta * s
        if abs(bs) < 1e-3:  # the bracket is e^(-a s) ((beta s)^3 / 6 + (beta s)^4 / 24 + ...)
            j = a_s * a_s * a_s * math.exp(-a_s) * (1.0 / 6.0 + bs / 24.0 + bs * bs / 120.0)
        else:
            ratio = a / beta
            j = ratio * ratio * ratio * (math.exp(p * s) - math.exp(-a_s) * (1.0 + bs + 0.5 * bs * bs))
        return self.q2 * g1 + (self.q1 + p * self.q2) * j


def steering_reference(heading, sway, t):
    """(x_r, dx_r) of the steering plane [v r psi] from the heading signal."""
    psi, dpsi, ddpsi, _ = heading.derivatives(t)
    v, dv = sway.response(heading, t, dpsi, ddpsi)
    return (v, dpsi, psi), (dv, ddpsi, dpsi)


def diving_reference(depth, t, u0, depth_sign):
    """(x_r, dx_r) of the diving plane [q theta z] from the depth signal."""
    z, dz, ddz, dddz = depth.derivatives(t)
    c = depth_sign * u0
    return (ddz / c, dz / c, z), (dddz / c, ddz / c, dz)


class ReferenceModel:
    """Both plane references as a component model: no inputs; outputs x_r and dx_r/dt of the steering plane
    (v_r, r_r, psi_r, dv_r, dr_r, dpsi_r), then of the diving plane (q_r, theta_r, z_r, dq_r, dtheta_r, dz_r),
    at the end of each step (at the start time first)."""

    def __init__(self, heading, depth, sway, u0, depth_sign):
        self.heading, self.depth, self.sway, self.u0, self.depth_sign = heading, depth, sway, u0, depth_sign

    def at(self, t):
        return self.plane_at("steering", t) + self.plane_at("diving", t)

    def plane_at(self, plane, t):
        """x_r + dx_r/dt of one plane ("steering" or "diving") at t: the outputs of that plane, the other one not
        computed (each plane's reference depends on its own signal alone)."""
        if plane == "steering":
            x, dx = steering_reference(self.heading, self.sway, t)
        else:
            x, dx = diving_reference(self.depth, t, self.u0, self.depth_sign)
        return x + dx

    def start(self, t0, inputs):
        return self.at(t0)

    def step(self, t, h, inputs):
        return self.at(t + h)

    def save(self):
        return []

    def restore(self, state):
        pass
