"""The fidelity ladder of the cost study: configurations and timed runs.

A :class:`Config` is one point of the ladder (model order, modes, integrator,
``rtol``); a :class:`Ladder` lists them with the reference; :func:`run_config`
runs one configuration (pilot, repeats under a wall-time budget) and returns a
:class:`Run` with its result, error measures and timings.  The study itself
(reference choice, errors, advice) is :mod:`runtime.studies.cost.study`.
"""
from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from derive.effects import ORDERS

from ...io.columns import column
from ...plumbing.signals import Interrupted, StopFlag
from ...scene.scene import MAX_MODES, METHODS, Scene
from ...transient.integrate import C_METHODS, EXPLICIT_STABILITY
from ...transient.system import DIVERGENCE_LENGTHS


__all__ = ["Config", "Ladder", "Run", "Timed", "run_config", "timed_simulation", "configure", "errors", "mode_step",
           "OUTPUTS", "ALL_METHODS",
           "EXPLICIT_METHODS", "IMPLICIT_METHODS", "C_METHODS", "STABILITY", "BEAM_MODES", "CSV_COLUMNS",
           "RUN_COLUMNS"]

OUTPUTS = ("peak", "rms")
#: Ladder order of the integrators: C fast path, SciPy explicit, SciPy implicit.
ALL_METHODS = ("dop853", "dopri5", "scipy-dop853", "scipy-rk45", "radau", "bdf")
EXPLICIT_METHODS = ("dop853", "dopri5", "scipy-dop853", "scipy-rk45")
IMPLICIT_METHODS = ("radau", "bdf")
#: Right-hand-side evaluations per step and stability radius on the imaginary axis.
STABILITY = EXPLICIT_STABILITY

#: Default mode ladder of a beam scene (Ny = 1).
BEAM_MODES = ((2, 1), (3, 1), (4, 1), (6, 1), (8, 1), (10, 1))

_ROLES = ("ladder", "reference", "ref-modes", "ref-tol", "model-ref", "verify")


# ---------------------------------------------------------------------------
# Configurations
# ---------------------------------------------------------------------------


@dataclass(frozen=True, order=True)
class Config:
    """One point of the ladder: model order, modes, integrator and rtol
    (``atol = rtol * atol_ratio`` of the scene, see :func:`configure`)."""

    order: str
    Nx: int
    Ny: int
    method: str
    rtol: float

    @property
    def J(self) -> int:
        return self.Nx * self.Ny

    @property
    def modes(self) -> str:
        return f"{self.Nx}x{self.Ny}"

    @property
    def label(self) -> str:
        return f"{self.order} {self.modes} {self.method} rtol={self.rtol:.0e}"

    def as_dict(self) -> dict:
        return {"order": self.order, "modes": [self.Nx, self.Ny], "method": self.method, "rtol": self.rtol}


def mode_step(modes: tuple[int, int]) -> tuple[int, int]:
    """One more mode each way (``Nx+1 x Ny+1``; a beam, ``Ny = 1``: one more along
    the span): the step that checks a reference's mode truncation."""
    nx, ny = modes
    return (nx + 1, ny) if ny == 1 else (nx + 1, ny + 1)


def _beam_modes(modes) -> tuple[tuple[int, int], ...]:
    """Plate mode counts (Nx, Ny) as beam mode counts (Nx Ny, 1), within the limit."""
    return tuple(sorted({(min(nx * ny, MAX_MODES - 1), 1) for nx, ny in modes}))


def _is_beam(scene: Scene) -> bool:
    return scene.body.structure == "beam"


def configure(scene: Scene, cfg: Config, *, t_end: float | None = None, n_out: int | None = None) -> Scene:
    """The scene with the configuration applied (and optionally a shorter grid),
    validated like a scene file (``Scene.replace``).

    ``effects`` are those of the order; ``atol`` keeps the scene's ratio
    ``atol / rtol``.  Changing the mode count needs a zero initial deflection
    (``q0``, ``qd0`` all zero): a nonzero one has no meaning in another basis,
    and a ``ValueError`` says so.
    """
    if cfg.order not in ORDERS:
        raise ValueError(f"unknown model order {cfg.order!r}; expected one of {ORDERS}")
    if cfg.method not in METHODS:
        raise ValueError(f"unknown integrator {cfg.method!r}; expected one of {METHODS}")
    m = scene.motion
    if (cfg.Nx, cfg.Ny) != (scene.modes.Nx, scene.modes.Ny) and (any(m.q0) or any(m.qd0)):
        raise ValueError(f"scene {scene.name!r} starts from a nonzero deflection (motion.q0/qd0): "
                         "its initial state is tied to its modes, so the mode count cannot be changed")
    integ = scene.integrator
    ratio = integ.atol / integ.rtol if integ.rtol > 0 else 1e-2
    changes = {"model.order": cfg.order, "model.effects": None, "modes.Nx": cfg.Nx, "modes.Ny": cfg.Ny,
               "integrator.method": cfg.method, "integrator.rtol": float(cfg.rtol),
               "integrator.atol": float(cfg.rtol * ratio)}
    if t_end is not None:
        changes.update({"time.t_end": float(t_end), "time.n_out": int(n_out or scene.time.n_out)})
    return scene.replace(changes)


@dataclass(frozen=True)
class Ladder:
    """Which configurations to run.

    Two axes, so that the ladder stays affordable:

    * the *tolerance sweep*: every ``order`` x ``method`` x ``rtol`` at the
      ``sweep_modes`` (default: the scene's modes);
    * the *mode ladder*: every ``order`` x ``modes`` x ``mode_methods`` x ``mode_rtols``.

    The reference is the richest of ``orders`` (``exact`` when it is among
    them, see :attr:`reference_order`) at the largest mode count of ``modes`` with
    ``ref_method`` at ``ref_rtol``.  With ``ref_method=None`` the cheaper of
    ``ref_methods`` is taken (a pilot run over the first ``pilot`` of the
    interval estimates each); with ``ref_budget`` [s] the reference is moved
    down the mode ladder until its estimated time fits (the modes above it
    are reported as skipped: a ladder is only as fine as its reference).  Its
    mode step (one more mode each way)
    runs at ``ref_modes_rtol`` (None: ``ref_rtol``): the change it measures,
    the mode truncation, is orders above that tolerance and the larger model
    is the most expensive run of the ladder.  ``model_ref_rtol`` is the rtol
    of the same-model runs (``dop853``) that measure the integration error
    alone.  ``ref_limit`` [s] stops a reference-chain run that takes longer
    (SciPy's Radau can stall at rtol <= 1e-9 with 36+ modes).
    ``budget`` [s] caps one run: a configuration whose time (estimated from a
    pilot run over the first ``pilot`` fraction of the interval) exceeds it is
    skipped, as are larger mode counts of the same chain; runs are repeated
    up to ``repeats`` times while the repeats fit in the budget.
    """

    orders: tuple[str, ...] = ORDERS
    methods: tuple[str, ...] = ALL_METHODS
    rtols: tuple[float, ...] = (1e-3, 1e-6, 1e-8, 1e-10)
    sweep_modes: tuple[int, int] | None = None
    modes: tuple[tuple[int, int], ...] = ((2, 2), (3, 3), (3, 4), (4, 4), (5, 5), (6, 6))
    mode_methods: tuple[str, ...] = ("dop853", "radau")
    mode_rtols: tuple[float, ...] = (1e-3, 1e-5)
    ref_method: str | None = None
    ref_methods: tuple[str, ...] = ("dop853", "radau")
    ref_budget: float | None = 60.0
    ref_rtol: float = 1e-7
    ref_modes_rtol: float | None = 1e-6
    ref_limit: float = 600.0
    model_ref_rtol: float = 1e-11
    budget: float = 12.0
    pilot: float = 0.05
    scaling_modes: tuple[tuple[int, int], ...] | None = None

    @classmethod
    def default(cls) -> "Ladder":
        return cls()

    @classmethod
    def quick(cls) -> "Ladder":
        """A small ladder: 1.5 min on ``scenes/torque5_hoc.toml`` with 2 jobs (the
        default ladder takes 10-15 min).  The reference is chosen as in the
        default ladder (cheaper of dop853 and radau by a pilot run)."""
        return cls(methods=("dop853", "dopri5", "radau"), rtols=(1e-3, 1e-6, 1e-9),
                   modes=((2, 2), (3, 3), (4, 4)), mode_methods=("dop853", "radau"), mode_rtols=(1e-6,),
                   ref_rtol=1e-7, ref_budget=20.0, budget=8.0,
                   scaling_modes=((1, 1), (2, 2), (3, 3), (4, 4), (5, 5)))

    def for_scene(self, scene: Scene) -> "Ladder":
        """Resolved for a scene: sweep modes filled in, beam modes (and scaling modes) as (n, 1)."""
        sweep = self.sweep_modes or (scene.modes.Nx, scene.modes.Ny)
        modes, scaling = self.modes, self.scaling_modes
        if _is_beam(scene):          # one mode family: (n, 1); the plate ladder maps to a beam ladder
            sweep = (sweep[0], 1)
            if modes == Ladder.modes:
                modes = BEAM_MODES
            modes = _beam_modes(modes)
            scaling = _beam_modes(scaling) if scaling else scaling
        for m in self.methods + self.mode_methods + self.ref_methods + ((self.ref_method,) if self.ref_method else ()):
            if m not in METHODS:
                raise ValueError(f"unknown integrator {m!r}; expected one of {METHODS}")
        for o in self.orders:
            if o not in ORDERS:
                raise ValueError(f"unknown model order {o!r}; expected one of {ORDERS}")
        return dataclasses.replace(self, sweep_modes=tuple(sweep), modes=tuple(modes), scaling_modes=scaling)

    @property
    def reference_order(self) -> str:
        """The richest order of the ladder (zero < foac < hoc < exact): the reference's."""
        return max(self.orders, key=ORDERS.index)

    @property
    def reference_modes(self) -> tuple[int, int]:
        return max(self.modes + ((self.sweep_modes,) if self.sweep_modes else ()), key=lambda m: (m[0] * m[1], m))

    def sweep_configs(self) -> list[Config]:
        nx, ny = self.sweep_modes
        return [Config(o, nx, ny, m, r) for o in self.orders for m in self.methods for r in self.rtols]

    def mode_chains(self) -> list[list[Config]]:
        """Mode-ladder configurations, one chain (ascending J) per order, method and rtol."""
        modes = sorted(self.modes, key=lambda m: (m[0] * m[1], m))
        return [[Config(o, nx, ny, m, r) for nx, ny in modes]
                for o in self.orders for m in self.mode_methods for r in self.mode_rtols]

    def reference_configs(self) -> dict[str, Config]:
        nx, ny = self.reference_modes
        up = mode_step((nx, ny))
        o = self.reference_order
        return {"reference": Config(o, nx, ny, self.ref_method, self.ref_rtol),
                "ref-modes": Config(o, up[0], up[1], self.ref_method, self.ref_modes_rtol or self.ref_rtol),
                "ref-tol": Config(o, nx, ny, self.ref_method, self.ref_rtol / 10)}

    def model_ref_configs(self) -> list[Config]:
        nx, ny = self.sweep_modes
        return [Config(o, nx, ny, "dop853", self.model_ref_rtol) for o in self.orders]


# ---------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------


@dataclass
class Run:
    """One configuration, run (or skipped), and its errors against the reference."""

    config: Config
    role: str = "ladder"
    status: str = "ok"            # ok | diverged | skipped | interrupted
    message: str = ""
    t_stop: float = float("nan")
    wall: float = float("nan")    # median integration wall time [s]
    walls: tuple[float, ...] = ()
    cpu: float = float("nan")     # median integration CPU time of this process [s]
    cpus: tuple[float, ...] = ()
    total_time: float = float("nan")   # one whole simulate() call incl. model and observables [s]
    cpu_share: float = float("nan")    # CPU time / wall time of that call (< ~0.9: the core was shared)
    estimate: float = float("nan")     # pilot estimate of the wall time [s]
    nfev: int = 0
    nstep: int = 0
    peak: float = float("nan")
    t_peak: float = float("nan")
    h_omega: float = float("nan")
    Omega_max: float = float("nan")   # largest |Omega| of the run [rad/s]
    energy_drift: float = float("nan")
    power_balance: float = float("nan")
    peak_err: float = float("nan")
    rms_err: float = float("nan")
    peak_err_int: float = float("nan")
    rms_err_int: float = float("nan")
    tip: np.ndarray | None = field(default=None, repr=False)

    @property
    def repeats(self) -> int:
        return len(self.walls)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def error(self, output: str) -> float:
        return {"peak": self.peak_err, "rms": self.rms_err}[output]

    def time(self, clock: str = "wall") -> float:
        """Median integration time [s] on ``clock`` ("wall" or "cpu")."""
        return self.cpu if clock == "cpu" else self.wall

    def record(self) -> dict:
        """The run as in ``cost.json`` (``runs``): its fields by their own names."""
        c = self.config
        return {"role": self.role, "order": c.order, "Nx": c.Nx, "Ny": c.Ny, "J": c.J, "method": c.method,
                "rtol": c.rtol, "status": self.status, "t_stop": self.t_stop, "wall": self.wall,
                "repeats": self.repeats, "wall_min": min(self.walls) if self.walls else float("nan"),
                "wall_max": max(self.walls) if self.walls else float("nan"), "cpu": self.cpu,
                "total_time": self.total_time,
                "cpu_share": self.cpu_share,
                "estimate": self.estimate, "nfev": self.nfev, "nstep": self.nstep, "h_omega": self.h_omega,
                "peak": self.peak, "t_peak": self.t_peak, "peak_err": self.peak_err, "rms_err": self.rms_err,
                "peak_err_int": self.peak_err_int, "rms_err_int": self.rms_err_int,
                "energy_drift": self.energy_drift, "power_balance": self.power_balance, "message": self.message}

    def row(self) -> dict:
        """The run as a row of ``cost.csv``: :data:`CSV_COLUMNS` (:mod:`runtime.io.columns`)."""
        rec = self.record()
        return {name: rec[key] for name, key in RUN_COLUMNS.items()}


#: The columns of cost.csv (runtime.io.columns) -> the key of the same value in cost.json's runs.
RUN_COLUMNS = {column(name): key for name, key in (
    ("role", "role"), ("order", "order"), ("Nx", "Nx"), ("Ny", "Ny"), ("J", "J"), ("method", "method"),
    ("rtol", "rtol"), ("status", "status"), ("t_stop_s", "t_stop"), ("wall_time_s", "wall"),
    ("repeats", "repeats"), ("wall_time_min_s", "wall_min"), ("wall_time_max_s", "wall_max"),
    ("cpu_time_s", "cpu"), ("total_time_s", "total_time"), ("cpu_share", "cpu_share"),
    ("wall_time_estimate_s", "estimate"), ("rhs_evaluations", "nfev"), ("steps", "nstep"), ("h_omega", "h_omega"),
    ("peak_tip_m", "peak"), ("t_peak_s", "t_peak"), ("peak_err", "peak_err"), ("rms_err", "rms_err"),
    ("peak_err_int", "peak_err_int"), ("rms_err_int", "rms_err_int"), ("energy_drift", "energy_drift"),
    ("power_balance", "power_balance"), ("message", "message"))}
CSV_COLUMNS = tuple(RUN_COLUMNS)


@contextlib.contextmanager
def _guard(seconds: float | None, state: dict):
    """Interrupt the body after ``seconds`` of wall time (main thread only).

    ``simulate`` turns a KeyboardInterrupt into an ``interrupted`` result;
    ``state["fired"]`` tells a guard timeout from a user's Ctrl-C."""
    state["fired"] = False
    if not seconds or threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield state
        return
    state["armed"] = True

    def handler(signum, frame):
        if state.get("armed"):
            state["fired"], state["armed"] = True, False
            raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, max(float(seconds), 1.0))
    try:
        yield state
    finally:
        state["armed"] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _omega_max(scene: Scene, cfg: Config, Omega: float) -> float:
    """Highest frequency [rad/s] of the assumed modes, linearized at q = 0 and spin ``Omega``."""
    from ...model.linear import linear_model
    lm = linear_model(scene.configuration, cfg.Nx, cfg.Ny, order="foac" if cfg.order != "zero" else "zero")
    return float(max(lm.frequencies(Omega)[-1], 0.0))


@dataclass
class Timed:
    """One ``simulate()`` call under a wall-time guard: ``result`` (None when the
    guard stopped it: ``over``), ``total`` wall time of the whole call [s] (model,
    integration, observables) and its ``cpu_share`` (CPU time / wall time: below
    ~0.9 the core was shared)."""

    result: object
    total: float
    cpu_share: float = float("nan")
    over: bool = False


def timed_simulation(scene: Scene, guard: float | None = None, stop: StopFlag | None = None) -> Timed:
    """``simulate(scene, stop=stop)`` under a wall-time guard of ``guard`` seconds
    (see :class:`Timed`); a run ended by a stop signal raises :class:`Interrupted`."""
    from ...transient.simulate import simulate
    t0, c0 = time.perf_counter(), time.process_time()
    g: dict = {}
    try:
        with _guard(guard, g):
            res = simulate(scene, stop=stop)
    except KeyboardInterrupt:
        if g["fired"]:
            return Timed(None, time.perf_counter() - t0, over=True)
        raise
    total = time.perf_counter() - t0
    share = (time.process_time() - c0) / total if total > 0 else float("nan")
    if res.status == "interrupted":
        if g["fired"]:
            return Timed(None, total, share, over=True)
        raise Interrupted(res.stop_signal or signal.SIGINT)
    return Timed(res, total, share)


def _fill(run: Run, res, scene: Scene) -> None:
    # a run outside its order's validity is a data point of the ladder: its error is measured here
    run.status = "ok" if res.status in ("ok", "invalid") else res.status
    run.message = res.message
    run.t_stop = float(res.t_stop)
    if run.status == "ok" and res.tip is not None and res.tip.size:
        # the SciPy path may integrate an unbounded solution to the end: same bound as the C path
        bound = DIVERGENCE_LENGTHS * scene.body.length
        big = np.flatnonzero(~(np.abs(res.tip) <= bound))
        if big.size:
            k = int(big[0])
            run.status = "diverged"
            run.t_stop = float(res.t[k])
            run.message = (f"tip deflection grew beyond {bound:g} m at t = {res.t[k]:.6g} s: "
                           f"the solution is unbounded (the integrator itself reported {res.status!r})")
    run.nfev, run.nstep = int(res.nfev), int(res.nstep)
    run.peak, run.t_peak = res.peak_tip
    for name, attr in (("energy_drift", "energy_drift"), ("power_balance", "power_balance")):
        c = res.checks.get(name)
        if c is not None:
            setattr(run, attr, float(c["value"]))
    run.tip = np.asarray(res.tip, dtype=float)
    run.Omega_max = float(np.max(np.abs(res.Omega))) if res.Omega.size else 0.0
    cfg = run.config
    if cfg.method in C_METHODS and res.nstep:          # simulate() diagnoses every such run
        run.h_omega = float(res.diagnostics["stiffness"]["h_omega_max"])


def run_config(scene: Scene, cfg: Config, *, role: str = "ladder", repeats: int = 3,
               budget: float | None = None, pilot: float = 0.05, repeat_budget: float | None = None,
               limit: float | None = None) -> Run:
    """Run one configuration: pilot (also the warm-up of the process's caches; the
    kernel is compiled before, :func:`runtime.studies.execution.prepare_kernels`),
    budget check, then up to ``repeats`` timed runs (median wall time)."""
    run = Run(cfg, role=role)
    sc = configure(scene, cfg)
    if budget and pilot and 0 < pilot < 1:
        n_p = max(3, int(round((scene.time.n_out - 1) * pilot)) + 1)
        t_p = scene.time.t_end * (n_p - 1) / (scene.time.n_out - 1)
        pilot_run = timed_simulation(configure(scene, cfg, t_end=t_p, n_out=n_p), guard=3 * budget)
        res = pilot_run.result
        if pilot_run.over:
            run.status, run.estimate = "skipped", float("inf")
            run.message = f"pilot over {t_p:.3g} s took longer than {3 * budget:.3g} s"
            return run
        if res.status == "ok":
            run.estimate = res.wall_time * scene.time.t_end / t_p
            if run.estimate > budget:
                run.status = "skipped"
                run.message = (f"estimated {run.estimate:.3g} s (pilot over the first {t_p:.3g} s) "
                               f"exceeds the budget of {budget:.3g} s per run")
                return run
    else:
        # warm-up: load the kernel and fill the caches before timing
        timed_simulation(configure(scene, cfg, t_end=scene.time.t_end * 1e-3, n_out=3))
    walls, cpus = [], []
    res = None
    n = max(1, int(repeats))
    guard = 3 * budget if budget else limit
    for k in range(n):
        timed = timed_simulation(sc, guard=guard)
        r = timed.result
        if timed.over:
            if res is None:
                run.status = "skipped"
                run.estimate = float("inf")
                run.message = f"stopped after {guard:.3g} s" + (f" (budget {budget:.3g} s per run)" if budget else
                                                                " (time limit of the reference runs)")
                return run
            break
        if res is None:
            res, run.total_time, run.cpu_share = r, timed.total, timed.cpu_share
        walls.append(float(r.wall_time))
        cpus.append(float(r.cpu_time))
        rb = repeat_budget or budget
        if rb and sum(walls) + walls[-1] > rb:   # the next repeat would not fit
            break
    run.walls, run.cpus = tuple(walls), tuple(cpus)
    run.wall, run.cpu = float(np.median(walls)), float(np.median(cpus))
    _fill(run, res, sc)
    return run


def _chain(scene: Scene, chain: list[Config], role: str, repeats: int, budget, pilot) -> list[Run]:
    """A mode chain in ascending J: once one is over budget the larger ones are skipped."""
    out, over = [], None
    for cfg in chain:
        if over is not None:
            out.append(Run(cfg, role=role, status="skipped", estimate=float("inf"),
                           message=f"skipped: the smaller {over.modes} of this chain is already over budget"))
            continue
        r = run_config(scene, cfg, role=role, repeats=repeats, budget=budget, pilot=pilot)
        out.append(r)
        if r.status == "skipped":
            over = cfg
    return out


# ---------------------------------------------------------------------------
# Errors, reference, advice
# ---------------------------------------------------------------------------


def errors(tip: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(relative peak error, relative RMS trajectory error) of ``tip`` against ``ref``
    (same grid)."""
    peak, peak_ref = float(np.max(np.abs(tip))), float(np.max(np.abs(ref)))
    rms_ref = float(np.sqrt(np.mean(ref ** 2)))
    return (abs(peak - peak_ref) / peak_ref if peak_ref > 0 else float("nan"),
            float(np.sqrt(np.mean((tip - ref) ** 2))) / rms_ref if rms_ref > 0 else float("nan"))

