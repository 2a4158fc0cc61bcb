"""PIDCompact auto-tuning: the pretuning step test and the fine-tuning relay test.

Both are pure state machines fed once per PID algorithm sample with the process value,
the setpoint and the sample time; they return the output to apply. The block wraps them
(mode handling, error reaction, gain hand-over); the rule formulas are in ``pid_rules``.

Pretuning (``Pretuner``, phases as PID_Compact's ``SUT.State``):

- 100: hold the output for ``noise_samples`` samples; the PV's scatter about a straight
  line through them is the noise σ.
  The PV must be at least ``min_distance`` · (PV range) away from the setpoint (else
  ErrorBits 0008h: "start fine tuning instead"), and the output limits must leave room
  for a step toward the setpoint (else 0080h; also when the PV then moves away from the
  setpoint: the control logic does not match the process).
- 200: step the output to the limit toward the setpoint; track the PV slope (least
  squares over a window that widens with the noise measured in phase 100, up to
  31 samples) and find the inflection point (the point of maximum slope: the slope falls
  below 90 % of its maximum).
- 300: keep the step until the slope has decayed below 30 % of the maximum or the PV has
  covered ``stop_fraction`` of the way to the setpoint (it never overshoots the setpoint).
  Delay time ``Tu`` is where the tangent at the inflection point crosses the starting PV;
  the slope's decay after the inflection point gives the time constant
  T = (y_end − y_i) / (S − slope_end) (exact for an exponential decay), hence the final
  value, the process gain Ks and the rise time Tg = (y_final − y_0) / S. A slope that has
  not decayed by 10 % means an integrating process (Tg is None; warning 0001h
  "inflection point not found").
- 9900: done; 1: failed.

Fine tuning (``FineTuner``, phases as PID_Compact's ``TIR.State``):

- 300: reach the setpoint, with the block's PID law (started from automatic or after a
  pretuning) or, with ``run_in``, with the full output toward the setpoint.
- 400: relay around the setpoint, output = bias ± d, with hysteresis (3 σ of the PV
  noise seen in the first samples of phase 300, at least 0.1 % of the PV range, unless
  configured). After each period the bias becomes the period's mean output, so the
  relay turns symmetric (equal on and off times) about the output that holds the
  setpoint; if the PV does not come back across the setpoint, the bias moves by d, with
  waits that double. The first harmonics of PV and output over a period give the
  process frequency response G(jω) at ω = 2π / period (exact for a linear process in
  periodic steady state, unlike the describing-function estimate 4d / (π a)). When three
  periods agree within 3 % and the relay is symmetric, Ku = 1 / |G(jω)|, Pu = period.
- 500: gains from the rule; 9900: done; 1: failed (0004h: no steady oscillation within
  ``max_periods`` periods; 0100h: the rule gave invalid gains).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field

from .pid_params import (
    ERR_FINE_OSCILLATION,
    ERR_INVALID_TUNING_RESULT,
    ERR_PRETUNE_OUTPUT_LIMITS,
    ERR_PRETUNE_TOO_CLOSE,
    ERR_TUNING_TIMEOUT,
    WARN_NO_INFLECTION,
)
from .pid_rules import (
    FineTuneRule,
    PretuneRule,
    chr_gains,
    relay_gains,
)

RUNNING, DONE, FAILED = 0, 9900, 1
SLOPE_WINDOW_MAX = 31  # samples
NOISE_SAMPLES = 10


@dataclass(frozen=True, slots=True)
class StepModel:
    """What the step test found. Times in s; slope in PV units / (output unit · s)."""

    Tu: float
    Tg: float | None  # None: integrating process
    Ks: float | None  # PV units per output unit; None: integrating
    slope_per_unit: float
    u_steady: float  # output estimated to hold the setpoint


@dataclass(frozen=True, slots=True)
class TuneLimits:
    """What a tuner must know about the loop. ``direction`` is +1 when a larger output
    raises the PV (normal control logic) and -1 when it lowers it (InvertControl)."""

    out_lo: float
    out_hi: float
    pv_lo: float
    pv_hi: float
    direction: int = 1
    timeout_s: float = 3600.0


@dataclass(slots=True)
class Pretuner:
    """Step-response pretuning. Feed ``step`` once per algorithm sample."""

    limits: TuneLimits
    u0: float  # output before the test
    rule: PretuneRule = "PID"
    noise_samples: int = 10
    min_distance: float = 0.3
    stop_fraction: float = 0.7
    phase: int = 100
    status: int = RUNNING
    error_bits: int = 0
    warning_bits: int = 0
    progress: float = 0.0
    model: StepModel | None = None
    gains: tuple[float, float, float] | None = None
    _t: float = 0.0
    _samples: list[tuple[float, float]] = field(default_factory=list)  # (t, pv)
    _y0: float = 0.0
    _sigma: float = 0.0
    _u_step: float = 0.0
    _t_step: float = 0.0
    _hist: list[tuple[float, float]] = field(default_factory=list)  # recent (t, pv)
    _s_max: float = 0.0
    _t_i: float = 0.0
    _y_i: float = 0.0
    _slope: float = 0.0
    _dt: float = 0.0

    @property
    def sigma(self) -> float:
        return self._sigma

    def step(self, pv: float, sp: float, dt: float) -> float:
        self._t += dt
        self._dt = dt
        if self.status != RUNNING:
            return self.u0 if self.status == FAILED else self._u_step
        if self._t > self.limits.timeout_s:
            return self._fail(ERR_TUNING_TIMEOUT)
        if self.phase == 100:
            return self._measure_noise(pv, sp)
        return self._track_step(pv, sp)

    def _fail(self, bits: int) -> float:
        self.error_bits |= bits
        self.status = FAILED
        self.phase = 1
        return self.u0

    def _measure_noise(self, pv: float, sp: float) -> float:
        self._samples.append((self._t, pv))
        self.progress = 10.0 * len(self._samples) / self.noise_samples
        if len(self._samples) < self.noise_samples:
            return self.u0
        # a straight line through the samples: its scatter is the noise, its end the PV
        # at the step (a slow drift is not mistaken for noise)
        slope, t_m, y_m = _fit(self._samples)
        res = [y - (y_m + slope * (t - t_m)) for t, y in self._samples]
        self._sigma = math.sqrt(sum(r * r for r in res) / (len(res) - 2))
        mean = self._y0 = y_m + slope * (self._t - t_m)
        lim = self.limits
        if abs(sp - mean) <= self.min_distance * (lim.pv_hi - lim.pv_lo):
            return self._fail(ERR_PRETUNE_TOO_CLOSE)
        up = (sp > mean) == (lim.direction > 0)
        self._u_step = lim.out_hi if up else lim.out_lo
        if abs(self._u_step - self.u0) < 0.1 * (lim.out_hi - lim.out_lo):
            return self._fail(ERR_PRETUNE_OUTPUT_LIMITS)
        self.phase = 200
        self._t_step = self._t
        self._hist = []
        return self._u_step

    def _track_step(self, pv: float, sp: float) -> float:
        t = self._t - self._t_step  # time since the step was first output
        sign = 1.0 if sp > self._y0 else -1.0
        travel = sign * (pv - self._y0)
        span = abs(sp - self._y0)
        # decisions wait until the PV has clearly answered the step
        moved = travel > max(3.0 * self._sigma, 0.05 * span)
        self._hist.append((t, pv))
        if len(self._hist) > SLOPE_WINDOW_MAX:
            del self._hist[0]
        if len(self._hist) >= 2:
            slope, t_c, y_c = self._slope_fit()
            slope *= sign
            self._slope = slope
            if slope > self._s_max:
                self._s_max = slope
                self._t_i, self._y_i = t_c, y_c
            elif self.phase == 200 and slope < 0.9 * self._s_max and moved:
                self.phase = 300
        if travel < -0.1 * span:  # moving away: the output acts the other way round
            return self._fail(ERR_PRETUNE_OUTPUT_LIMITS)
        stop = travel >= self.stop_fraction * span
        decayed = self.phase == 300 and self._slope < 0.3 * self._s_max
        self.progress = 10.0 + 80.0 * min(1.0, travel / (self.stop_fraction * span))
        if stop or decayed:
            return self._finish(sp, pv)
        return self._u_step

    def _slope_fit(self) -> tuple[float, float, float]:
        """PV slope by least squares over the last w samples, and the window's centre
        (t, pv). Without noise w = 2 (the last two samples); with noise σ the smallest w
        whose slope scatter, σ·sqrt(12 / (w (w² − 1))) / h, is within 2 % of the slope."""
        hist = self._hist
        w = 2
        if self._sigma > 0:
            h = (hist[-1][0] - hist[0][0]) / (len(hist) - 1)
            rough = abs(_fit(hist)[0])
            w = len(hist)
            for cand in range(3, len(hist) + 1):
                if self._sigma * math.sqrt(12.0 / (cand * (cand * cand - 1))) / h <= 0.02 * rough:
                    w = cand
                    break
        return _fit(hist[-w:])

    def _finish(self, sp: float, pv: float) -> float:
        s_max = self._s_max
        du = abs(self._u_step - self.u0)
        if not s_max > 0:
            return self._fail(ERR_INVALID_TUNING_RESULT)
        sign = 1.0 if sp > self._y0 else -1.0
        y_i = sign * (self._y_i - self._y0)  # travel at the inflection point
        y_end = sign * (pv - self._y0)
        # The controller adds half a sample of delay (zero-order hold) to what the step saw.
        tu = max(self._t_i - y_i / s_max, 0.0) + 0.5 * self._dt
        tg: float | None = None
        ks: float | None = None
        u_steady = self.u0
        if self._slope < 0.9 * s_max:
            time_const = (y_end - y_i) / (s_max - self._slope)
            final = y_i + s_max * time_const
            tg = final / s_max
            ks = final / du
            gap = abs(sp - self._y0)
            u_steady = self.u0 + math.copysign(gap / ks, self._u_step - self.u0)
            u_steady = min(self.limits.out_hi, max(self.limits.out_lo, u_steady))
        else:
            self.warning_bits |= WARN_NO_INFLECTION
        try:
            self.gains = chr_gains(s_max / du, tu, tg, self.rule)
        except ValueError:
            return self._fail(ERR_INVALID_TUNING_RESULT)
        self.model = StepModel(tu, tg, ks, s_max / du, u_steady)
        self.status = DONE
        self.phase = DONE
        self.progress = 100.0
        return u_steady


def _fit(points: list[tuple[float, float]]) -> tuple[float, float, float]:
    """Least-squares line through (t, y) points: (slope, mean t, mean y)."""
    n = len(points)
    t_m = sum(p[0] for p in points) / n
    y_m = sum(p[1] for p in points) / n
    stt = sum((p[0] - t_m) ** 2 for p in points)
    sty = sum((p[0] - t_m) * (p[1] - y_m) for p in points)
    return sty / stt, t_m, y_m


@dataclass(slots=True)
class FineTuner:
    """Relay fine tuning. ``step`` takes the output the PID law would give now (used to
    reach the setpoint before the relay starts) and returns the output to apply."""

    limits: TuneLimits
    rule: FineTuneRule = "automatic"
    amplitude: float = 10.0  # relay amplitude d, output units
    hysteresis: float = 0.0  # PV units; 0: automatic (see _hyst)
    run_in: bool = False  # reach the setpoint with the full output, not the PID law
    u0: float = 0.0  # output before tuning: the relay bias after a run-in
    max_periods: int = 12
    phase: int = 300
    status: int = RUNNING
    error_bits: int = 0
    progress: float = 0.0
    Ku: float = 0.0
    Pu: float = 0.0
    gains: tuple[float, float, float] | None = None
    bias: float = 0.0
    _t: float = 0.0
    _e0: float | None = None  # error when the approach started (signed)
    _d: float = 0.0
    _eps: float = 0.0
    _high: bool = True
    _t_switch: list[float] = field(default_factory=list)  # times the relay went high
    _t_low: float = 0.0  # time the relay went low in the current period
    _u_hold: float = 0.0
    sigma: float = 0.0  # PV noise, from the first samples of the approach
    _noise: list[tuple[float, float]] = field(default_factory=list)
    _t_relay: float = 0.0  # time the relay started
    _t_last: float = 0.0  # time of the last relay switch (or bias move)
    _moves: int = 0  # bias moves since the last switch
    _period: list[tuple[float, float, float]] = field(default_factory=list)  # (t, pv, u)
    _cycles: list[tuple[float, float, float]] = field(default_factory=list)  # (P, |G|, asym)

    def step(
        self, pv: float, sp: float, u_law: float, dt: float, u_hold: float | None = None
    ) -> float:
        """``u_law``: the PID law's output now; ``u_hold``: its estimate of the output that
        holds the PV (the law without its derivative part), the relay's first bias."""
        self._t += dt
        self._u_hold = u_law if u_hold is None else u_hold
        if self.status != RUNNING:
            return self.bias
        if self._t > self.limits.timeout_s:
            return self._fail(ERR_TUNING_TIMEOUT, u_law)
        e = (sp - pv) * self.limits.direction  # > 0: the output must rise
        if self.phase == 300:
            return self._approach(pv, sp, e, u_law)
        return self._relay(pv, e, dt)

    def _approach(self, pv: float, sp: float, e: float, u_law: float) -> float:
        if self._e0 is None:
            self._e0 = e
        if len(self._noise) < NOISE_SAMPLES:  # PV scatter about a straight line
            self._noise.append((self._t, pv))
            if len(self._noise) == NOISE_SAMPLES:
                slope, t_m, y_m = _fit(self._noise)
                res = [y - (y_m + slope * (t - t_m)) for t, y in self._noise]
                self.sigma = math.sqrt(sum(r * r for r in res) / (len(res) - 2))
        e0 = abs(self._e0) or 1.0
        self.progress = 20.0 * max(0.0, 1.0 - abs(e) / e0)
        if self.run_in:
            crossed = e == 0.0 or (e > 0) != (self._e0 > 0)
            if not crossed:
                return self.limits.out_hi if e > 0 else self.limits.out_lo
            return self._start_relay(pv, sp, self.u0)
        if abs(e) <= max(self._hyst(), 0.01 * e0):
            return self._start_relay(pv, sp, self._u_hold)
        return u_law

    def _hyst(self) -> float:
        """The relay hysteresis: as configured, else 3 σ of the PV noise and at least
        0.1 % of the PV range."""
        lim = self.limits
        if self.hysteresis > 0:
            return self.hysteresis
        return max(3.0 * self.sigma, 1e-3 * (lim.pv_hi - lim.pv_lo))

    def _fail(self, bits: int, u: float) -> float:
        self.error_bits |= bits
        self.status = FAILED
        self.phase = 1
        return u

    def _start_relay(self, pv: float, sp: float, u_start: float) -> float:
        lim = self.limits
        self._d = min(self.amplitude, 0.5 * (lim.out_hi - lim.out_lo))
        # A bias at a limit leaves no room for the relay; the bias correction moves it on.
        self.bias = min(lim.out_hi - self._d, max(lim.out_lo + self._d, u_start))
        self._eps = self._hyst()
        self.phase = 400
        self._high = (sp - pv) * lim.direction > 0
        self._t_switch = []
        self._t_relay = self._t_last = self._t
        return self._out()

    def _out(self) -> float:
        u = self.bias + (self._d if self._high else -self._d)
        return min(self.limits.out_hi, max(self.limits.out_lo, u))

    def _relay(self, pv: float, e: float, h: float) -> float:
        if not self._high and e > self._eps:
            self._high = True
            self._on_period_start(pv)
            self._t_last, self._moves = self._t, 0
        elif self._high and e < -self._eps:
            self._high = False
            self._t_low = self._t_last = self._t
            self._moves = 0
        elif self._t - self._t_last > self._stall_time(h) * 2.0**self._moves:
            # The PV does not come back across the setpoint: the bias is too far off for
            # the relay amplitude. Move it one amplitude toward the side that is needed,
            # waiting twice as long before each further move.
            lim = self.limits
            self.bias += self._d if self._high else -self._d
            self.bias = min(lim.out_hi - self._d, max(lim.out_lo + self._d, self.bias))
            self._t_last = self._t
            self._moves += 1
        done = len(self._cycles)
        if self.status != RUNNING:  # converged at this switch: progress stays at 100
            return self.bias
        self.progress = 20.0 + 75.0 * min(1.0, done / 4)
        if done >= self.max_periods:
            return self._fail(ERR_FINE_OSCILLATION, self.bias)
        u = self._out()
        self._period.append((self._t, pv, u))
        return u

    def _on_period_start(self, pv: float) -> None:
        t = self._t
        if self._t_switch:
            t0 = self._t_switch[-1]
            period = t - t0
            try:
                response = first_harmonic_ratio(self._period, t, pv)
            except ZeroDivisionError:  # an output without a fundamental: not a relay period
                response = 0j
            t_high = self._t_low - t0
            # The mean output of a period holds the PV at its mean: the next bias, so that
            # the relay becomes symmetric (equal on and off times).
            asym = (2.0 * t_high - period) / period
            self._cycles.append((period, abs(response), asym))
            lim = self.limits
            self.bias += self._d * asym
            self.bias = min(lim.out_hi - self._d, max(lim.out_lo + self._d, self.bias))
            self._check_converged()
        self._t_switch.append(t)
        self._period = []

    def _stall_time(self, h: float) -> float:
        """How long a relay half-period may last before the bias is moved: three times
        the longest recent period; before the first period, as long as the tuning ran
        until the relay started (the only time scale of the process known then), and
        never less than 20 samples."""
        if self._cycles:
            return max(20.0 * h, 3.0 * max(c[0] for c in self._cycles[-3:]))
        return max(20.0 * h, self._t_relay)

    def _check_converged(self) -> None:
        """Steady: the last three periods agree within 3 % in length and in |G(jω)|, and
        the relay is symmetric within 10 %."""
        if len(self._cycles) < 3 or self._cycles[-1][1] == 0.0:
            return
        p2, g2, asym = self._cycles[-1]
        for p1, g1, _a in self._cycles[-3:-1]:
            if abs(p2 - p1) > 0.03 * p2 or abs(g2 - g1) > 0.03 * g2:
                return
        if abs(asym) > 0.1:
            return
        self.phase = 500
        try:
            self.Ku = 1.0 / g2
            self.Pu = p2
            self.gains = relay_gains(self.Ku, self.Pu, self.rule)
        except (ValueError, ZeroDivisionError):
            self._fail(ERR_INVALID_TUNING_RESULT, self.bias)
            return
        self.status = DONE
        self.phase = DONE
        self.progress = 100.0


def first_harmonic_ratio(
    samples: list[tuple[float, float, float]], t_end: float, pv_end: float
) -> complex:
    """G(jω) of the process at ω = 2π / period, from one period of a steady oscillation.

    ``samples`` are (t, pv, u) from the start of the period; u is held until the next
    sample (zero-order hold, integrated exactly), pv is integrated by the trapezoidal
    rule up to (``t_end``, ``pv_end``). For a linear process in periodic steady state
    the ratio of the first Fourier coefficients of PV and output is exactly G(jω).
    """
    t0 = samples[0][0]
    omega = 2.0 * math.pi / (t_end - t0)
    y1 = u1 = 0j
    for k, (t, y, u) in enumerate(samples):
        t_next, y_next = (
            (samples[k + 1][0], samples[k + 1][1]) if k + 1 < len(samples) else (t_end, pv_end)
        )
        z, z_next = cmath.exp(-1j * omega * (t - t0)), cmath.exp(-1j * omega * (t_next - t0))
        u1 += u * (z - z_next) / (1j * omega)
        y1 += 0.5 * (y * z + y_next * z_next) * (t_next - t)
    return y1 / u1
