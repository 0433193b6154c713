"""The tables of docs/PAPER.md from the runs ``make paper`` lays out (``report report.paper=DIR``).

``make paper`` trains every claim's grid at 3 seeds under ``DIR/grids/<grid>/`` and flies each
seed's policy for C1-C3 and the gusty study under ``DIR/c1``, ``DIR/c2``, ``DIR/c3``, ``DIR/gusty``
(evaluate multiruns whose cells differ in ``seed`` only). :func:`tables` turns them into one markdown
table per section of the page, each followed by its verdicts; :func:`splice` puts each table into the
page between its markers::

    <!-- make paper: c2 -->
    ...
    <!-- end make paper: c2 -->

Every success reads as the seeds' mean ± std and, in brackets, Wilson's 95 % interval over all the
flights (:mod:`fwexp.eval.intervals`); a verdict says "supported" only where both are apart.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

from fwexp.eval import cells, robustness
from fwexp.eval.intervals import Rate, compare
from fwexp.eval.reporting import ReportError, find_runs, load_row

SETS = ("steps", "heldout")  # the sets a trained cell is judged on (train.final_eval)
WINDS = ("calm", "light", "moderate", "severe", "gusty")
PID = "pid_tuned"


@dataclass
class Arm:
    """One controller on one set in one wind: the rows of its seeds (or the one run)."""

    label: str
    rows: list

    def rate(self, kind: str = "success", channel: str = "all") -> Rate | None:
        return cells.rate({"members": self.rows}, kind, channel)

    def success(self, kind: str = "success", channel: str = "all") -> str:
        rate = self.rate(kind, channel)
        return "—" if rate is None else rate.text()

    def mean(self, key: str, sub: str | None = None, fmt: str = "{:.2f}") -> str:
        pair = cells.mean_std([r.get(key, {}).get(sub) if sub else r.get(key) for r in cells.distinct(self.rows)])
        if pair is None:
            return "—"
        return fmt.format(pair[0]) + (f" ± {fmt.format(pair[1])}" if len(cells.distinct(self.rows)) > 1 else "")

    def per_seed(self) -> str:
        rate = self.rate()
        return "—" if rate is None else ", ".join(f"{100 * r:.0f}" for r in rate.per_seed)


class Runs:
    """Every metrics.json below ``root``, each with its path relative to ``root`` and its overrides."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.rows = []
        for path in find_runs([str(self.root)]):
            row = load_row(path)
            row["where"] = path.parent.resolve().relative_to(self.root.resolve()).as_posix()
            row["overrides"] = set(cells.overrides(row["dir"]))
            row["compared"] = cells.is_compared(row["dir"])
            self.rows.append(row)

    def arm(self, label: str, under: str, scenarios: str = "steps", wind: str = "moderate", *, compared: bool = False,
            has: Iterable[str] = (), keep: Callable[[dict], bool] | None = None) -> Arm:
        """The rows below ``under`` on ``scenarios`` in ``wind`` whose overrides include every one of ``has``:
        the run's own controller, or (``compared``) the one flown beside it."""
        rows = [r for r in self.rows if (r["where"] + "/").startswith(under.rstrip("/") + "/")
                and r["scenarios"] == scenarios and r["wind"] == wind and r["compared"] == compared
                and set(has) <= r["overrides"] and (keep is None or keep(r))]
        return Arm(label, rows)


# --------------------------------------------------------------------------- tables

_ARM_HEADER = ("| arm | set | wind | success all (%) | feasible success (%) | strict all (%) "
               "| success φ / θ / Va (%) | RMSE φ / θ (deg) | RMSE Va (m/s) | ctrl var (1/s) | all, per seed (%) |")


def arm_row(arm: Arm, scenarios: str, wind: str) -> str:
    channels = " / ".join(arm.success("success", c) for c in ("roll", "pitch", "airspeed"))
    cols = (arm.label, f"`{scenarios}`", wind, arm.success(), arm.success("success_feasible"),
            arm.success("success_strict"), channels,
            f"{arm.mean('rmse', 'roll_deg')} / {arm.mean('rmse', 'pitch_deg')}", arm.mean("rmse", "airspeed_mps"),
            arm.mean("control_variation"), arm.per_seed())
    return "| " + " | ".join(cols) + " |"


def verdict(claim: str, claimed: Arm, against: Arm, where: str) -> str:
    """One line: the claim, both successes and the verdict on them (``missing`` without runs)."""
    a, b = claimed.rate(), against.rate()
    if a is None or b is None:
        return f"- {claim} ({where}): no runs of {claimed.label if a is None else against.label}: **missing**"
    return (f"- {claim} ({where}): {claimed.label} {a.text()} against {against.label} {b.text()} "
            f"({a.seeds} and {b.seeds} seeds, {sum(a.flights)} and {sum(b.flights)} flights): **{compare(a, b)}**")


def arm_table(arms: Sequence[tuple[Arm, str, str]], verdicts: Sequence[str]) -> str:
    lines = [_ARM_HEADER, "|" + "---|" * _ARM_HEADER.count(" | ") + "---|"]
    lines += [arm_row(arm, s, w) for arm, s, w in arms]
    return "\n".join(lines + ["", "Verdicts (success all; Wilson 95 % intervals and seed spreads apart):", *verdicts])


def _pid(runs: Runs, scenarios: str) -> Arm:
    """The tuned PID on ``scenarios`` in moderate air: flown beside C2's policies (steps), or alone."""
    if scenarios == "steps":
        return runs.arm("tuned PID", "c2", compared=True)
    return runs.arm("tuned PID", f"pid_{scenarios}", scenarios)


def _trained(runs: Runs, arms: Sequence[tuple[str, str, Sequence[str]]], claims: Sequence[tuple[str, int, int]]) -> str:
    """A table of trained arms (label, grid dir, overrides) on both sets beside the PID; verdicts
    (claim, index of claimed arm, index of the one against) on each set."""
    rows, verdicts = [], []
    for scenarios in SETS:
        built = [runs.arm(label, under, scenarios, has=has) for label, under, has in arms]
        rows += [(a, scenarios, "moderate") for a in built + [_pid(runs, scenarios)]]
        verdicts += [verdict(claim, built[i], built[j], f"`{scenarios}`") for claim, i, j in claims]
        verdicts.append(verdict("against the PID", built[0], _pid(runs, scenarios), f"`{scenarios}`"))
    return arm_table(rows, verdicts)


def c1(runs: Runs) -> str:
    rows, verdicts = [], []
    for scenarios in ("paper_steps", "paper_sines"):
        ppo = runs.arm("PPO", f"c1/{scenarios}", scenarios, "calm")
        pid = runs.arm("tuned PID", f"c1/{scenarios}", scenarios, "calm", compared=True)
        rows += [(ppo, scenarios, "calm"), (pid, scenarios, "calm")]
        verdicts.append(verdict("C1: PPO tracks as well as the PID", ppo, pid, f"`{scenarios}`"))
    return arm_table(rows, verdicts)


def c2(runs: Runs) -> str:
    """The paper's system (the policy flying alone) and fwexp's default (the residual, ``c2_residual``)
    beside the PID in each wind."""
    rows, verdicts = [], []
    for wind in WINDS:
        ppo, pid = runs.arm("PPO", "c2", wind=wind), runs.arm("tuned PID", "c2", wind=wind, compared=True)
        residual = runs.arm("PPO correcting the PID (residual)", "c2_residual", wind=wind)
        rows += [(ppo, "steps", wind), (residual, "steps", wind), (pid, "steps", wind)]
        verdicts.append(verdict("C2: PPO more stable than the PID in wind", ppo, pid, wind))
        verdicts.append(verdict("C2, the residual: more stable than the PID", residual, pid, wind))
    return arm_table(rows, verdicts)


def c3(runs: Runs) -> str:
    """Per perturbation (docs/ROBUSTNESS.md): both controllers' success, attitude success, verdict."""
    labels = sorted({robustness.perturbation(r).label() for r in runs.rows if r["where"].startswith("c3/")},
                    key=lambda lab: (lab != "nominal", lab))
    header = ("| perturbation | PPO success all (%) | PID success all (%) | PPO roll / pitch success (%) "
              "| PID roll / pitch success (%) | PPO RMSE φ / θ (deg) | PID RMSE φ / θ (deg) | verdict |")
    lines = [header, "|" + "---|" * header.count(" | ") + "---|"]
    for label in labels:
        keep = (lambda r, lab=label: robustness.perturbation(r).label() == lab)
        ppo, pid = runs.arm("PPO", "c3", keep=keep), runs.arm("tuned PID", "c3", compared=True, keep=keep)
        a, b = ppo.rate(), pid.rate()
        cols = (label, ppo.success(), pid.success(),
                *(f"{x.success('success', 'roll')} / {x.success('success', 'pitch')}" for x in (ppo, pid)),
                *(f"{x.mean('rmse', 'roll_deg')} / {x.mean('rmse', 'pitch_deg')}" for x in (ppo, pid)),
                "missing" if a is None or b is None else compare(a, b))
        lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines + ["", "Verdict: PPO succeeds more often than the PID on the changed aircraft (success all; "
                                  "Wilson 95 % intervals and seed spreads apart)."])


# the trained arms of each section: (label, grid dir, overrides its cells carry); the figures draw the same
C4_ARMS = (("μ curriculum (`curriculum`)", "grids/paper_c4", ("reward=curriculum",)),
           ("fixed μ (`shaped`)", "grids/paper_c4", ("reward=shaped",)))
C5_ARMS = (("CNN, m = 5 (`cnn_mlp`)", "grids/paper_c5", ("policy=cnn_mlp",)),
           ("MLP, flat m = 5 (`mlp`)", "grids/paper_c4", ("reward=shaped",)),
           ("MLP, m = 1 (`mlp_m1`)", "grids/paper_c5", ("policy=mlp_m1",)))
C4_LITERAL_ARMS = (("μ shrinking (the paper's)", "grids/paper_literal_c4", ("reward.schedule.name=exponential",)),
                   ("μ fixed (ablation)", "grids/paper_literal_c4", ("reward.schedule.name=constant",)))
C5_LITERAL_ARMS = (("CNN, m = 5 (the paper's)", "grids/paper_literal_c4", ("reward.schedule.name=exponential",)),
                   ("MLP, flat m = 5", "grids/paper_literal_c5", ("policy=mlp",)),
                   ("MLP, m = 1", "grids/paper_literal_c5", ("policy=mlp_m1",)))
TRAINED_ARMS = {"c4": C4_ARMS, "c5": C5_ARMS, "c4_literal": C4_LITERAL_ARMS, "c5_literal": C5_LITERAL_ARMS}


def c4(runs: Runs) -> str:
    return _trained(runs, C4_ARMS, [("C4: the μ curriculum helps", 0, 1)])


def c5(runs: Runs) -> str:
    return _trained(runs, C5_ARMS, [("C5: the CNN helps, against the flat MLP", 0, 1),
                                    ("C5: the CNN helps, against m = 1", 0, 2)])


def c4_literal(runs: Runs) -> str:
    return _trained(runs, C4_LITERAL_ARMS, [("C4 literal: the μ curriculum helps", 0, 1)])


def c5_literal(runs: Runs) -> str:
    return _trained(runs, C5_LITERAL_ARMS, [("C5 literal: the CNN helps, against the flat MLP", 0, 1),
                                            ("C5 literal: the CNN helps, against m = 1", 0, 2)])


def gusty(runs: Runs) -> str:
    rows, verdicts = [], []
    for wind in ("calm", "moderate", "severe", "gusty"):
        trained = runs.arm("gusty-trained PPO", "gusty", wind=wind)
        rows += [(trained, "steps", wind), (runs.arm("moderate-trained PPO (C2)", "c2", wind=wind), "steps", wind),
                 (runs.arm("tuned PID", "c2", wind=wind, compared=True), "steps", wind)]
    verdicts.append(verdict("training in gusts helps in gusts", runs.arm("gusty-trained PPO", "gusty", wind="gusty"),
                            runs.arm("moderate-trained PPO", "c2", wind="gusty"), "gusty"))
    return arm_table(rows, verdicts)


TABLES: dict[str, Callable[[Runs], str]] = {
    "c1": c1, "c2": c2, "c3": c3, "c4": c4, "c5": c5, "c4_literal": c4_literal, "c5_literal": c5_literal,
    "gusty": gusty,
}


def glance(texts: dict[str, str]) -> str:
    """The verdicts at a glance: every verdict line of the tables, one row each (C3's per row)."""
    header = "| section | claim | the numbers (success all, %) | verdict |"
    lines = [header, "|---|---|---|---|"]
    for name, text in texts.items():
        for line in text.splitlines():
            m = re.match(r"- (.+?) \((.+?)\): (.*): \*\*(.+)\*\*$", line)
            if m:
                claim, where, numbers, said = m.groups()
                lines.append(f"| {name} | {claim} ({where}) | {numbers} | **{said}** |")
            elif name == "c3" and line.startswith("| ") and not line.startswith(("| perturbation", "|---")):
                cols = [c.strip() for c in line.strip("|").split("|")]
                lines.append(f"| c3 | PPO more robust than the PID ({cols[0]}) | {cols[1]} against {cols[2]} | **{cols[-1]}** |")
    return "\n".join(lines)


def tables(root: Path) -> dict[str, str]:
    """``{name: markdown}`` of every table of the page, from the runs under ``root``, and the
    verdicts at a glance (``glance``) gathered from them."""
    runs = Runs(root)
    texts = {name: build(runs) for name, build in TABLES.items()}
    return {"glance": glance(texts), **texts}


def write(root: Path, out_dir: Path) -> dict[str, Path]:
    """Each table as ``out_dir/<name>.md``; the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, text in tables(root).items():
        written[name] = out_dir / f"{name}.md"
        written[name].write_text(text + "\n")
    return written


def _block(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- make paper: {re.escape(name)} -->\n)(.*?)(<!-- end make paper: {re.escape(name)} -->)",
                      re.S)


def blocks(page: str) -> dict[str, str]:
    """``{name: text}`` between each pair of markers of ``page``."""
    return {m.group(1): m.group(2) for m in re.finditer(r"<!-- make paper: (\S+) -->\n(.*?)<!-- end make paper: \1 -->",
                                                       page, re.S)}


def splice(page: str, texts: dict[str, str]) -> str:
    """``page`` with every table of ``texts`` between its markers; a table with no markers is an error."""
    for name, text in texts.items():
        pattern = _block(name)
        if not pattern.search(page):
            raise ReportError(f"report.page: no '<!-- make paper: {name} -->' ... '<!-- end make paper: {name} -->' block")
        page = pattern.sub(lambda m: m.group(1) + text.rstrip("\n") + "\n" + m.group(3), page)
    return page
