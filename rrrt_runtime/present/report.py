"""The report printed by `rrrt demo`: the thesis's examples recomputed from the model, section by section.

A section is a function `section(ctx) -> Section` (or a plain `str`, which becomes the text of a
section with no data). It computes from the runtime, compares with the thesis's printed claims
(`presets/thesis-examples.toml`, read by thesis.py) and returns text; it may also draw figures, by
asking `ctx.figures.path("name.png")` for where to write each one (only when `ctx.figures.enabled`:
`--plot DIR` was given). Figure names are declared in plots.py, so that every one is checked
(not overwritten without --force) before any section runs. `ctx.progress(msg)` says what the section
is doing (the status of the report's progress bar, core.progress); the library's own bars (IPOPT's
iterations, a workspace's stages) nest under it.

Adding a section (dynamics, optimisation): write the function, here or in its own module, and
append `("name", function)` to SECTIONS. Work a section can start early (a compile into the cache,
which runs on another core) goes in AHEAD: it starts on another thread when the report starts, and
the section waits for it with `ctx.ready(name)`. Keep imports of heavy modules
(matplotlib) inside the function so that `import rrrt_runtime.present.report` stays fast.

>>> rep = build_report()  # doctest: +SKIP
>>> print(render_text(rep))  # doctest: +SKIP
"""
import itertools
import math
import threading
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import LEGS

from ..core import defaults
from ..core.errors import ConvergenceError, InputError, RRRTError
from ..core.progress import Progress, resolve
from ..core.types import FloatArray, StrPath
from ..model import kinematics as kin
from ..model.kinematics import LegSolution
from ..model.robot import Robot
from .text import finite_or_none, fmt, fmt_g, fmt_vec, indent, para, table, wrap_deg
from .thesis import THESIS_LENGTH, thesis_examples

if TYPE_CHECKING:  # imported by the sections that use them
    from ..design.optimize import DesignProblem
    from ..design.pareto import ParetoResult
    from ..design.plan import PlanProblem, PlanResult

# --- the framework --------------------------------------------------------------------------------

@dataclass
class Section:
    """One part of the report: a title, its text, and the same results as JSON-ready data."""

    title: str
    text: str
    data: dict | None = None


class FigureDir:
    """The --plot directory: created on first use; hands out paths for files a section names."""

    def __init__(self, path: StrPath | None = None, force: bool = False) -> None:
        from .calibration_plots import FIGURES as CALIBRATION_FIGURES
        from .pareto_plots import FIGURES as PARETO_FIGURES
        from .plots import DEMO_PLAN_FIGURES, ENERGY_FIGURE, REGION_FIGURE, dynamics_figure_names, figure_paths

        self.root = None if path is None else Path(path)
        self.written: list[Path] = []  # paths handed out, in order
        # Every figure the report may draw is checked before any work starts.
        names = (dynamics_figure_names() + [ENERGY_FIGURE, REGION_FIGURE, *PARETO_FIGURES]
                 + [n for goal in DEMO_PLAN_FIGURES.values() for n in goal.values()] + list(CALIBRATION_FIGURES))
        self._paths = {} if path is None else figure_paths(path, names, force)

    @property
    def enabled(self) -> bool:
        return self.root is not None

    def path(self, name: str) -> Path:
        """Path for the figure file `name` (a plain file name such as 'ik-workspace.png')."""
        if self.root is None:
            raise InputError("the report has no figure directory; check figures.enabled before drawing")
        if name not in self._paths:
            raise ValueError(f"figure {name!r} is not among the names plots.py declares")
        self.written.append(self._paths[name])
        return self._paths[name]


@dataclass
class ReportContext:
    figures: FigureDir = field(default_factory=FigureDir)
    progress: Callable[[str], None] = lambda message: None  # the running section's status
    ahead: dict = field(default_factory=dict)  # section name -> _Ahead, its AHEAD work

    def ready(self, name: str) -> None:
        """Wait for the AHEAD work of section `name`, if it has any (its error, if it failed)."""
        if name in self.ahead:
            self.ahead.pop(name).wait()


class _Ahead:
    """Work started on a daemon thread (an interrupted report does not wait for it at exit)."""

    def __init__(self, work: Callable[[], object]) -> None:
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(work,), daemon=True)
        self._thread.start()

    def _run(self, work: Callable[[], object]) -> None:
        try:
            work()
        except BaseException as exc:  # raised where the section waits for it
            self._error = exc

    def wait(self) -> None:
        self._thread.join()
        if self._error is not None:
            raise self._error


@dataclass
class Report:
    sections: list  # of (name, Section)
    figures: list  # of Path

    def data(self) -> dict[str, Any]:
        return {"sections": [{"name": name, "title": s.title, "text": s.text, "data": s.data}
                             for name, s in self.sections],
                "figures": [str(p) for p in self.figures]}


def build_report(plot_dir: StrPath | None = None, progress: Progress | None = None, only: Collection[str] | None = None,
                 force: bool = False) -> Report:
    """Run every section (or those named in `only`) and collect their text, data and figures;
    `progress`: a core.progress.Progress (default its current()), a step per section."""
    chosen = [(n, f) for n, f in SECTIONS if only is None or n in only]
    sections = []
    with resolve(progress).start("demo", len(chosen), "section") as bar:
        ahead = {name: _Ahead(AHEAD[name]) for name, _ in chosen if name in AHEAD}
        ctx = ReportContext(FigureDir(plot_dir, force), lambda message: bar.update(0, message), ahead)
        for name, function in chosen:
            bar.update(0, name)
            result = function(ctx)
            if isinstance(result, str):
                result = Section(name, result)
            sections.append((name, result))
            bar.update(1, f"{name} done")
    return Report(sections, list(ctx.figures.written))


def render_text(report: Report) -> str:
    parts = []
    for _, s in report.sections:
        parts.append(f"{s.title}\n{'=' * len(s.title)}\n\n{s.text.rstrip()}\n")
    return "\n".join(parts)


# --- kinematics -----------------------------------------------------------------------------------

def kinematics_section(ctx: ReportContext) -> Section:
    """Thesis chapter 2: IK table, singular pose, FK examples, Table 2-6 and Jacobians, vs the thesis."""
    from ..model.robot import preset

    data = thesis_examples()
    robot = preset(data["robot"]["preset"])
    g = robot.geometry
    for key in ("L1", "L2", "L3", "R", "r"):  # the thesis's legs are identical: every leg's value
        for value in map(mm, getattr(g, key)):
            if not math.isclose(value, data["robot"][key], rel_tol=1e-12):
                raise InputError(f"preset {robot.name}: {key} = {value} mm differs from Table 2-2 "
                                 f"({data['robot'][key]} mm)")
    lines = [f"Robot: preset {robot.name} (thesis Table 2-2): L1 = {fmt(mm(g.L1[0]), 0)}, L2 = {fmt(mm(g.L2[0]), 0)}, "
             f"L3 = {fmt(mm(g.L3[0]), 0)}, R = {fmt(mm(g.R[0]), 0)}, r = {fmt(mm(g.r[0]), 0)} mm. The preset is in m: "
             "the thesis's positions (mm) are divided by 1000 for the model and its results multiplied by 1000 "
             "to print them beside the thesis's, in mm. Angles in deg.", ""]
    result: dict[str, Any] = {"robot": robot.name, "length_unit": "mm"}
    parts = (("ik", "inverse kinematics table", _ik_table), ("singular_pose", "singular pose", _singular_pose),
             ("fk", "forward kinematics", _fk_examples), ("ik_check", "Table 2-6", _ik_check),
             ("jacobian", "Jacobians", _jacobians))
    for key, what, part in parts:
        ctx.progress(f"kinematics: {what}")
        text, result[key] = part(robot, data, result)
        lines += text + [""]
    return Section("Kinematics (thesis chapter 2)", "\n".join(lines), result)


def _ik_table(robot: Robot, data: dict[str, Any], _: dict[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    decimals = data["ik"]["decimals"]
    tol = 0.5 * 10.0 ** -decimals
    rows, out = [], []
    for ex in data["ik"]["examples"]:
        sol = kin.inverse_kinematics(robot, metres(ex["p"]))
        for leg, thesis in zip(sol.legs, ex["theta1_deg"]):
            listed = {j: e["note"] for e in ex.get("errata", []) if e["leg"] == leg.leg for j in e["values"]}
            notes = list(dict.fromkeys(listed.values()))
            model = _theta1(leg)
            diff = [m - t for m, t in zip(model, thesis)]
            differs = [j for j, d in enumerate(diff, 1) if not abs(d) <= tol + 1e-9]
            remarks = [] if differs else ["agrees"]
            for note in notes:
                values = [j for j in differs if listed.get(j) == note]
                if values:
                    remarks.append(f"erratum, {_values(values)}: {note}")
            unknown = [j for j in differs if j not in listed]
            if unknown:
                remarks.append(f"{_values(unknown)}: differ, not a known erratum")
            agreeing = [j for j in listed if j not in differs]
            if agreeing:
                remarks.append(f"{_values(agreeing)}: listed as an erratum, yet agree")
            if leg.singular:
                remarks.append("singular: the branches merge")
            rows.append([fmt_vec(ex["p"], 0) if leg.leg == 1 else "", leg.leg,
                         *(fmt(t, decimals) for t in thesis), *(fmt(m) for m in model),
                         *(fmt(d) for d in diff), "; ".join(remarks)])
            out.append({"p": ex["p"], "leg": leg.leg, "thesis_deg": thesis, "model_deg": model,
                        "difference_deg": diff, "agrees": not differs, "differs": differs,
                        "errata": [{"values": [j for j in listed if listed[j] == n], "note": n} for n in notes],
                        "singular": leg.singular})
    text = ["Inverse kinematics (thesis section 2.4.2): theta1 of each leg, elbow + and elbow -, cos theta3 >= 0",
            "",
            table(["p", "leg", "thesis +", "thesis -", "model +", "model -", "diff +", "diff -", "remark"],
                  rows, "lrrrrrrrl"),
            "",
            f"diff = model - thesis; a value agrees when |diff| <= {tol:g} deg (the thesis prints {decimals} "
            "decimals)."]
    return text, out


def _singular_pose(robot: Robot, data: dict[str, Any], _: dict[str, Any]) -> tuple[list[str], dict[str, Any]]:
    ex = next(e for e in data["ik"]["examples"] if e.get("singular"))
    sol = kin.inverse_kinematics(robot, metres(ex["p"]))
    g = robot.geometry
    q = [np.degrees(leg.branches[0].q) for leg in sol.legs]
    merged = all(np.allclose(leg.branches[0].q, leg.branches[1].q, atol=1e-6)
                 for leg in sol.legs if len(leg.branches) > 1)
    text = [para(
        f"Singular pose p = {fmt_vec(ex['p'], 0)}: z = L1 + L2 + L3 = {fmt(mm(g.reach), 0)} mm, every "
        f"leg fully stretched (theta2 = {', '.join(fmt(x[1], 4) for x in q)}; theta3 = "
        f"{', '.join(fmt(x[2], 4) for x in q)}). The elbow + and - branches "
        + ("merge" if merged else "do NOT merge")
        + f" (theta1 = {', '.join(fmt(x[0], 4) for x in q)} on legs 1, 2, 3): one solution instead of 8. "
        f"IK reports singular = {sol.singular}.", 0)]
    return text, {"p": ex["p"], "singular": bool(sol.singular), "branches_merge": bool(merged),
                  "legs_singular": [leg.singular for leg in sol.legs]}


def _fk_examples(robot: Robot, data: dict[str, Any], _: dict[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    g = robot.geometry
    text, out = ["Forward kinematics (thesis Tables 2-3, 2-4, 2-5)"], []
    for n, ex in enumerate(data["fk"]["examples"], 1):
        theta = np.radians(ex["theta1_deg"])
        thesis_p = np.array(ex["p"], dtype=float)
        entry = {"theta1_deg": ex["theta1_deg"], "start": ex["start"], "thesis_p": ex["p"]}
        text += ["", f"{n}. Inputs {fmt_vec(ex['theta1_deg'], 2)} from the start {fmt_vec(ex['start'], 0)}; "
                     f"the thesis's result {fmt_vec(thesis_p)}."]
        modes = [mm(m.p) for m in kin.forward_kinematics_all(robot, theta)]  # in mm, as the thesis's
        dist = [float(np.linalg.norm(p - thesis_p)) for p in modes]
        best = int(np.argmin(dist)) if modes else None
        try:
            fk = kin.forward_kinematics(robot, theta, guess=metres(ex["start"]))
            fk_p = mm(fk.p)
            d = float(np.linalg.norm(fk_p - thesis_p))
            same = best is not None and float(np.linalg.norm(fk_p - modes[best])) <= 1e-6 * mm(g.scale)
            entry["from_start"] = {"p": fk_p.tolist(), "iterations": fk.iterations, "distance": d,
                                   "is_nearest_mode": same}
            msg = (f"Newton from the thesis's start converges in {fk.iterations} iterations to "
                   f"{fmt_vec(fk_p)} mm, {fmt_g(d)} mm from the thesis's result")
            if not same:
                msg += (": another assembly mode. Newton from the thesis's own start does not reproduce "
                        "Table 2-5 (the thesis used steepest descent with a line search).")
            elif _singular_at(robot, metres(thesis_p)):
                msg += (". The pose is singular (every leg stretched): F grows only quadratically away from "
                        "it, so Newton converges linearly and the residual tolerance leaves an error of this "
                        "size in p.")
            else:
                msg += "."
            text.append(para(msg))
        except ConvergenceError as exc:
            text.append(para(f"Newton from the thesis's start does not converge: {exc}"))
            entry["from_start"] = None
        entry["all"] = [{"p": p.tolist(), "distance": d} for p, d in zip(modes, dist)]
        if not modes:
            text.append("   No assembly mode found.")
            entry["nearest"] = None
        else:
            assert best is not None  # there are modes
            rows = [[i + 1, fmt(p[0]), fmt(p[1]), fmt(p[2]), fmt_g(d),
                     "<- nearest the thesis's result" if i == best else ""]
                    for i, (p, d) in enumerate(zip(modes, dist))]
            text += [f"   All assembly modes (forward_kinematics_all, {len(modes)} found):",
                     indent(table(["mode", "x (mm)", "y (mm)", "z (mm)", "distance (mm)", ""], rows, "rrrrrl"), 6)]
            entry["nearest"] = {"p": modes[best].tolist(), "distance": dist[best]}
            text += _nearest_commentary(robot, ex, modes[best], dist[best], entry)
        out.append(entry)
    return text, out


def _nearest_commentary(robot: Robot, ex: dict[str, Any], p_model: FloatArray, distance: float, entry: dict[str, Any]
                        ) -> list[str]:
    """What the nearest mode says about the thesis's result: rounding bound, branches, IK of its point.
    Lengths in mm (p_model, distance), as the thesis's."""
    theta = np.radians(ex["theta1_deg"])
    thesis_p = np.array(ex["p"], dtype=float)
    text = [para(f"The nearest mode is {fmt_vec(p_model)} mm, {fmt_g(distance)} mm from the thesis's result.")]
    if distance < 1e-6 * mm(robot.geometry.scale):
        return text
    # How far can the printed rounding of the inputs (0.01 deg) move the solution? The box's corners.
    half = np.radians(0.005)
    moved = []
    for corner in np.array(np.meshgrid(*[[-1.0, 1.0]] * 3, indexing="ij")).reshape(3, -1).T:
        try:
            moved.append(float(np.linalg.norm(
                mm(kin.forward_kinematics(robot, theta + half * corner, guess=metres(p_model)).p) - p_model)))
        except ConvergenceError:
            moved.append(math.inf)
    bound = max(moved)
    entry["rounding_bound"] = finite_or_none(bound)
    entry["rounding_explains"] = bool(distance <= bound)
    msg = f"Changing the inputs by up to 0.005 deg (their rounding) moves it by at most {fmt_g(bound)} mm, so "
    msg += ("rounding explains the distance." if distance <= bound else
            f"rounding alone does not explain the {fmt_g(distance)} mm; the thesis does not state the "
            "tolerance its iteration stopped at.")
    # Which branch of each leg this mode is, and what the IK of the thesis's own point gives.
    sol = kin.inverse_kinematics(robot, metres(p_model), below_base=True)
    elbows, theta2 = [], []
    for leg, t in zip(sol.legs, ex["theta1_deg"]):
        b = min((b for b in leg.branches if b.wrist == 1),
                key=lambda b: abs(float(wrap_deg(np.degrees(b.q[0]) - t))))
        elbows.append(b.elbow)
        theta2.append(float(np.degrees(b.q[1])))
    signs = ["+" if e > 0 else "-" for e in elbows]
    entry["nearest"]["elbows"] = signs
    msg += (f" It is the elbow ({', '.join(signs)}) branch of legs 1, 2, 3, with theta2 = {fmt_vec(theta2, 1)}"
            + (": the legs are nearly folded, where the IK is very sensitive to p."
               if min(abs(t) for t in theta2) > 150 else "."))
    try:
        back = np.degrees(kin.inverse_kinematics(robot, metres(thesis_p), below_base=True).actuated(tuple(elbows)))
        msg += (f" The IK of the thesis's point on these branches gives theta1 = {fmt_vec(back, 2)}, "
                f"not the inputs {fmt_vec(ex['theta1_deg'], 2)}.")
        entry["thesis_point_ik_deg"] = back.tolist()
    except RRRTError as exc:
        msg += f" The thesis's point is not reachable on these branches: {exc}"
        entry["thesis_point_ik_deg"] = None
    return text + [para(msg)]


def _ik_check(robot: Robot, data: dict[str, Any], done: dict[str, Any]) -> tuple[list[str], dict[str, Any]]:
    chk = data["ik_check"]
    at_thesis = kin.inverse_kinematics(robot, metres(chk["p"]), below_base=True)
    solved = next((e["nearest"] for e in done.get("fk", []) if e["thesis_p"] == chk["p"] and e["nearest"]), None)
    at_model = kin.inverse_kinematics(robot, metres(solved["p"]), below_base=True) if solved else None
    headers = ["leg", "thesis", "", "model at the thesis's p: +", "-"]
    if at_model is not None:
        headers += ["model at the FK solution: +", "-"]
    rows, nearest_diffs = [], []
    for j, thesis in enumerate(chk["theta1_deg"]):
        row = [j + 1, *(fmt(t) for t in thesis), *(fmt(m) for m in _theta1(at_thesis.legs[j]))]
        if at_model is not None:
            model = _theta1(at_model.legs[j])
            row += [fmt(m) for m in model]
            nearest_diffs.append(_paired(thesis, model))
        rows.append(row)
    below = "" if chk["p"][2] > 0 else ("; the point lies below the base, the mirror assembly outside W+, which "
                                        "rrrt solves only for this table")
    text = [f"Table 2-6: the thesis's inverse check of its point {fmt_vec(chk['p'])} mm (only approximate{below})", "",
            indent(table(headers, rows, "r" * len(headers)), 3)]
    if nearest_diffs:
        text += ["", para("The printed values against the model's at the FK solution, paired to match best "
                           "(model - thesis, deg): " + "; ".join(f"leg {j + 1}: " + ", ".join(f"{d:+.4f}" for d in ds)
                                                         for j, ds in enumerate(nearest_diffs)) + ".")]
    return text, {"p": chk["p"], "thesis_deg": chk["theta1_deg"],
                  "model_deg": [_theta1(leg) for leg in at_thesis.legs],
                  "model_at_fk_solution_deg": None if at_model is None else [_theta1(leg) for leg in at_model.legs],
                  "nearest_difference_deg": nearest_diffs or None}


def _jacobians(robot: Robot, data: dict[str, Any], _: dict[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    rows, out = [], []
    for ex in data["ik"]["examples"]:
        rep = kin.jacobian(robot, metres(ex["p"]))
        rows.append([fmt_vec(ex["p"], 0), fmt_g(rep.cond), fmt_g(rep.det_direct), fmt_g(rep.det_inverse),
                     "yes" if rep.singular else "no"])
        out.append({"p": ex["p"], "J": [[finite_or_none(v) for v in row] for row in rep.J],
                    "J_finite": bool(np.isfinite(rep.J).all()),
                    "cond": finite_or_none(rep.cond), "cond_infinite": not math.isfinite(rep.cond),
                    "det_direct": finite_or_none(rep.det_direct), "det_inverse": finite_or_none(rep.det_inverse),
                    "singular": bool(rep.singular)})
    text = ["Jacobian theta1_dot = J p_dot, elbow + on every leg, at the three IK poses (p in mm; J, cond and the "
            "determinants computed in SI, J in rad/m)", "",
            indent(table(["p (mm)", "cond(J)", "det dF/dp", "prod dF_k/dtheta1_k", "singular"], rows, "lrrrl"), 3),
            "",
            para("det dF/dp = 0 marks a direct (FK) singularity, prod dF_k/dtheta1_k = 0 an inverse (IK) "
                  "singularity, where J is unbounded and cond(J) infinite (or huge, where the round-off of a "
                  "length in m leaves the pose a hair inside). At the stretched pose both vanish (to round-off).")]
    return text, out


def mm(length: ArrayLike) -> FloatArray:
    """A length of the model (m) in the thesis's unit (mm), to print beside the thesis's numbers."""
    return np.asarray(length, dtype=float) / THESIS_LENGTH


def metres(length: ArrayLike) -> FloatArray:
    """A length the thesis prints (mm) in the model's unit (m)."""
    return np.asarray(length, dtype=float) * THESIS_LENGTH


def _singular_at(robot: Robot, p: ArrayLike) -> bool:
    try:
        return kin.inverse_kinematics(robot, p, below_base=True).singular
    except RRRTError:
        return False


def _theta1(leg: LegSolution) -> list[float]:
    """theta1 of a LegSolution's cos theta3 >= 0 branches, elbow + first, in degrees."""
    return [float(np.degrees(b.q[0])) for b in leg.branches if b.wrist == 1]


def _paired(thesis: Sequence[float], model: Sequence[float]) -> list[float]:
    """model - thesis for the pairing of the two lists (any order) with the least total difference."""
    pairings = ([model[i] - t for i, t in zip(order, thesis)] for order in itertools.permutations(range(len(model))))
    return min(pairings, key=lambda ds: sum(abs(d) for d in ds))


def _values(js: Sequence[int]) -> str:
    return ("values " if len(js) > 1 else "value ") + " and ".join(str(j) for j in js)


# --- dynamics -------------------------------------------------------------------------------------

def dynamics_section(ctx: ReportContext) -> Section:
    """Thesis §3.4: drive torques and powers of the Table 3-1 robot along the thesis circle."""
    from ..model.dynamics import inverse_dynamics
    from ..model.energy import METRICS, UNITS
    from ..model.robot import preset
    from ..model.trajectory import circle

    robot = preset("thesis-dynamics")
    g, m = robot.geometry, robot.require_inertial()
    traj = circle()
    c = defaults.CIRCLE
    ctx.progress("dynamics: inverse dynamics along the thesis circle")
    res = inverse_dynamics(robot, traj)
    tau, power = res.values["tau"], res.values["power"]
    # Leg k lags leg 1 by k/3 of the period: 100 k samples of 301 over one period.
    tau301 = inverse_dynamics(robot, circle(samples=301)).values["tau"]
    shift = max(float(np.max(np.abs(tau301[100 * k:, k] - tau301[:301 - 100 * k, 0]))) for k in (1, 2))
    lines = [
        f"Robot: preset {robot.name} (thesis Table 3-1): L1 = {g.L1[0]}, L2 = {g.L2[0]}, L3 = {g.L3[0]}, R = {g.R[0]}, "
        f"r = {g.r[0]} m; M1 = {m.masses[0]}, M2 = {m.masses[1]}, M3 = {m.masses[2]}, m_p = {m.platform_mass} kg; "
        f"g = {list(robot.gravity)} m/s².",
        f"Trajectory: the thesis circle x = {c['radius']:g} cos({c['omega']:.6g} t), y = {c['radius']:g} "
        f"sin({c['omega']:.6g} t), z = {c['height']:g} m, 0 ≤ t ≤ {c['duration']:g} s, "
        f"{len(traj.t)} samples. Links are slender rods, the cross massless (spec §6 defaults).",
        "",
        table(["leg", "min τ (N·m)", "max τ (N·m)", "min P (W)", "max P (W)", "thesis figures"],
              [[k + 1, fmt(tau[:, k].min()), fmt(tau[:, k].max()), fmt(power[:, k].min()), fmt(power[:, k].max()),
                f"3-{4 + k}, 3-{7 + k}"] for k in range(LEGS)]),
        "",
        para("The thesis prints these curves without numbers, so they cannot be compared value by value. "
              "Checks that hold here: the three legs' torques are copies of each other shifted by a third of "
              f"the period (largest difference {fmt_g(shift, 2)} N·m), the passive joints carry no torque "
              f"(largest {fmt_g(np.abs(res.values['tau_joint'][:, :, 1:]).max(), 2)} N·m), and the net work over "
              "the closed cycle is zero, as it must be without friction.", 0),
        "",
        "Energies over the circle (trapezoidal rule, spec §7):",
    ]
    energies = res.energies()
    lines += [f"  {name:10s} {energies[name]:12.6g} {UNITS[name]:8s}  {METRICS[name]}" for name in energies]
    f0 = res.values["f_base"][0, :, 0]
    lines += ["", "Reaction forces the base exerts on link 1 at t = 0 (base frame, N):"]
    lines += [f"  leg {k + 1}: {fmt_vec(f0[k])}" for k in range(LEGS)]
    data = {"robot": robot.name, "samples": len(traj.t), "energy": energies,
            "tau_range": [[float(tau[:, k].min()), float(tau[:, k].max())] for k in range(LEGS)],
            "third_period_shift_error": shift}
    if ctx.figures.enabled:
        from .plots import dynamics_figures

        dynamics_figures(res, ctx.figures.path)
    return Section("Dynamics (thesis §3.4)", "\n".join(lines), data)


# --- optimisation ---------------------------------------------------------------------------------

def optimisation_section(ctx: ReportContext) -> Section:
    """Thesis §3.5: the L3 that minimises the drives' energy on the circle, and beyond the thesis."""
    from ..design.optimize import DesignProblem, evaluate, grid_search, optimize
    from ..model.energy import METRICS, UNITS
    from ..model.robot import preset
    from ..model.trajectory import circle, pick_and_place

    claim = thesis_examples()["optimisation"]["L3"]
    robot = preset("thesis-dynamics")
    problem = DesignProblem(robot, (circle(),))
    assert isinstance(problem.metric, str)  # one objective
    lo, hi, unit = problem.lower[0], problem.upper[0], UNITS[problem.metric]
    ctx.progress("optimisation: L3 on the thesis circle (IPOPT)")
    result = optimize(problem)
    thesis_grid = grid_search(problem, np.linspace(lo, hi, defaults.SCAN_SAMPLES))
    at_claim = evaluate(problem, [claim])
    assert at_claim.energy is not None  # the thesis's L3 is feasible
    m = problem.margins
    lines = [
        para(f"The thesis searches L3 in [{lo:g}, {hi:g}] m on a {(hi - lo) / (defaults.SCAN_SAMPLES - 1):g} m grid "
             f"and claims L3 = {claim:g} m; its printed program integrates placeholder torques (T11 = sin(t)*L13, "
             "...), not the dynamic model, so the claim is not evidence (spec §7). Here the metric is "
             f"'{problem.metric}', {METRICS[problem.metric]}, minimised by IPOPT with CasADi derivatives through "
             f"the whole model, subject to every sample being {m.describe()}.", 0),
        "",
        f"Optimum: L3 = {result.x[0]:.6f} m, energy {result.energy:.6f} {unit} "
        + (f"(the best scanned design: {result.note}; " if result.from_scan else
           f"({result.iterations} IPOPT iterations, ") + f"{result.seconds:.2f} s); active constraints: "
        + ("; ".join(result.active) if result.active else "none (interior optimum)") + ".",
        f"The thesis's L3 = {claim:g} m needs {at_claim.energy:.6f} {unit}: "
        f"{at_claim.energy - result.energy:.4f} {unit} "
        f"({100 * (at_claim.energy - result.energy) / at_claim.energy:.1f} %) more than the optimum.",
        "",
        "The thesis's own grid, recomputed with the model:",
        table(["L3 (m)", f"energy ({unit})", "feasible"],
              [[fmt(p.value, 1), fmt(p.energy) if p.feasible else "-", "yes" if p.feasible else "no"]
               for p in thesis_grid]),
    ]
    ctx.progress("optimisation: L1 and L3 over the circle and a pick-and-place cycle")
    both = DesignProblem(robot, (circle(), pick_and_place()), ("L1", "L3"), (0.2, lo), (0.8, hi))
    multi = optimize(both)
    pp = defaults.PICK_AND_PLACE
    lines += [
        "",
        para(f"Beyond the thesis: L1 and L3 together, over the circle and a pick-and-place cycle "
             f"({1000 * pp['lift']:g} mm up, {1000 * pp['span']:g} mm across, {1000 * pp['lift']:g} mm down and "
             f"back at z = {pp['height']:g} m, {pp['law']} law, {pp['cycle_time']:g} s):", 0),
        f"  L1 = {multi.x[0]:.6f} m, L3 = {multi.x[1]:.6f} m, energy {multi.energy:.6f} {unit}"
        + (f" (the best scanned design: {multi.note})" if multi.from_scan else "") + "; the starting design "
        + (f"needs {multi.start.energy:.6f} {unit}, saving {multi.saved:.4f} {unit}" if multi.start.feasible
           else "is infeasible")
        + "; active: " + ("; ".join(multi.active) if multi.active else "none") + ".",
    ]
    data = {"optimum": float(result.x[0]), "energy": result.energy, "thesis_claim": claim,
            "energy_at_thesis_claim": at_claim.energy, "active": list(result.active),
            "two_parameters": {"L1": float(multi.x[0]), "L3": float(multi.x[1]), "energy": multi.energy}}
    if ctx.figures.enabled:
        from .plots import ENERGY_FIGURE, energy_figure

        fine = grid_search(problem, np.linspace(lo, hi, 2 * defaults.GRID_POINTS - 1))
        energy_figure(fine, (result.x[0], result.energy), "L3", problem.metric, unit,
                      ctx.figures.path(ENERGY_FIGURE), claim)
    return Section("Energy-optimal design (thesis §3.5)", "\n".join(lines), data)


# --- design for a prescribed region ---------------------------------------------------------------

def region_section(ctx: ReportContext) -> Section:
    """Beyond the thesis (issue 10): the energy-optimal L1, L2, L3 on the thesis circle that also
    cover a cylinder about the axis, against the optimum without it."""
    from ..analysis.workspace import Cylinder, workspace
    from ..design.optimize import optimize, region_outcome
    from ..model.energy import UNITS

    spec, problem = defaults.DEMO_REGION, region_problem()
    region = problem.region
    assert isinstance(region, Cylinder)  # region_problem's
    assert isinstance(problem.metric, str)  # one objective
    unit, names = UNITS[problem.metric], spec["parameters"]
    ctx.progress("region: L1, L2, L3 on the circle covering the cylinder (IPOPT)")
    result = optimize(problem)
    ctx.progress("region: the same without the cylinder")
    outcome = region_outcome(problem, result)
    coverage, free, cost, dexterity, parts = (problem.region_coverage, outcome.without, outcome.cost,
                                              outcome.dexterity, outcome.parts)
    assert coverage is not None and free is not None and cost is not None  # a region, solved both ways
    box = ", ".join(f"{n} in [{lo:g}, {hi:g}] m" for n, lo, hi in zip(names, problem.lower, problem.upper))

    def design(x: FloatArray) -> str:
        return ", ".join(f"{n} = {v:.6f} m" for n, v in zip(names, x))

    lines = [
        para(f"The energy optimum shrinks the links towards their bounds because nothing asks it to cover a "
             f"workspace. Here the thesis circle (metric '{problem.metric}') must be followed and "
             f"{region.describe()} covered, {box}: {coverage.describe()}; on the circle's samples: "
             f"{problem.margins.describe()}.", 0),
        "",
        f"With the region:    {design(result.x)}, energy {result.energy:.6f} {unit} ({result.status})",
        f"Without the region: {design(free.x)}, energy {free.energy:.6f} {unit} ({free.status})",
        f"Covering the region costs {cost:.6f} {unit} ({100 * cost / free.energy:.1f} %).",
        "Active constraints with the region: " + ("; ".join(result.active) if result.active else "none") + ".",
        "Active without it: " + ("; ".join(free.active) if free.active else "none") + ".",
        "",
        f"Over the {len(coverage.points)} samples (spacing {problem.region_spacing:g} m) at the optimum: GCI "
        f"{fmt(dexterity['gci'], 4)} ± {fmt_g(dexterity['gci_error'], 2)} (mean 1/κ, spec §8; ± its change at half "
        f"the spacing), mean 3/κ_F {fmt(dexterity['gci_frobenius'], 4)} ± {fmt_g(dexterity['gci_frobenius_error'], 2)}, largest κ "
        f"{fmt(dexterity['max_condition'], 3)} and κ_F {fmt(dexterity['max_condition_frobenius'], 3)}.",
        table(["part", "samples", "active constraints (samples)"],
              [[part["part"], part["samples"],
                "; ".join(f"{label} ({c['active']}, the worst at {fmt_vec(c['worst_point'])} m)"
                          for label, c in part["constraints"].items() if c["active"])
                or "-"] for part in parts]),
    ]
    data = {"robot": problem.robot.name, "region": {"radius": region.radius, "z_min": region.z_min, "z_max": region.z_max},
            "parameters": list(names), "optimum": result.x.tolist(), "energy": result.energy,
            "active": list(result.active), "without_region": {"optimum": free.x.tolist(), "energy": free.energy,
                                                              "active": list(free.active)},
            "energy_cost": cost, **dexterity, "parts": parts}
    if ctx.figures.enabled:
        from .plots import REGION_FIGURE, region_figure

        ctx.progress("region: the optimum's workspace")
        region_figure(workspace(problem.robot_at(result.x)), region, ctx.figures.path(REGION_FIGURE), "m",
                      f"W+ of the energy-optimal design covering the cylinder ({design(result.x)})")
    return Section("Design for a prescribed workspace (beyond the thesis)", "\n".join(lines), data)


# --- a Pareto front -------------------------------------------------------------------------------

def _falls(result: "ParetoResult") -> str:
    """Where the GA's hypervolume falls between generations, and why (empty where it never does)."""
    falls = [k + 2 for k, (a, b) in enumerate(zip(result.hypervolume, result.hypervolume[1:])) if b < a]
    if not falls:
        return ""
    return (f" It falls at generation {', '.join(map(str, falls))}: NSGA-II keeps at most the population "
            f"({result.population}) of its non-dominated designs and drops the most crowded, which need not "
            "keep the largest hypervolume.")


def pareto_section(ctx: ReportContext) -> Section:
    """Beyond the thesis (issue 24): the trade-off between the drives' energy on the thesis circle and
    the dexterity over a cylinder the robot must cover, as a Pareto front over L1 and L3 (rrrt pareto),
    beside each objective's optimum alone (rrrt optimize) and the thesis's design."""
    from dataclasses import replace

    from ..design.optimize import evaluate, optimize
    from ..design.pareto import pareto

    spec, problem = defaults.DEMO_PARETO, _pareto_problem()
    coverage = problem.region_coverage
    assert coverage is not None  # the problem has a region
    ctx.ready("pareto")
    ctx.progress("pareto: NSGA-II over L1 and L3, then IPOPT polishing the front")
    result = pareto(problem, spec["objectives"], population=spec["population"], generations=spec["generations"],
                    seed=spec["seed"])
    data = result.data()
    names, units, front = result.objectives, data["units"], result.front
    energy, gci = names  # the energy metric's name, and "gci"
    optima: dict[str, Any] = {}
    for k, name in enumerate(names):
        ctx.progress(f"pareto: the {name} optimum alone (IPOPT)")
        # From the front's best point of it (a scan of the box would cost more than the whole search).
        ends = [min(front, key=lambda p: p.objectives[k]).x] if front else None
        alone = optimize(replace(problem, metric=name), starts=ends)
        optima[name] = {"x": dict(zip(problem.parameters, alone.x.tolist())), "status": alone.status,
                        "active": list(alone.active),
                        "objectives": {other: alone.energy if other == name else
                                       evaluate(replace(problem, metric=other), alone.x).energy for other in names}}

    def design(x: ArrayLike) -> str:
        return ", ".join(f"{n} = {v:.4f} m" for n, v in zip(problem.parameters, np.asarray(x, dtype=float)))

    def values(f: ArrayLike) -> str:  # the objectives as minimised, the GCI shown as itself
        e, g = np.asarray(f, dtype=float)
        return f"{energy} energy {e:.3f} {units[energy]}, GCI {-g:.4f}"

    box = ", ".join(f"{n} in [{lo:g}, {hi:g}] m" for n, lo, hi in zip(problem.parameters, problem.lower, problem.upper))
    lines = [
        para(f"Beyond the thesis: how much energy does dexterity cost? The '{energy}' energy of the drives on the "
             f"thesis circle ({spec['samples']} samples) against the GCI (the mean of 3/κ_F) over "
             f"{coverage.region.describe()}, which every design must cover ({len(coverage.points)} samples, "
             f"spacing {problem.region_spacing:g} m), {box}, robot {problem.robot.name}. Energy against size is "
             "nearly degenerate on the circle (the smallest robot that reaches needs within a few per cent of "
             "the least energy, docs/pareto.md); longer links are more dexterous over the cylinder and cost "
             "energy on the circle.", 0),
        "",
        para(f"{result.algorithm}, population {result.population}, {result.generations} generations, seed "
             f"{result.seed}: {result.evaluations} designs evaluated, then IPOPT polished each point of the last "
             f"front (an ε-constraint solve: the least energy at no less GCI), {result.seconds:.1f} s in all. "
             f"{sum(p.polished for p in front)} of the {len(front)} points are polished, {sum(p.kkt for p in front)} "
             "at a KKT point of IPOPT:", 0),
        "",
        table(["", *(f"{n} (m)" for n in problem.parameters), f"energy ({units[energy]})", "GCI", "polished", "KKT"],
              [[k, *(fmt(v, 4) for v in p.x), fmt(p.objectives[0], 3), fmt(-p.objectives[1], 4),
                "yes" if p.polished else f"no: {p.reason}", "yes" if p.kkt else "no"]
               for k, p in enumerate(front, 1)], "rrrrrll"),
        "",
    ]
    if result.hypervolume:
        assert result.reference is not None  # a generation found feasible designs
        lines += [para(f"Hypervolume (the objective space the front dominates, {units[energy]} × 1; reference "
                       f"point: {values(result.reference)}, the first feasible generation's worst + 10 % of its "
                       f"range): {result.hypervolume[0]:.4f} after the first generation, {result.hypervolume[-1]:.4f} "
                       f"after the last, {result.polished_hypervolume:.4f} polished.{_falls(result)}", 0), ""]
    for name, what in ((energy, "the least energy"), (gci, "the largest GCI")):
        o = optima[name]
        lines.append(para(f"Alone, {what}: {design(list(o['x'].values()))}, {values(list(o['objectives'].values()))} "
                          f"({o['status']}; active: {'; '.join(o['active']) or 'none'}).", 0))
    if front:
        F = np.array([p.objectives for p in front])
        lines.append(para(f"The front's ends: {values(F[0])} ({100 * (F[0, 0] / optima[energy]['objectives'][energy] - 1):.1f} % "
                          f"above the least energy) and {values(F[-1])} (the largest GCI alone is "
                          f"{-optima[gci]['objectives'][gci]:.4f}).", 0))
    if result.start is not None:
        S, F = result.start, np.array([p.objectives for p in front]).reshape(-1, 2)
        dominating = np.flatnonzero(np.all(F <= S, axis=1) & np.any(F < S, axis=1))
        data["start"]["dominated_by"] = [int(k) + 1 for k in dominating]
        text = f"The thesis's design ({design(problem.start)}): {values(S)}; "
        if len(dominating):
            cheapest = dominating[np.argmin(F[dominating, 0])]
            text += (f"{len(dominating)} front point(s) dominate it; point {cheapest + 1} has at least its GCI "
                     f"({-F[cheapest, 1]:.4f}) for {S[0] - F[cheapest, 0]:.3f} {units[energy]} "
                     f"({100 * (1 - F[cheapest, 0] / S[0]):.1f} %) less energy.")
        else:
            # The front's points either side of its GCI (the front is sorted by energy: the GCI rises along it).
            sides = [k for k in (np.flatnonzero(F[:, 1] > S[1])[-1:], np.flatnonzero(F[:, 1] <= S[1])[:1]) if len(k)]

            def beside(k: int) -> str:
                more, dexterous = F[k, 0] > S[0], F[k, 1] < S[1]
                return (f"point {k + 1} needs {abs(F[k, 0] - S[0]):.3f} {units[energy]} {'more' if more else 'less'} "
                        f"for {abs(F[k, 1] - S[1]):.4f} {'more' if dexterous else 'less'} GCI")

            text += "no front point dominates it: " + ", ".join(beside(int(k[0])) for k in sides) + "."
        lines.append(para(text, 0))
    else:
        lines.append(para(f"The thesis's design ({design(problem.start)}) does not cover the cylinder.", 0))
    data.update({"robot": problem.robot.name, "samples": spec["samples"],
                 "region": {"spec": spec["region"], "spacing": problem.region_spacing,
                            "samples": len(coverage.points)},
                 "lower": list(problem.lower), "upper": list(problem.upper), "optima": optima})
    if ctx.figures.enabled:
        from .pareto_plots import FIGURES, pareto_figures

        ctx.progress("pareto: the figures")
        pareto_figures(result, {name: ctx.figures.path(name) for name in FIGURES},
                       {name: list(o["objectives"].values()) for name, o in optima.items()})
    return Section("Pareto front: energy against dexterity (beyond the thesis)", "\n".join(lines), data)


def region_problem() -> "DesignProblem":
    """The region section's design problem (defaults.DEMO_REGION): L1, L2, L3 on the thesis circle,
    covering a cylinder (bench/region.py times it)."""
    from ..analysis.workspace import Cylinder
    from ..design.optimize import DesignProblem, Margins
    from ..model.robot import preset
    from ..model.trajectory import circle

    spec = defaults.DEMO_REGION
    return DesignProblem(preset("thesis-dynamics"), (circle(),), spec["parameters"], spec["lower"], spec["upper"],
                         margins=Margins(max_condition=defaults.MAX_CONDITION),
                         region=Cylinder(spec["radius"], spec["z_min"], spec["z_max"]))


def _pareto_problem() -> "DesignProblem":
    """The Pareto section's design problem (defaults.DEMO_PARETO)."""
    from ..design.optimize import DesignProblem
    from ..model.robot import preset
    from ..model.trajectory import circle

    spec = defaults.DEMO_PARETO
    return DesignProblem(preset("thesis-dynamics"), (circle(samples=spec["samples"]),), spec["parameters"], spec["lower"],
                         spec["upper"], region=spec["region"], region_spacing=spec["region_spacing"])


def _prepare_pareto() -> None:
    from ..design.pareto import prepare

    prepare(_pareto_problem(), defaults.DEMO_PARETO["objectives"])


# --- motion planning ------------------------------------------------------------------------------

def planning_section(ctx: ReportContext) -> Section:
    """Beyond the thesis: the pick-and-place's motion planned for least energy at its cycle time, and
    for least time under a torque bound (rrrt plan), against cycloidal moves through the same points."""
    from ..design.plan import plan, reference
    from ..model.dynamics import inverse_dynamics
    from ..model.energy import UNITS
    from ..model.trajectory import pick_and_place

    least_problem, fastest_problem = _plan_problems()
    robot, W, metric, N = least_problem.robot, least_problem.waypoints, least_problem.metric, least_problem.intervals
    pp, T, bound, unit = defaults.PICK_AND_PLACE, least_problem.duration, fastest_problem.max_torque, UNITS[metric]
    assert T is not None and bound is not None  # _plan_problems sets both
    ctx.ready("planning")
    ctx.progress("planning: the least-energy pick-and-place")
    least = plan(least_problem)
    ctx.progress("planning: the fastest pick-and-place under the torque bound")
    fastest = plan(fastest_problem)
    assert least.reference_energy is not None and least.reference_motion is not None  # compared at the same duration

    def cycloidal_peak(duration: float) -> float:  # finely sampled: the bound must hold between the plan's samples too
        samples = reference(least.problem, np.linspace(0.0, duration, 20 * N + 1))
        return float(np.abs(inverse_dynamics(robot, samples).values["tau"]).max())

    lo, hi = 0.01 * T, 10 * T  # the cycloidal moves' peak torque falls with their duration: bisect
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if cycloidal_peak(mid) <= bound else (mid, hi)
    cycloidal_time, peak_at_T = hi, cycloidal_peak(T)
    demo_cycle = inverse_dynamics(robot, pick_and_place()).energies()[metric]
    saving = 1 - least.energy / least.reference_energy
    planned_peak, excess = fastest.motion.peak_torque, fastest.motion.excess["torque"]
    lines = [
        para(f"Beyond the thesis: the pick-and-place cycle of the optimisation section ({len(W)} corners, "
             f"{1000 * pp['lift']:g} mm up, {1000 * pp['span']:g} mm across, down and back at z = {pp['height']:g} m), "
             f"robot {robot.name}, planned by `rrrt plan --rest`: at rest at the pick point at the start and the "
             f"end, the path and timing free between the corners (the plan passes the others without stopping, "
             f"where the cycloidal moves stop at each), {N} collocation intervals, every sample reachable with the "
             "optimiser's margins. Both plans are local optima that IPOPT reaches from cycloidal moves through the "
             "corners (the problems are not convex).", 0),
        "",
        para(f"Least '{metric}' energy in {T:g} s: {least.energy:.4f} ± {least.motion.energy_error:.1g} {unit} "
             f"(of the planned motion, evaluated {defaults.PLAN_DENSE_SAMPLES} times per interval; the optimiser's "
             f"quadrature over its knots gives {least.quadrature_energy:.4f} {unit}; {least.iterations} IPOPT "
             f"iterations, {least.seconds:.2f} s; peak |τ| {least.motion.peak_torque:.2f} N·m, peak drive speed "
             f"{least.motion.peak_speed:.3f} rad/s); cycloidal moves through the same corners in the same time "
             f"(move times ∝ √length) need {least.reference_energy:.4f} {unit} (peak |τ| "
             f"{least.reference_motion.peak_torque:.2f} N·m, {least.reference_motion.peak_speed:.3f} rad/s): the "
             f"plan saves {100 * saving:.1f} %. The "
             f"optimisation section's cycle (a quarter of each half on the vertical moves) needs {demo_cycle:.4f} "
             f"{unit}.", 0),
        "",
        para(f"Least time under |τ| ≤ {bound:g} N·m on every drive: {fastest.duration:.4f} s "
             f"({fastest.iterations} IPOPT iterations, {fastest.seconds:.2f} s; active: "
             + (", ".join(fastest.active) or "none") + f"; peak |τ| {planned_peak:.3f} N·m, "
             + (f"{100 * excess:.2g} % over the bound between the knots" if excess > 0 else "within the bound")
             + f"), its '{metric}' energy {fastest.energy:.4f} {unit}. The cycloidal moves meet the bound from {cycloidal_time:.4f} s on: the "
             f"plan is {100 * (1 - fastest.duration / cycloidal_time):.1f} % faster with the same drives. The bound "
             f"is {100 * (bound / peak_at_T - 1):.0f} % above the {peak_at_T:.2f} N·m the cycloidal moves need "
             f"at {T:g} s (drives sized for that cycle).", 0),
    ]
    data = {"robot": robot.name, "waypoints": W.tolist(), "metric": metric, "intervals": N, "duration": T,
            "least_energy": _plan_data(least), "cycloidal_energy": least.reference_energy, "saving": saving,
            "demo_cycle_energy": demo_cycle,
            "time_optimal": {**_plan_data(fastest), "max_torque": bound, "cycloidal_duration": cycloidal_time, "cycloidal_peak_torque_at_duration": peak_at_T}}
    if ctx.figures.enabled:
        from .plots import DEMO_PLAN_FIGURES, plan_figures

        for goal, result in (("energy", least), ("time", fastest)):
            plan_figures(result, {name: ctx.figures.path(file) for name, file in DEMO_PLAN_FIGURES[goal].items()})
    return Section("Motion planning: the pick-and-place (beyond the thesis)", "\n".join(lines), data)


def _plan_data(result: "PlanResult") -> dict[str, Any]:
    tr, motion = result.trajectory, result.motion
    return {"energy": result.energy, "energy_error": motion.energy_error, "quadrature_energy": result.quadrature_energy,
            "peak_torque": motion.peak_torque, "peak_speed": motion.peak_speed, "bound_excess": motion.excess,
            "duration": result.duration, "iterations": result.iterations,
            "seconds": result.seconds, "active_bounds": list(result.active),
            "trajectory": {"t": tr.t.tolist(), "p": tr.p.tolist(), "pd": tr.pd.tolist(), "pdd": tr.pdd.tolist()}}


def _plan_problems() -> tuple["PlanProblem", "PlanProblem"]:
    """The planning section's problems: least energy at the cycle time, least time under the bound."""
    from ..design.plan import PlanProblem
    from ..model.robot import preset
    from ..model.trajectory import pick_and_place_waypoints

    robot, W, metric, N = preset("thesis-dynamics"), pick_and_place_waypoints(), defaults.METRIC, defaults.PLAN_INTERVALS
    return (PlanProblem(robot, W, defaults.PICK_AND_PLACE["cycle_time"], metric=metric, intervals=N, rest=True),
            PlanProblem(robot, W, time_optimal=True, metric=metric, max_torque=defaults.PLAN_DEMO_MAX_TORQUE,
                        intervals=N, rest=True))


def _prepare_plans() -> None:
    from ..design.plan import prepare

    for problem in _plan_problems():
        prepare(problem)


# --- kinematic calibration ------------------------------------------------------------------------

def calibration_section(ctx: ReportContext) -> Section:
    """Beyond the thesis (issue 25): a robot built with per-leg errors, measured with noise at the
    poses rrrt calibrate --plan chooses, identified by rrrt calibrate, against its known errors."""
    from ..analysis.accuracy import LEG_PARAMETERS, PARAMETERS, nominal
    from ..identify.calibration import calibrate, calibration_poses
    from ..model.kinematics import forward_kinematics
    from ..model.robot import preset
    from .calibration_plots import FIGURES, calibration_figures, calibration_plot

    spec = defaults.DEMO_CALIBRATION
    robot, rng = preset("thesis-dynamics"), np.random.default_rng(spec["seed"])
    ctx.progress(f"calibration: planning {spec['poses']} poses")
    plan = calibration_poses(robot, spec["poses"])
    built = robot.with_geometry(**{n: tuple(np.add(getattr(robot.geometry, n), rng.normal(0, spec["errors"], LEGS)))
                                   for n in LEG_PARAMETERS})
    p = np.array([forward_kinematics(built, t, guess=g).p for t, g in zip(plan.theta1, plan.p)])
    p += rng.normal(0, spec["noise"], p.shape)
    ctx.progress("calibration: identifying the 21 parameters")
    result = calibrate(robot, plan.theta1, p, np.full(3, spec["noise"]))
    drawn = calibration_plot(result, built)
    assert drawn.truth is not None  # given
    z = (drawn.change - drawn.truth) / drawn.std_error
    standardised = {name: float(v) for name, v, gauge in zip(drawn.names, z, drawn.gauge) if not gauge}
    worst = max(standardised, key=lambda name: abs(standardised[name]))
    lines = [para(
        f"Beyond the thesis: kinematic calibration (`rrrt calibrate`, docs/calibration.md; the setting of "
        f"examples/calibration.py). Robot {robot.name} as built, every leg's lengths, radii, angle and encoder "
        f"zero off by N(0, {1e3 * spec['errors']:g} mm or mrad) (seed {spec['seed']}), is measured at the "
        f"{len(plan.p)} poses `rrrt calibrate --plan {len(plan.p)}` chooses from {plan.candidates} candidates "
        f"(O1 = {plan.o1:.4g}), with {1e6 * spec['noise']:g} µm Gaussian noise per axis. The "
        f"{len(result.parameters)} parameters have rank {result.rank} "
        f"({', '.join(u.describe() for u in result.unidentifiable)} held at the nominal): position error RMS "
        f"{1e3 * result.rms(False):.4g} mm before, {1e6 * result.rms():.4g} µm after; χ²/dof = "
        f"{result.residual_variance:.3f} ({result.dof} degrees of freedom). Against the built robot, the "
        f"{len(standardised)} identifiable quantities lie within {abs(standardised[worst]):.2f} standard errors "
        f"(the largest: {worst}).", 0)]
    data = {"robot": robot.name, **spec, "theta1": plan.theta1.tolist(), "p_measured": p.tolist(),
            "truth": dict(zip(PARAMETERS, nominal(built).tolist())), "identified": result.estimates,
            "std_error": dict(zip(result.parameters, result.std_error.tolist())), "rank": result.rank,
            "held": [u.describe() for u in result.unidentifiable], "chi2": result.chi2, "dof": result.dof,
            "rms_before": result.rms(False), "rms_after": result.rms(), "standardised_errors": standardised}
    if ctx.figures.enabled:
        calibration_figures(result, {name: ctx.figures.path(name) for name in FIGURES}, truth=built)
    return Section("Kinematic calibration (beyond the thesis)", "\n".join(lines), data)


#: Work started when the report starts, by section: the Pareto section's batched evaluation (seconds
#: on first use) and the planning section's compiles (tens of seconds) run on another core while the
#: sections before them compute.
AHEAD = {"pareto": _prepare_pareto, "planning": _prepare_plans}

#: The report's sections, in order: (name, function(ctx) -> Section | str).
SECTIONS = (("kinematics", kinematics_section), ("dynamics", dynamics_section),
            ("optimisation", optimisation_section), ("region", region_section), ("pareto", pareto_section),
            ("planning", planning_section), ("calibration", calibration_section))
