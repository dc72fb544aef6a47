"""The report builds from a results directory alone, contains every table and figure, and names the episode
files it had to skip."""

from __future__ import annotations

import base64
import math
import re
import warnings

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from fatigue_auction.validation.analysis import report
from fatigue_auction.validation.campaign.results import EpisodeOutput, EpisodeSpec, Manifest, ResultsWriter, table_path
from fatigue_auction.validation.cli.main import main

METHODS = ("baseline", "paper", "los")
EPISODES = 4
CYCLES = 1200
REGIONS = ("back", "shoulder")


def _episode(method: str, episode: int) -> EpisodeOutput:
    """A synthetic episode with every documented table; numbers differ by method so the statistics have work."""
    rng = np.random.default_rng([METHODS.index(method), episode])
    n = CYCLES
    cycle = np.arange(n, dtype=np.int32)
    rate = {"baseline": 2.0e-4, "paper": 1.6e-4}.get(method, 1.7e-4)
    fatigue = np.clip(0.1 + rate * cycle + rng.normal(0, 0.01, n), 0, 1)
    active = rng.random(n) < {"baseline": 0.5, "paper": 0.6}.get(method, 0.58)
    klass = rng.choice(4, n, p=[0.9, 0.09, 0.008, 0.002]).astype(np.int8)
    cycles = {
        "cycle": cycle,
        "t": cycle * 0.1,
        "fatigue": fatigue,
        "semaphore": (fatigue > 0.3).astype(np.int8),
        "robot_active": active,
        "human_state": rng.integers(0, 3, n).astype(np.int8),
        "speed_scale": rng.random(n),
        "min_distance": 0.3 + rng.random(n),
        "protective_distance": np.full(n, 0.5),
        "cycle_class": klass,
        "closest_region": np.array(["hand"] * n, dtype=object),
        "robot_energy_j": rng.random(n),
        "pending": rng.integers(0, 6, n).astype(np.int16),
        "tasks_done": np.cumsum(rng.random(n) < 0.02).astype(np.int32),
        "products_done": np.cumsum(rng.random(n) < 0.004).astype(np.int32),
        "auction": np.ones(n, bool),
        "n_bids": rng.integers(1, 9, n).astype(np.int32),
        **{f"fatigue_{r}": fatigue * (1 + i * 0.1) for i, r in enumerate(REGIONS)},
    }
    tables = {"cycles": pa.table({k: pa.array(v.tolist() if v.dtype == object else v) for k, v in cycles.items()})}
    if method != "baseline":
        tables.update(_auction_tables(method, rng))
    minutes = n * 0.1 / 60
    summary = {
        "cycles": n,
        "sim_minutes": minutes,
        "active_cycles_per_min": float(active.sum() / minutes),
        "tasks_per_min": float(cycles["tasks_done"][-1] / minutes),
        "products_per_min": float(cycles["products_done"][-1] / minutes),
        **_per_hour(cycles, n * 0.1),
        "mean_fatigue": float(fatigue.mean()),
        "robot_utilisation_pct": 100 * float(active.mean()),
        "collision_free_pct": 100 * (1 - float(np.mean(klass == 3))),
        "intended_contact_pct": 100 * float(np.mean(klass == 4)),
        "contacts_above_pfl": 0,
        "separation_compliance_pct": 100 * (1 - float(np.mean((klass == 2) | (klass == 3)))),
    }
    return EpisodeOutput(tables, summary)


def _per_hour(cycles: dict[str, np.ndarray], end_s: float, warmup_s: float = 44.0) -> dict[str, float]:
    """The throughput columns from the synthetic counters (the counters at the last cycle of the warm-up)."""
    warm = int(np.searchsorted(cycles["t"], warmup_s, side="right")) - 1
    out: dict[str, float] = {"warmup_s": warmup_s}
    for what in ("tasks", "products"):
        done = cycles[f"{what}_done"]
        out[f"{what}_done"] = int(done[-1])
        out[f"{what}_done_steady"] = int(done[-1] - done[warm])
        out[f"{what}_per_hour"] = float(done[-1] / (end_s / 3600))
        out[f"{what}_per_hour_steady"] = float((done[-1] - done[warm]) / ((end_s - warmup_s) / 3600))
    return out


def _auction_tables(method: str, rng: np.random.Generator) -> dict[str, pa.Table]:
    """Rounds with real instances (two agents, singleton and pair bundles), decisions and round timings."""
    rounds: dict[str, list] = {
        k: []
        for k in (
            "cycle",
            "n_tasks",
            "n_bids",
            "allocator",
            "welfare",
            "value_paper",
            "value_los",
            "value_local_search",
            "optimum",
            "ratio",
            "lp_bound",
            "dual_bound",
            "status",
            "bid_agent",
            "bid_ptr",
            "bid_tasks",
            "bid_values",
            "bid_durations",
            "capacities",
        )
    }
    decisions: dict[str, list] = {
        k: []
        for k in (
            "cycle",
            "agent",
            "tasks",
            "bid",
            "term_value",
            "term_time",
            "term_energy",
            "term_proximity",
            "term_fatigue",
            "term_complexity",
            "synergy",
        )
    }
    for c in range(0, CYCLES, 10):
        n_tasks = int(rng.integers(2, 5))
        bundles = [[t] for t in range(n_tasks)] + [[t, t + 1] for t in range(n_tasks - 1)]
        m = len(bundles)
        values = rng.uniform(0.5, 2.0, m)
        opt = float(values.max() * 1.5)
        welfare = opt * float(rng.uniform(0.7, 1.0))
        checked = c % 30 != 0
        rounds["cycle"].append(c)
        rounds["n_tasks"].append(n_tasks)
        rounds["n_bids"].append(m)
        rounds["allocator"].append(method)
        rounds["welfare"].append(welfare)
        for g in ("paper", "los", "local_search"):
            rounds[f"value_{g}"].append(welfare * float(rng.uniform(0.9, 1.0)))
        rounds["optimum"].append(opt if checked else math.nan)
        rounds["ratio"].append(welfare / opt if checked else math.nan)
        rounds["lp_bound"].append(opt * 1.05)
        rounds["dual_bound"].append(opt if checked else math.nan)
        rounds["status"].append("optimal" if checked else "unchecked")
        rounds["bid_agent"].append([j % 2 for j in range(m)])
        rounds["bid_ptr"].append(np.cumsum([0] + [len(b) for b in bundles]).tolist())
        rounds["bid_tasks"].append([t for b in bundles for t in b])
        rounds["bid_values"].append(values.tolist())
        rounds["bid_durations"].append(rng.uniform(5, 15, m).tolist())
        rounds["capacities"].append([30.0, 30.0])
        for agent in ("robot", "human"):
            decisions["cycle"].append(c)
            decisions["agent"].append(agent)
            decisions["tasks"].append("0")
            t = rng.random(5) * (np.array([1, 1, 0.1, 0, 0]) if agent == "robot" else np.array([0, 0, 0, 1, 1]))
            decisions["bid"].append(2.0 - t.sum())
            decisions["term_value"].append(2.0)
            for name, v in zip(("time", "energy", "proximity", "fatigue", "complexity"), t, strict=True):
                decisions[f"term_{name}"].append(float(v))
            decisions["synergy"].append(0.0)
    k = len(rounds["cycle"])
    timings = {
        "cycle": rounds["cycle"],
        "allocator_us": rng.lognormal(3, 0.5, k).tolist(),
        "oracle_us": rng.lognormal(7, 0.5, k).tolist(),
    }
    list_types = {"bid_agent": pa.list_(pa.int32()), "bid_ptr": pa.list_(pa.int32()), "bid_tasks": pa.list_(pa.int32())}
    return {
        "rounds": pa.table({k: pa.array(v, type=list_types.get(k)) for k, v in rounds.items()}),
        "decisions": pa.table(decisions),
        "round_timings": pa.table(timings),
    }


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    specs = [EpisodeSpec(m, e, 1000 + e) for m in METHODS for e in range(EPISODES)]
    with ResultsWriter(out) as writer:
        writer.write_manifest(
            Manifest(
                scenario={"episode": {"cycles": CYCLES}},
                options={"cycles": CYCLES},
                fmu_hashes={"linear.fmu": "ab" * 32},
                command=["fatigue-auction", "run"],
            ),
            specs,
        )
        for spec in specs:
            writer.write_episode(spec, _episode(spec.method, spec.episode))
        writer.write_episodes()
    return out


@pytest.fixture(scope="module")
def built(results_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean directory gives no warnings
        return report.build_report(results_dir)


def _blocks(rep: report.Report, kind: type) -> list:
    return [b for s in rep.sections for b in s.blocks if isinstance(b, kind)]


def test_report_has_every_table_and_figure(built):
    titles = {t.title for t in _blocks(built, report.Table)}
    for title in (
        "Per method",
        "Verdict per claim",
        "One-way ANOVA",
        "Tukey HSD",
        "Shapiro-Wilk",
        "Rounds by oracle status",
        "Welfare / optimum per round",
        "Welfare / optimum by the round's number of tasks",
        "Worst rounds",
        "Latency per round",
        "Share of winning bids by deciding term",
        "Versions",
        "FMUs (SHA-256)",
        "Episodes and seeds",
        "Certified bound: welfare / LP bound (every round, checked or not)",
        "Every logged greedy against the optimum (all checked rounds, all methods)",
    ):
        assert title in titles, title
    names = {i.name for i in _blocks(built, report.Image)}
    assert names == {
        "fatigue_over_cycles",
        "utilisation_over_cycles",
        "safety_events",
        "episode_boxplots",
        "ratio_distribution",
        "ratio_vs_size",
        "latency",
    }
    for image in _blocks(built, report.Image):
        assert image.png.startswith(b"\x89PNG\r\n\x1a\n")
    assert not {"Missing or corrupt episode files", "Absent data"} & {s.title for s in built.sections}


def test_table_2_numbers_come_from_the_episodes(built, results_dir):
    from fatigue_auction.validation.analysis.stats import describe
    from fatigue_auction.validation.campaign.results import read_episodes

    table = next(t for t in _blocks(built, report.Table) if t.title == "Per method").frame
    ep = read_episodes(results_dir)
    row = table[(table["method"] == "paper") & table["metric"].str.startswith("mean fatigue")].iloc[0]
    s = describe(ep.loc[ep["method"] == "paper", "mean_fatigue"])
    assert row["mean ± sd"] == report.plus_minus(s.mean, s.sd)
    assert row["study (mean ± sd)"] == "0.5 ± 0.01"  # validation/study.toml
    verdicts = next(t for t in _blocks(built, report.Table) if t.title == "Verdict per claim").frame
    assert len(verdicts) == 4
    util = verdicts[verdicts["claim"].str.startswith("robot utilisation")].iloc[0]
    assert util["verdict"] == "confirmed"  # 60 % vs 50 % active cycles in the synthetic episodes


def test_worst_rounds_are_the_lowest_ratios(built, results_dir):
    from fatigue_auction.validation.campaign.results import read_table

    rounds = read_table(results_dir, "rounds", columns=["cycle", "ratio"])
    worst = next(t for t in _blocks(built, report.Table) if t.title == "Worst rounds").frame
    expected = np.sort(rounds["ratio"].dropna().to_numpy())[: report.WORST_ROUNDS]
    assert [report.fmt(x) for x in expected] == worst["ratio"].tolist()


def test_worst_rounds_exported_as_cats(built, results_dir, tmp_path):
    cats = pytest.importorskip("fatigue_auction.allocators.cats")
    worst = next(t for t in _blocks(built, report.Table) if t.title == "Worst rounds").frame
    assert len(built.attachments) == len(worst)
    path = report.write_markdown(built, tmp_path / "r.md")
    row = worst.iloc[0]
    inst = cats.read_cats(path.parent / "r_files" / row["file"])
    from fatigue_auction.validation.campaign.results import read_table

    rounds = read_table(results_dir, "rounds")
    logged = rounds[
        (rounds["method"] == row["method"])
        & (rounds["episode"] == int(row["episode"]))
        & (rounds["cycle"] == int(row["cycle"]))
    ].iloc[0]
    np.testing.assert_allclose(inst.values, logged["bid_values"])
    np.testing.assert_array_equal(inst.bid_tasks, logged["bid_tasks"])
    assert inst.n_tasks == logged["n_tasks"]


def test_the_results_directory_is_named_not_located(built, results_dir, tmp_path):
    intro = built.sections[0].blocks[0].text
    assert intro.startswith(f"Results directory `{results_dir.name}`. Finished episodes per method: ")
    page = report.write_html(built, tmp_path / "report.html").read_text()
    assert str(results_dir.resolve().parent) not in page  # the machine's path stays out of the report


def test_html_is_self_contained_and_markdown_has_its_figures(built, tmp_path):
    page = report.write_html(built, tmp_path / "report.html").read_text()
    embedded = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert len(embedded) == len(_blocks(built, report.Image))
    assert base64.b64decode(embedded[0]).startswith(b"\x89PNG")
    assert "src='http" not in page and "<script" not in page
    md = report.write_markdown(built, tmp_path / "report.md")
    text = md.read_text()
    for image in _blocks(built, report.Image):
        assert f"(report_files/{image.name}.png)" in text
        assert (tmp_path / "report_files" / f"{image.name}.png").read_bytes() == image.png
    for table in _blocks(built, report.Table):
        assert f"**{table.title}**" in text
    assert "p < 0.001" not in text and "p < 0.001" not in page


def test_missing_and_corrupt_files_are_named_and_the_rest_used(results_dir, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(results_dir, broken)
    corrupt = table_path(broken, "cycles", ("paper", 1))
    corrupt.write_bytes(b"PAR1 this is not parquet")
    missing = table_path(broken, "rounds", ("los", 2))
    missing.unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = report.build_report(broken)
    problems = rep.section("Missing or corrupt episode files")
    listed = "\n".join(b.text for b in problems.blocks if isinstance(b, report.Code))
    assert str(corrupt) in listed and str(missing) in listed
    assert "Finished episodes per method: baseline: 4, paper: 4, los: 4" in rep.sections[0].blocks[0].text
    status = next(t for t in _blocks(rep, report.Table) if t.title == "Rounds by oracle status").frame
    los_rounds = sum(int(r) for m, r in zip(status["method"], status["rounds"], strict=True) if m == "los")
    assert los_rounds == (EPISODES - 1) * (CYCLES // 10)  # the other three los episodes are all there


def test_absent_columns_are_reported_not_fatal(tmp_path):
    out = tmp_path / "thin"
    specs = [EpisodeSpec(m, e, e) for m in ("baseline", "paper") for e in range(3)]
    with ResultsWriter(out) as writer:
        writer.write_manifest(Manifest(), specs)
        for spec in specs:
            full = _episode(spec.method, spec.episode)
            cycles = full.tables["cycles"].drop_columns(["robot_active"])
            summary = {k: v for k, v in full.summary.items() if k != "products_per_hour"}
            writer.write_episode(spec, EpisodeOutput({"cycles": cycles}, summary))
        writer.write_episodes()
    rep = report.build_report(out)
    note = rep.section("Absent data").blocks[0].text
    for part in (
        "column `cycles.robot_active`",
        "column `episodes.products_per_hour`",
        "table `rounds`",
        "table `decisions`",
        "table `round_timings`",
    ):
        assert part in note
    names = {i.name for i in _blocks(rep, report.Image)}
    assert "utilisation_over_cycles" not in names and "fatigue_over_cycles" in names


def test_cell_snapshots_take_a_renderer(tmp_path):
    calls = []

    def render(role, semaphore, width, height):
        calls.append((role, semaphore))
        img = np.zeros((height, width, 3), np.uint8)
        img[..., semaphore] = 200
        return img

    section = report.cell_snapshots(render, semaphore={"packaging": 2}, width=64, height=48)
    assert [c[0] for c in calls] == list(report.ROLES)
    assert dict(calls)["packaging"] == 2 and dict(calls)["tray_loading"] == 0
    assert len(section.blocks) == 6 and "red" in section.blocks[-1].caption
    with pytest.raises(ValueError, match="material_delivery"):
        report.cell_snapshots(lambda *a: np.zeros((4, 4)), width=4, height=4)


def test_report_command(results_dir, tmp_path, capsys):
    html_path, md_path = tmp_path / "out.html", tmp_path / "out.md"
    code = main(["report", str(results_dir), "--out", str(html_path), "--markdown", str(md_path)])
    assert code == 0
    assert html_path.read_text().startswith("<!DOCTYPE html>")
    assert md_path.read_text().startswith("# fatigue-auction report")
    assert str(html_path) in capsys.readouterr().out
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "no manifest" in capsys.readouterr().err


def test_the_manifest_command_names_no_folder_of_the_machine():
    from fatigue_auction.validation.analysis.report import portable_command

    recorded = [
        "/root/.venv/bin/fatigue-auction",
        "run",
        "--episodes",
        "3",
        "--out",
        "/work/x/study",
        "--fatigue-fmu=/home/u/models/my.fmu",
        "scenarios/shift.toml",
    ]
    assert portable_command(recorded) == (
        "fatigue-auction run --episodes 3 --out study --fatigue-fmu=my.fmu scenarios/shift.toml"
    )


def test_a_campaign_without_the_oracle_says_so_instead_of_empty_tables():
    rounds = pd.DataFrame(
        {
            "method": ["paper"] * 3,
            "episode": [0] * 3,
            "cycle": [1, 2, 3],
            "welfare": [1.0] * 3,
            "optimum": [math.nan] * 3,
            "ratio": [math.nan] * 3,
            "lp_bound": [math.nan] * 3,
            "status": ["unchecked"] * 3,
        }
    )
    section = report.optimality_section(None, rounds, None)
    titles = [b.title for b in section.blocks if isinstance(b, report.Table)]
    assert titles == ["Rounds by oracle status"]
    assert any("`--oracle off`" in b.text for b in section.blocks if isinstance(b, report.Text))
    # One checked round brings the tables back (without cycles: no worst rounds to read from a results folder).
    rounds.loc[0, ["optimum", "ratio", "lp_bound"]] = [1.0, 1.0, 1.1]
    section = report.optimality_section(None, rounds.drop(columns="cycle"), None)
    titles = [b.title for b in section.blocks if isinstance(b, report.Table)]
    assert "Welfare / optimum per round" in titles


# --- mean ± spread, one formatter for the terminal, the campaign report and the experiment report -------------


@pytest.mark.parametrize(
    ("mean", "spread", "printed"),
    [
        (43.2, 7.290014651212246e-15, "43.2 ± 0"),  # the sd of 20 equal values of 43.2, as float sums give it
        (52.43, 4e-3, "52.43 ± 0"),  # below half of 0.01, the mean's last digit: not shown at this precision
        (52.43, 6e-3, "52.43 ± 0.01"),
        (0.2486, 0.006277, "0.2486 ± 0.0063"),
        (219.6, 32.24, "219.6 ± 32.2"),
        (0.196, 3.894e-4, "0.196 ± 0.0004"),
        (300.0, 7.0, "300 ± 7"),
        (1.5e6, 2.0e4, "1.500e+06 ± 2e+04"),
        (0.0, 0.25, "0 ± 0.25"),  # no digit of the mean to round to
        (2.0, math.nan, "2"),  # one episode: no spread
        (math.nan, 1.0, "–"),
    ],
)
def test_plus_minus_gives_the_spread_to_the_means_precision(mean, spread, printed):
    assert report.plus_minus(mean, spread) == printed


def _terminal_episodes(n: int, **columns: list[float]) -> pd.DataFrame:
    """Episode summaries of ``paper`` with every column the terminal table reads (1.0 unless given)."""
    from fatigue_auction.validation.analysis.study import CLAIMS

    keys = [k for k, _, _ in CLAIMS] + [
        "tasks_per_hour",
        "tasks_per_hour_steady",
        "products_per_hour",
        "products_per_hour_steady",
        "separation_compliance_pct",
    ]
    return pd.DataFrame({"method": ["paper"] * n, **{k: [1.0] * n for k in keys}, **columns})


def test_a_metric_with_no_spread_prints_plus_minus_zero_everywhere():
    from fatigue_auction.validation.analysis.experiment_report import _plus_minus
    from fatigue_auction.validation.analysis.stats import describe
    from fatigue_auction.validation.cli.cmd_run import summary_table

    values = [43.2] * 20
    d = describe(values)
    assert 0 < d.sd < 1e-13  # the noise this is about
    episodes = _terminal_episodes(20, products_per_hour=values)
    (row,) = [line for line in summary_table(episodes).splitlines() if line.startswith("products/h (whole")]
    assert row.split("  ")[-1].strip() == "43.2 ± 0"
    assert _plus_minus(d.mean, d.ci_low, d.ci_high) == "43.2 ± 0"  # the experiment report's mean ± 95 % CI


# --- a metric shown once when it equals another by construction -------------------------------------------------


def _rates_campaign(out, scenario: str):
    """A campaign of ``scenario``'s manifest whose episodes complete as many products as tasks (as every episode
    of the shift scenario does) and enough of both."""
    from fatigue_auction.twin.scenario import load_scenario

    specs = [EpisodeSpec(m, e, e) for m in ("baseline", "paper") for e in range(3)]
    with ResultsWriter(out) as writer:
        writer.write_manifest(Manifest(scenario=load_scenario(scenario).data), specs)
        for spec in specs:
            full = _episode(spec.method, spec.episode)
            rates = dict.fromkeys(("tasks_per_hour", "products_per_hour"), 300.0 + 10 * spec.episode)
            counts = dict.fromkeys(("tasks_done", "products_done", "tasks_done_steady", "products_done_steady"), 30)
            writer.write_episode(spec, EpisodeOutput(full.tables, {**full.summary, **rates, **counts}))
        writer.write_episodes()
    return out


@pytest.mark.slow
def test_the_shift_report_shows_products_per_hour_once_and_says_why(tmp_path):
    rep = report.build_report(_rates_campaign(tmp_path / "shift", "shift"))
    table_2 = rep.section("Table 2: the study's claims")
    per_method = next(b for b in table_2.blocks if isinstance(b, report.Table) and b.title == "Per method").frame
    assert not any("products/h" in m for m in per_method["metric"])
    assert any("tasks/h, whole episode" in m for m in per_method["metric"])
    texts = [b.text for b in table_2.blocks if isinstance(b, report.Text)]
    assert any("every product is one task" in t and "`products_per_hour` = `tasks_per_hour`" in t for t in texts), texts
    statistics = rep.section("Statistics")
    anova = next(b for b in statistics.blocks if isinstance(b, report.Table) and b.title == "One-way ANOVA").frame
    assert "tasks_per_hour" in set(anova["metric"]) and not any(m.startswith("products") for m in anova["metric"])
    # The study's scenario (products at a takt, six task types each): both are shown.
    rep = report.build_report(_rates_campaign(tmp_path / "paper", "paper"))
    per_method = next(
        b for b in rep.section("Table 2: the study's claims").blocks if getattr(b, "title", "") == "Per method"
    ).frame
    assert any("products/h" in m for m in per_method["metric"])


def test_the_terminal_table_shows_products_per_hour_once_in_the_shift_scenario():
    from fatigue_auction.twin.scenario import load_scenario
    from fatigue_auction.validation.analysis.metrics import same_by_construction
    from fatigue_auction.validation.cli.cmd_run import summary_table

    episodes = _terminal_episodes(3, **{k: [300.0, 310.0, 320.0] for k in ("tasks_per_hour", "products_per_hour")})
    shift = summary_table(episodes, same_by_construction(load_scenario("shift").data))
    assert "tasks/h (whole episode)" in shift and "products/h" not in shift.split("\n\n")[0]
    assert "every product is one task" in shift.split("\n\n")[1]
    paper = summary_table(episodes, same_by_construction(load_scenario("paper").data))
    assert "products/h (whole episode)" in paper and "every product is one task" not in paper
