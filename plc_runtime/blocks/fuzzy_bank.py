"""FuzzyPIDBank: N FuzzyPID instances stepped together with numpy.

For programs with hundreds of loops: one call steps every instance, with the same
discretisation and the same expressions as ``FuzzyPID.advance`` (so the numbers agree
with the scalar block to rounding; the tests check it on random sequences). Every
instance may have its own parameters, but they must share one knowledge base (rules,
memberships, output points), so one query table serves all.

For a search over many candidate controllers (``plc_runtime.tuning``):
``FuzzyPIDBank.candidates(base, ke=array, ...)`` builds N instances of one parameter set
whose numeric factors vary, without N parameter objects, and ``step_auto`` is the
automatic-mode step alone (fuzzy on, finite inputs, no manual or reset), in place and
returning only the output: the same expressions, a fraction of the work.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace

import numpy as np
import numpy.typing as npt

from .fuzzy_infer import KnowledgeBase
from .fuzzy_pid import (
    FuzzyConfigError,
    FuzzyPIDInputError,
    FuzzyPIDParams,
    FuzzyPIDState,
    _resolve,
    _Resolved,
)
from .fuzzy_table import lookup_array, lookup_flat, query_table
from .fuzzy_vu import ContractionExpansion, alpha_array

F = npt.NDArray[np.float64]
B = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class FuzzyPIDBankState:
    """The state of every instance, one array element each (see FuzzyPIDState)."""

    integral: F
    prev_x: F
    rate: F
    output: F
    primed: B

    @classmethod
    def initial(cls, n: int, primed: bool = False) -> FuzzyPIDBankState:
        """At rest; ``primed``: with a derivative history of x = 0 (FuzzyPIDState(primed=True))."""
        z = np.zeros(n)
        return cls(z, z.copy(), z.copy(), z.copy(), np.full(n, primed, dtype=bool))

    def instance(self, i: int) -> FuzzyPIDState:
        return FuzzyPIDState(float(self.integral[i]), float(self.prev_x[i]),
                             float(self.rate[i]), float(self.output[i]), bool(self.primed[i]))


@dataclass(frozen=True)
class FuzzyPIDBankOutputs:
    """FuzzyPIDOutputs with an array per field."""

    output: F
    error: F
    rate: F
    e_q: F
    ec_q: F
    dkp: F
    dki: F
    dkd: F
    kp: F
    ki: F
    kd: F
    p: F
    i: F
    d: F
    alpha_e: F
    alpha_ec: F
    beta: F
    limit_high: B
    limit_low: B
    manual: B
    input_invalid: B


class _Alpha:
    """Per-instance parameters of one contraction-expansion factor (absent: α = 1)."""

    def __init__(self, items: Sequence[ContractionExpansion | None]) -> None:
        dflt = ContractionExpansion()
        c = [x if x is not None else dflt for x in items]
        self.on = np.array([x is not None for x in items])
        self.power = np.array([x.form == "power" for x in c])
        self.lam = np.array([x.lam for x in c])
        self.k = np.array([x.k for x in c])
        self.tau = np.array([x.tau for x in c])
        self.eps = np.array([x.epsilon for x in c])
        self.span = np.array([x.span for x in c])

    def __call__(self, x: F) -> F:
        if not self.on.any():
            return np.ones_like(x)
        a = alpha_array(self.power, self.lam, self.k, self.tau, self.eps, self.span, x)
        return np.where(self.on, a, 1.0)


class FuzzyPIDBank:
    """N fuzzy PIDs: ``params`` is one FuzzyPIDParams (with ``n``) or one per instance."""

    def __init__(self, params: FuzzyPIDParams | Sequence[FuzzyPIDParams],
                 n: int | None = None) -> None:
        plist = [params] * (n or 0) if isinstance(params, FuzzyPIDParams) else list(params)
        if not plist:
            raise FuzzyConfigError("a bank needs at least one instance (give n >= 1)")
        kb = plist[0].knowledge_base()
        if any(p.knowledge_base() != kb for p in plist[1:]):
            raise FuzzyConfigError(
                "all instances of a bank must share rules, memberships and output_points"
            )
        self._params: tuple[FuzzyPIDParams, ...] | None = tuple(plist)
        self._base = plist[0]
        self._varied: dict[str, F] = {}
        self._setup(kb, [_resolve(p) for p in plist])

    @classmethod
    def candidates(cls, base: FuzzyPIDParams, **columns: npt.ArrayLike) -> FuzzyPIDBank:
        """N instances of ``base`` whose factors ``columns`` vary, one array element each.

        Columns: any of CANDIDATE_COLUMNS (numbers, all of one length N), and
        ``rule_error`` (an array of "sp_minus_pv" / "pv_minus_sp"). Each instance is
        ``instance_params(i)``, i.e. ``base`` with its own values; the values are checked
        as FuzzyPIDParams checks them (finite, >= 0; ke, kec > 0).
        """
        unknown = set(columns) - set(CANDIDATE_COLUMNS) - {"rule_error"}
        if unknown:
            raise FuzzyConfigError(f"no candidate column {', '.join(sorted(unknown))}; use "
                                   f"{', '.join(CANDIDATE_COLUMNS)} or rule_error")
        if not columns:
            raise FuzzyConfigError("give at least one column (or use FuzzyPIDBank(base, n))")
        varied: dict[str, F] = {}
        for name, col in columns.items():
            if name == "rule_error":
                arr = np.asarray(col)
                bad = ~np.isin(arr, ("sp_minus_pv", "pv_minus_sp"))
                if bad.any():
                    raise FuzzyConfigError("rule_error values are 'sp_minus_pv' or "
                                           "'pv_minus_sp'")
                varied[name] = np.where(arr == "pv_minus_sp", -1.0, 1.0)
                continue
            a = np.asarray(col, dtype=float)
            if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a < 0.0):
                raise FuzzyConfigError(f"{name}: give a 1-D array of finite numbers >= 0")
            if name in ("ke", "kec") and np.any(a == 0.0):
                raise FuzzyConfigError(f"{name} must be > 0 (it maps onto [-6, 6])")
            varied[name] = a
        sizes = {v.size for v in varied.values()}
        if len(sizes) != 1 or 0 in sizes:
            raise FuzzyConfigError("every column must have the same length >= 1")
        n = sizes.pop()
        if (base.ti_s is not None or base.td_s is not None) and (
                {"kp0", "ki0", "kd0"} & set(varied)):
            raise FuzzyConfigError("vary kp0/ki0/kd0 only on a base given by ki0/kd0")
        bank = cls.__new__(cls)
        bank._params = None
        bank._base = base
        bank._varied = varied
        r = _resolve(base)
        rs = [r]
        bank._setup(base.knowledge_base(), rs, n)
        for name in ("kp0", "ki0", "kd0", "ke", "kec"):
            if name in varied:
                setattr(bank, f"_{name}", varied[name].copy())
        if "rule_error" in varied:
            bank._rule_sign = varied["rule_error"].copy()
        if {"ku", "kp_scale", "ki_scale", "kd_scale"} & set(varied):
            ku = varied.get("ku", np.full(n, base.ku))
            bank._su = np.stack([ku * varied.get(f"k{g}_scale", np.full(n, getattr(
                base, f"k{g}_scale"))) for g in "pid"])
        if "tracking_time_s" not in varied and base.tracking_time_s is None and (
                {"kp0", "ki0"} & set(varied)):
            with np.errstate(divide="ignore"):
                bank._tt = np.where(bank._ki0 > 0.0, bank._kp0 / bank._ki0, np.inf)
        bank.state = FuzzyPIDBankState.initial(n)
        return bank

    def instance_params(self, i: int) -> FuzzyPIDParams:
        """The FuzzyPIDParams of instance ``i`` (for a scalar re-run of one candidate)."""
        if self._params is not None:
            return self._params[i]
        values: dict[str, object] = {}
        for name, col in self._varied.items():
            if name == "rule_error":
                values[name] = "pv_minus_sp" if col[i] < 0 else "sp_minus_pv"
            else:
                values[name] = float(col[i])
        return replace(self._base, **values)  # type: ignore[arg-type]

    @property
    def params(self) -> tuple[FuzzyPIDParams, ...]:
        if self._params is None:
            self._params = tuple(self.instance_params(i) for i in range(self.n))
        return self._params

    def _setup(self, kb: KnowledgeBase, rs: list[_Resolved], n: int | None = None) -> None:
        self._n = len(rs) if n is None else n
        self.table = query_table(kb)
        size = self._n

        def col(name: str) -> F:
            return np.broadcast_to(np.array([getattr(r, name) for r in rs], dtype=float),
                                   (size,)).copy()

        def flags(test: Callable[[_Resolved], bool]) -> B:
            return np.broadcast_to(np.array([test(r) for r in rs]), (size,)).copy()

        self._kp0, self._ki0, self._kd0 = col("kp0"), col("ki0"), col("kd0")
        self._sign, self._ke, self._kec = col("sign"), col("ke"), col("kec")
        self._rule_sign = col("rule_sign")
        self._on_error = flags(lambda r: r.on_error)
        self._relative = flags(lambda r: r.relative)
        self._su = np.broadcast_to(np.array([r.su for r in rs]).T, (3, size)).copy()
        self._lo, self._hi, self._tt, self._tf = col("lo"), col("hi"), col("tt"), col("tf")
        self._clamp = flags(lambda r: r.aw == "clamping")
        self._back = flags(lambda r: r.aw == "back_calculation")
        self._alpha_e = _Alpha([r.vu_e for r in rs] * (size if len(rs) == 1 else 1))
        self._alpha_ec = _Alpha([r.vu_ec for r in rs] * (size if len(rs) == 1 else 1))
        self._beta_e = flags(lambda r: r.beta_mode == "e")
        self._beta_eec = flags(lambda r: r.beta_mode == "e_ec")
        self.state = FuzzyPIDBankState.initial(size)
        self._flags: dict[str, bool] | None = None

    @property
    def n(self) -> int:
        return self._n

    def step(self, setpoint: npt.ArrayLike, pv: npt.ArrayLike, dt: float, *,
             manual_enable: npt.ArrayLike = False, manual_value: npt.ArrayLike = 0.0,
             fuzzy_enable: npt.ArrayLike = True, reset: npt.ArrayLike = False,
             ) -> FuzzyPIDBankOutputs:
        """Step every instance by dt seconds; inputs are scalars or arrays of length n."""
        self.state, out = self.advance(self.state, setpoint, pv, dt,
                                       manual_enable=manual_enable, manual_value=manual_value,
                                       fuzzy_enable=fuzzy_enable, reset=reset)
        return out

    def advance(self, state: FuzzyPIDBankState, setpoint: npt.ArrayLike, pv: npt.ArrayLike,
                dt: float, *, manual_enable: npt.ArrayLike = False,
                manual_value: npt.ArrayLike = 0.0, fuzzy_enable: npt.ArrayLike = True,
                reset: npt.ArrayLike = False,
                ) -> tuple[FuzzyPIDBankState, FuzzyPIDBankOutputs]:
        """Pure form of ``step``."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise FuzzyPIDInputError(f"dt is {dt}; a step needs a finite dt > 0 seconds")
        n = self.n

        def num(x: npt.ArrayLike) -> F:
            return np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))

        def flag(x: npt.ArrayLike) -> B:
            return np.broadcast_to(np.asarray(x, dtype=np.bool_), (n,))

        sp, pvv, mv = num(setpoint), num(pv), num(manual_value)
        man, fz, rst = flag(manual_enable), flag(fuzzy_enable), flag(reset)
        with np.errstate(invalid="ignore", over="ignore"):
            return self._advance(state, sp, pvv, mv, man, fz, rst, dt)

    def _advance(self, st: FuzzyPIDBankState, sp: F, pv: F, mv: F, man: B, fz: B, rst: B,
                 dt: float) -> tuple[FuzzyPIDBankState, FuzzyPIDBankOutputs]:
        lo, hi = self._lo, self._hi
        invalid = ~(np.isfinite(sp) & np.isfinite(pv)) | (man & ~np.isfinite(mv))
        e = self._sign * (sp - pv)
        x = np.where(self._on_error, e, -self._sign * pv)
        rate = np.where(st.primed, (self._tf * st.rate + (x - st.prev_x)) / (self._tf + dt), 0.0)
        xe = self._rule_sign * self._ke * e
        xec = self._rule_sign * self._kec * rate
        a_e = self._alpha_e(xe)
        a_ec = self._alpha_ec(xec)
        e_q = np.minimum(np.maximum(xe / a_e, -6.0), 6.0)
        ec_q = np.minimum(np.maximum(xec / a_ec, -6.0), 6.0)
        beta = np.where(self._beta_e, a_e, np.where(self._beta_eec, a_e * a_ec, 1.0))
        d = lookup_array(self.table, np.where(invalid, 0.0, e_q), np.where(invalid, 0.0, ec_q))
        f = self._su * beta * d
        f = np.where(self._relative, f * np.stack([self._kp0, self._ki0, self._kd0]), f)
        f = np.where(fz, f, 0.0)
        kp = np.maximum(0.0, self._kp0 + f[0])
        ki = np.maximum(0.0, self._ki0 + f[1])
        kd = np.maximum(0.0, self._kd0 + f[2])

        p_term = kp * e
        d_term = kd * rate
        inc = ki * e * dt
        integral = st.integral + inc
        v = p_term + integral + d_term
        u_man = np.minimum(np.maximum(mv, lo), hi)
        hold = self._clamp & ~man & (((v > hi) & (inc > 0.0)) | ((v < lo) & (inc < 0.0)))
        integral = np.where(hold, st.integral, integral)
        v = np.where(hold, p_term + integral + d_term, v)
        integral = np.where(man, u_man - p_term - d_term, integral)
        v = np.where(man, u_man, v)
        u = np.minimum(np.maximum(v, lo), hi)
        i_term = integral
        back = self._back & ~man
        integral = np.where(back, integral + np.minimum(1.0, dt / self._tt) * (u - v), integral)

        # Reset and invalid inputs override the computed step, as in FuzzyPID.advance.
        u_rest = np.minimum(np.maximum(0.0, lo), hi)
        idle = rst | invalid
        u = np.where(rst, u_rest, np.where(invalid, st.output, u))
        keep = invalid & ~rst
        new = FuzzyPIDBankState(
            np.where(rst, 0.0, np.where(keep, st.integral, integral)),
            np.where(rst, 0.0, np.where(keep, st.prev_x, x)),
            np.where(rst, 0.0, np.where(keep, st.rate, rate)),
            u,
            np.where(rst, False, np.where(keep, st.primed, True)),
        )
        bad = np.where(invalid & ~rst, np.nan, 0.0)
        zero = np.zeros_like(u)
        one = np.ones_like(u)

        def pick(val: F, idle_val: F) -> F:
            return np.where(idle, idle_val, val)

        out = FuzzyPIDBankOutputs(
            u, pick(e, bad), pick(rate, bad), pick(e_q, zero), pick(ec_q, zero),
            pick(f[0], zero), pick(f[1], zero), pick(f[2], zero),
            pick(kp, self._kp0), pick(ki, self._ki0), pick(kd, self._kd0),
            pick(p_term, zero), pick(i_term, zero), pick(d_term, zero),
            pick(a_e, one), pick(a_ec, one), pick(beta, one),
            ~idle & (v > hi), ~idle & (v < lo), ~idle & man, invalid & ~rst,
        )
        return new, out


    def step_auto(self, setpoint: F | float, pv: F, dt: float) -> F:
        """The automatic-mode step of every instance, fuzzy adaptation on: ``advance``'s
        expressions in the same order, in place on ``self.state``; returns the output.

        For searches over candidates: the inputs must be finite, and there is no manual,
        reset or invalid-input handling (use ``step`` for those). The returned array is
        the new ``state.output``.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise FuzzyPIDInputError(f"dt is {dt}; a step needs a finite dt > 0 seconds")
        st = self.state
        fl = self._fast_flags()
        with np.errstate(invalid="ignore", over="ignore"):
            # Each shortcut below gives the same floats as the full expression it skips
            # (x * 1.0, x / 1.0, 0.0 * r + d, clipping at +-inf), up to the sign of a zero.
            e = setpoint - pv
            if not fl["sign_pos"]:
                e = self._sign * e
            x = e if fl["on_error"] else np.where(self._on_error, e, -self._sign * pv)
            if fl["tf_zero"]:
                rate = (x - st.prev_x) / dt
            else:
                rate = (self._tf * st.rate + (x - st.prev_x)) / (self._tf + dt)
            if not fl["primed"]:
                rate = np.where(st.primed, rate, 0.0)
            xe = self._rke * e
            xec = self._rkec * rate
            if fl["alpha"]:
                a_e = self._alpha_e(xe)
                a_ec = self._alpha_ec(xec)
                xe = xe / a_e
                xec = xec / a_ec
                beta = np.where(self._beta_e, a_e, np.where(self._beta_eec, a_e * a_ec, 1.0))
                su = self._su * beta
            else:
                su = self._su  # β = 1 and α = 1: su·1 and x/1 are the same floats
            d = lookup_flat(self.table, xe, xec)  # clips to [-6, 6] as the block does
            f = su * d
            if fl["relative"]:
                f *= self._k0
            elif self._relative.any():
                f = np.where(self._relative, f * self._k0, f)
            f += self._k0
            k = np.maximum(f, self._zero3, out=f)  # (Kp, Ki, Kd) = max(0, K0 + ΔK)
            p_term = k[0] * e
            d_term = k[2] * rate
            inc = k[1] * e * dt
            integral = st.integral + inc
            v = p_term + integral + d_term
            lo, hi = self._lo, self._hi
            if fl["limited"]:
                if fl["clamp"]:
                    hold = self._clamp & (((v > hi) & (inc > 0.0)) | ((v < lo) & (inc < 0.0)))
                    if hold.any():
                        integral = np.where(hold, st.integral, integral)
                        v = np.where(hold, p_term + integral + d_term, v)
                u = np.minimum(np.maximum(v, lo), hi)
            else:
                u = v  # no limits: nothing to clamp, clip or track back
            if fl["back"] and fl["limited"]:
                integral = np.where(self._back, integral + np.minimum(1.0, dt / self._tt)
                                    * (u - v), integral)
        primed = st.primed if fl["primed"] else np.ones(self.n, dtype=bool)
        self.state = FuzzyPIDBankState(integral, x, rate, u, primed)
        return u

    def _fast_flags(self) -> dict[str, bool]:
        """What ``step_auto`` may skip, worked out at its first call (the parameter arrays
        are fixed from then on; ``primed`` is read from the state every call)."""
        fl = self._flags
        if fl is None:
            self._rke = self._rule_sign * self._ke
            self._rkec = self._rule_sign * self._kec
            self._k0 = np.stack([self._kp0, self._ki0, self._kd0])
            self._zero3 = np.zeros_like(self._k0)  # numpy's maximum is slow with a scalar
            fl = {"sign_pos": bool(np.all(self._sign == 1.0)),
                  "on_error": bool(self._on_error.all()),
                  "tf_zero": bool(np.all(self._tf == 0.0)),
                  "alpha": bool(self._alpha_e.on.any() or self._alpha_ec.on.any()),
                  "relative": bool(self._relative.all()),
                  "limited": bool(np.isfinite(self._lo).any() or np.isfinite(self._hi).any()),
                  "clamp": bool(self._clamp.any()), "back": bool(self._back.any())}
            self._flags = fl
        fl["primed"] = bool(self.state.primed.all())
        return fl


# Factors a candidate bank may vary per instance (FuzzyPIDBank.candidates).
CANDIDATE_COLUMNS = ("kp0", "ki0", "kd0", "ke", "kec", "ku", "kp_scale", "ki_scale",
                     "kd_scale")

BANK_OUTPUT_FIELDS = tuple(f.name for f in fields(FuzzyPIDBankOutputs))
