"""Thesis chapter 6 beside book chapter 6: the tables, records and rules of the pose-selection chapter.

The studies are :mod:`linkcal.thesis.pose_study`'s and :mod:`linkcal.thesis.planar`'s; this module
puts their results beside the thesis's Tables 6.1-6.24, records them for the scorecard
(:class:`~linkcal.book.scorecard.ChapterResults`) under the rules below, each with its reason, and
formats them for the reader: :func:`beside_table` for the experimental tables,
:func:`ratio_table` for the pool-independent ratios, :func:`pose_numbers_table` for the selected
poses, :func:`twin_tables` for the known-truth comparison, :class:`PlanarComparison` for the planar
simulation's Tables 6.17-6.24 and :func:`speed_table` for the benchmarks.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from linkcal.book.scorecard import Rule, stricter_rules
from linkcal.book.tables import book_table, with_error
from linkcal.selection.criteria import CRITERIA
from linkcal.thesis import planar
from linkcal.thesis.models import (
    RATIO_COLUMNS,
    load_thesis_table,
    pool_ratios,
    thesis_pool_ratios,
    thesis_table_caption,
)

__all__ = ["SYNTHETIC", "CRITERIA_RULE", "RMS_RULE", "ROTATION_RULE", "ROTATED", "RMS_RULES",
           "SPREAD_RULE", "SPREAD_RULES", "TIME_RULE", "POSES_RULE", "RATIO_RULE", "EXHAUSTIVE_RULES",
           "ELIMINATION_100_RULES", "PLANAR_RULE", "EXACT_FIT", "SHARED_POOLS", "SOLVER",
           "CASE_3_FINAL", "thesis_table", "caption", "beside", "keyed", "beside_table",
           "pose_numbers", "pose_numbers_table", "ratio_table", "twin_tables", "PlanarComparison",
           "shown", "speed_table", "agreement_summary", "initial_rms_definitions"]

SYNTHETIC = "synthetic campaign: the twin's poses and errors are not the thesis's measurements"
CRITERIA_RULE = Rule.relative(0.25, reason=SYNTHETIC + "; the twin's pool criteria are of the "
                              "thesis's size, but O4, the product of O2 and O3, compounds their "
                              "excess of 15 to 20 % into a third or more; the spread and extremes "
                              "of ten random subsets depend on how unevenly a pool's poses share "
                              "its weakest direction, and a standard deviation of ten draws is "
                              "itself uncertain by about a quarter")
RMS_RULE = Rule.relative(0.25, reason=SYNTHETIC + "; the thesis's random subsets of 50 of 100 "
                         "scatter more than the twin's, so their extremes reach further")
ROTATION_RULE = Rule.relative(0.25, reason=SYNTHETIC + "; the twin's rotation errors after "
                              "calibration are of the thesis's size (its link-compliance "
                              "hypothesis is sized on Table 7.1), but their spread over subsets "
                              "is not the thesis's (several times narrower for 50 of 100), so "
                              "standard deviations and single subsets (the best, the worst, one "
                              "criterion's) differ more")
ROTATED = ("rotation_rms_final_deg", "rotation_rms_verification_deg")
RMS_RULES = {column: ROTATION_RULE for column in ROTATED}
SPREAD_RULE = Rule.relative(0.25, reason=SYNTHETIC + "; a standard deviation of ten random "
                            "subsets of another pool, itself uncertain by about a quarter; the "
                            "thesis's subsets of 50 of 100 scatter several times more than the "
                            "twin's, for a reason not known")
TIME_RULE = Rule.not_comparable(reason="a 2009 MATLAB run on another computer against "
                                "vectorised numpy here; the speed comparison is in the "
                                "chapter's Speed section")
POSES_RULE = Rule.not_comparable(
    reason="pose numbers index the twin's pool of poses, not the thesis's")
RATIO_RULE = Rule.relative(0.25, reason=SYNTHETIC + "; a ratio within the twin's own pool, whose "
                           "random subsets and searches need not behave as those of the thesis's "
                           "pool")
#: column rules of Table 6.5 (the exhaustive search of 15 of 20)
EXHAUSTIVE_RULES = {
    "initial_value": Rule.relative(0.25, reason=SYNTHETIC + "; the first subset in order, poses 1 "
                                   "to 15, is an arbitrary subset, and the twin's is a weak one"),
    "computation_time_hours": Rule.not_comparable(
        reason="the thesis ran one search per criterion in 2009 MATLAB on another computer; here "
               "one vectorised pass serves all five criteria (its time is given for each)")}
#: record options of Table 6.11 (the elimination search of 50 of 100)
ELIMINATION_100_RULES = {
    "column_rules": {"computation_time_hours": TIME_RULE},
    "cell_rules": {("O5", "initial_value"): Rule.relative(
        0.25, reason="the thesis prints 4.008E-04, a misprint of the 4.008E-02 of its Table 6.10")}}

PLANAR = ("planar simulation of the thesis's arm and noise; about one cell in twenty lies beyond "
          "|z| = 2 by chance")
PLANAR_RULE = Rule.monte_carlo(2.0, reason=PLANAR)
EXACT_FIT = Rule.absolute(1e-3, reason="two poses fit four parameters exactly, so the final RMS "
                          "is zero up to the solver's tolerance; below 1e-3 link units, a "
                          "hundredth of the noise, counts as zero")
SHARED_POOLS = Rule.monte_carlo(2.0, reason="the thesis's criteria of its pools of 20 and 40 are "
                                "all a few per cent below ours; the five criteria share the "
                                "thesis's 20 pools, so one low draw lowers them all")
SOLVER = Rule.monte_carlo(2.0, reason="case 1, the criteria's two poses: the thesis's "
                          "calibrations of the selected pairs are worse than ours, O3's much "
                          "worse; we attribute it to its solver landing on distant exact "
                          "solutions of four equations in four unknowns")
CASE_3_FINAL = Rule.monte_carlo(2.0, reason="the elimination search's final values of case 3 are "
                                "slightly above the thesis's, many standard errors as its optimum "
                                "hardly varies between pools; no explanation known")


def thesis_table(n: int) -> pd.DataFrame:
    """Thesis Table 6.n as transcribed in ``data/thesis``."""
    return load_thesis_table(f"table_6_{n}")


def caption(n: int, text: str = "") -> str:
    """The thesis's caption of Table 6.n followed by ``text``."""
    return thesis_table_caption(f"table_6_{n}") + " " + text


SPREAD_RULES = {("std_dev", column): SPREAD_RULE for column in thesis_table(8).columns[1:]
                if column not in ROTATED}


def beside(thesis: pd.DataFrame, here: pd.DataFrame, key: str) -> pd.DataFrame:
    """Rows of the thesis and of this book interleaved (in ``here``'s order), with a 'source'
    column; both frames indexed by the thesis's key, ``key`` its column name."""
    rows = []
    for label in here.index:
        rows.append({key: label, "source": "thesis", **thesis.loc[label].to_dict()})
        rows.append({key: label, "source": "here", **here.loc[label].to_dict()})
    return pd.DataFrame(rows)


def keyed(frame: pd.DataFrame, key: str) -> pd.DataFrame:
    """A frame indexed by the thesis's key (criterion, row) in the thesis's layout, the key a
    column."""
    return frame.rename_axis(key).reset_index()


def beside_table(results, n: int, here: pd.DataFrame, key: str, rule: Rule, text: str, label: str,
                 floatfmt: str = ".4g", **options):
    """Record ``here`` (indexed by ``key``) as thesis Table 6.n under ``rule`` (``options`` go to
    :meth:`~linkcal.book.scorecard.ChapterResults.record`) and show it beside the thesis's rows."""
    results.record(f"table_6_{n}", keyed(here, key), key, rule, **options)
    return book_table(beside(thesis_table(n).set_index(key), here, key), caption(n, text), label,
                      floatfmt=floatfmt)


def pose_numbers(poses) -> str:
    """0-based pose indices as the thesis prints them: 1-based, separated by spaces."""
    return " ".join(str(int(p) + 1) for p in poses)


def pose_numbers_table(results, n: int, poses: dict, note: str, text: str, label: str):
    """Thesis Tables 6.6 and 6.7: the poses not selected, per criterion (``{criterion: indices}``,
    0-based), beside the thesis's; recorded as not comparable (another pool's pose numbers)."""
    frame = pd.DataFrame({
        "criterion": list(CRITERIA),
        "thesis": thesis_table(n).set_index("criterion")["poses_not_selected"].values,
        "here": [pose_numbers(poses[c]) for c in CRITERIA]})
    results.record(f"table_6_{n}",
                   frame[["criterion", "here"]].rename(columns={"here": "poses_not_selected"}),
                   "criterion", POSES_RULE, note=note)
    return book_table(frame, caption(n, text), label)


def ratio_table(results, trials: int):
    """The ratios of Tables 6.1-6.13 that do not depend on the pool
    (:func:`~linkcal.thesis.models.pool_ratios` of the tables recorded so far), recorded as
    ``ratios_6`` within 25 % and within two standard errors of the difference, whichever is
    narrower, and shown beside the thesis's."""
    key = ["criterion", "pool"]
    twin_ratios, twin_errors = pool_ratios(results.recorded, trials)
    thesis_ratios, thesis_errors = thesis_pool_ratios()
    # the standard deviation of each difference: the book's draws and the thesis's are independent
    difference_error = np.hypot(twin_errors.set_index(key),
                                thesis_errors.set_index(key)).reset_index()
    results.record("ratios_6", twin_ratios, key, RATIO_RULE, error=difference_error,
                   cell_rules=stricter_rules(thesis_ratios, difference_error, key, 0.25, 2.0,
                                             RATIO_RULE.reason))

    def labelled(frame):
        label = frame["criterion"] + ", pool " + frame["pool"].astype(str)
        return frame.drop(columns=key).set_index(label)

    table = beside(labelled(thesis_ratios), labelled(twin_ratios), "criterion, pool")
    columns = list(RATIO_COLUMNS)
    table[columns] = table[columns].map(lambda v: "–" if pd.isna(v) else f"{v:.3f}")
    table.columns = [c.replace("random10", "random 10").replace("random100", "random 100")
                     .replace("_over_", " / ") for c in table.columns]
    return book_table(table, "Ratios of thesis Tables 6.1 to 6.13, thesis beside this book: random "
                      "subsets over their pool, and each search over the random subsets' "
                      "average.", "tab-6-ratios", floatfmt=".3f")


def twin_tables(comparison: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The known-truth comparison (:func:`~linkcal.thesis.pose_study.twin_comparison`) for display:
    one row per keep and method with each quantity's mean ± standard error and, for the criteria,
    the paired difference from random ± its error (columns "…, vs random"); and the gains, the
    change in per cent of random's and its z, per keep and method, a column per quantity."""
    rows = {}
    for item in comparison.itertuples(index=False):
        row = rows.setdefault((item.keep, item.method), {"keep": item.keep, "method": item.method})
        row[item.quantity] = with_error(item.mean, item.error, 3)
        if item.method != "random":
            row[item.quantity + ", vs random"] = with_error(item.difference, item.difference_error,
                                                            2)
    criteria = comparison[comparison["method"] != "random"].assign(
        quantity=lambda f: f["quantity"].str.split(" (", regex=False).str[0])
    gains = criteria.pivot_table(index=["keep", "method"], columns="quantity",
                                 values=["change (%)", "z"], sort=False)
    return pd.DataFrame(list(rows.values())).fillna(""), gains


def shown(frame: pd.DataFrame) -> pd.DataFrame:
    """A planar comparison for display: relative difference and z with one decimal and a sign,
    "–" where there is none."""
    out = frame.copy()
    out["difference (%)"] = [("–" if np.isnan(v) else f"{v:+.1f}") for v in frame["difference (%)"]]
    out["z"] = [("–" if np.isnan(v) else f"{v:+.1f}") for v in frame["z"]]
    return out


#: the parameter-error quantities of the planar study and their columns in thesis Tables 6.21, 6.22
PARAMETER_KEYS = {"length_error": "average_length_parameter_error_mm",
                  "rotation_error": "average_rotation_parameter_error_deg",
                  "parameter_error": "average_parameter_error"}
RMS_KEYS = ("initial_rms", "final_rms", "verification_rms")
LINK_UNITS = "link units (the thesis labels them mm); RMS over the x and y components"
LINK_UNITS_RADIANS = "link units and radians (the thesis labels them mm and deg)"


class PlanarComparison:
    """The planar study (``{case: PlanarCaseResult}`` of
    :func:`~linkcal.thesis.planar.simulate_study` on ``cases``) beside thesis Tables 6.17-6.24.

    Each table method records the table in ``results`` and returns its comparison frame: per
    cell the thesis's value, ours ± standard error, the relative difference in per cent and
    ``z = (here − thesis) / s`` with ``s`` the standard deviation of the difference
    (:func:`~linkcal.thesis.planar.difference_error`, our standard error scaled to the thesis's
    ``thesis_cases`` pools added in quadrature); :func:`shown` formats it.
    """

    def __init__(self, study: dict, cases: dict, thesis_cases: dict, results):
        self.study, self.cases, self.results = study, cases, results
        self.thesis_pools = {n: c.repeats for n, c in thesis_cases.items()}

    def difference_error(self, error: float, n: int) -> float:
        """Standard deviation of here − thesis in case n."""
        return planar.difference_error(error, self.cases[n].repeats, self.thesis_pools[n])

    def compared(self, thesis_value, mean, error, n, exact_fit=False) -> dict:
        """Thesis value, ours ± standard error, relative difference and z (none for an exact
        fit's RMS)."""
        difference, z = (np.nan, np.nan) if exact_fit else planar.thesis_difference(
            thesis_value, mean, error, self.cases[n].repeats, self.thesis_pools[n])
        return {"thesis": thesis_value, "here": with_error(mean, error),
                "difference (%)": difference, "z": z}

    def record(self, table: str, key, cells: dict, rule: Rule, **options) -> None:
        """Record planar thesis table ``table`` from ``{(row key, thesis column): (mean, standard
        error, case)}``; the error of each cell is the standard deviation of here − thesis that
        :meth:`compared` uses."""
        key = [key] if isinstance(key, str) else list(key)
        values, errors = {}, {}
        for (row, column), (mean, error, n) in cells.items():
            values.setdefault(row, {})[column] = mean
            errors.setdefault(row, {})[column] = self.difference_error(error, n)

        def frame(by_row):
            return pd.DataFrame([{**dict(zip(key, row if isinstance(row, tuple) else (row,))),
                                  **columns}
                                 for row, columns in by_row.items()])

        self.results.record(table, frame(values), key, rule, error=frame(errors), **options)

    def criteria_of_random_subsets(self) -> pd.DataFrame:
        """Thesis Table 6.17: the criteria of the random subsets."""
        study = self.study
        t617 = thesis_table(17).set_index("criterion")
        rows = [{"criterion": c, "case": n,
                 **self.compared(t617.loc[c, f"case_{n}"], *study[n].baseline_mean(c), n)}
                for c in CRITERIA for n in study]
        self.record("table_6_17", "criterion", {(c, f"case_{n}"): (*study[n].baseline_mean(c), n)
                                                for c in CRITERIA for n in study}, PLANAR_RULE,
                    column_rules={"case_3": SHARED_POOLS, "case_4": SHARED_POOLS})
        return pd.DataFrame(rows)

    def criteria_of_pools_and_selections(self) -> pd.DataFrame:
        """Thesis Table 6.18: the criteria of the pools ("initial") and of the elimination
        search's subsets ("final")."""
        study = self.study
        t618 = thesis_table(18).set_index(["criterion", "stage"])
        rows = []
        for c in CRITERIA:
            for n, result in study.items():
                rows.append({"criterion": c, "stage": "initial", "case": n,
                             **self.compared(t618.loc[(c, "initial"), f"case_{n}"],
                                             *result.pool_mean(c), n)})
                rows.append({"criterion": c, "stage": "final", "case": n,
                             **self.compared(t618.loc[(c, "final"), f"case_{n}"],
                                             *result.selected_mean(c, "criterion"), n)})
        cells = {}
        for c in CRITERIA:
            for n, result in study.items():
                cells[(c, "initial"), f"case_{n}"] = (*result.pool_mean(c), n)
                cells[(c, "final"), f"case_{n}"] = (*result.selected_mean(c, "criterion"), n)
        self.record("table_6_18", ["criterion", "stage"], cells, PLANAR_RULE,
                    cell_rules={**{((c, "final"), "case_3"): CASE_3_FINAL for c in CRITERIA},
                                **{((c, "initial"), f"case_{n}"): SHARED_POOLS
                                   for c in CRITERIA for n in (3, 4)}})
        return pd.DataFrame(rows)

    def baseline_rms(self) -> pd.DataFrame:
        """Thesis Table 6.19: the random subsets' initial, final and verification RMS."""
        study = self.study
        t619 = thesis_table(19).set_index("case")
        rows = []
        for n, result in study.items():
            for key in RMS_KEYS:
                rows.append({"case": n, "quantity": key,
                             **self.compared(t619.loc[n, f"{key}_mm"], *result.baseline_mean(key), n,
                                             exact_fit=(n == 1 and key == "final_rms"))})
        self.record("table_6_19", "case",
                    {(n, f"{key}_mm"): (*result.baseline_mean(key), n)
                     for n, result in study.items() for key in RMS_KEYS}, PLANAR_RULE,
                    cell_rules={(1, "final_rms_mm"): EXACT_FIT}, note=LINK_UNITS)
        return pd.DataFrame(rows)

    def selected_rms(self) -> pd.DataFrame:
        """Thesis Table 6.20: the RMS values of the criteria's subsets."""
        study = self.study
        t620 = thesis_table(20).set_index(["criterion", "case"])
        rows = [{"criterion": c, "case": n, "quantity": key,
                 **self.compared(t620.loc[(c, n), f"{key}_mm"], *study[n].selected_mean(c, key), n,
                                 exact_fit=(n == 1 and key == "final_rms"))}
                for c in CRITERIA for n in study for key in RMS_KEYS]
        self.record("table_6_20", ["criterion", "case"],
                    {((c, n), f"{key}_mm"): (*study[n].selected_mean(c, key), n)
                     for c in CRITERIA for n in study for key in RMS_KEYS}, PLANAR_RULE,
                    cell_rules={**{((c, 1), "final_rms_mm"): EXACT_FIT for c in CRITERIA},
                                **{((c, 1), "verification_rms_mm"): SOLVER for c in CRITERIA}},
                    note=LINK_UNITS)
        return pd.DataFrame(rows)

    def baseline_parameters(self) -> pd.DataFrame:
        """Thesis Table 6.21: the random subsets' parameter errors."""
        study = self.study
        t621 = thesis_table(21).set_index("case")
        rows = [{"case": n, "quantity": key,
                 **self.compared(t621.loc[n, column], *study[n].baseline_mean(key), n)}
                for n in study for key, column in PARAMETER_KEYS.items()]
        self.record("table_6_21", "case", {(n, column): (*study[n].baseline_mean(key), n)
                                           for n in study
                                           for key, column in PARAMETER_KEYS.items()},
                    PLANAR_RULE, note=LINK_UNITS_RADIANS)
        return pd.DataFrame(rows)

    def selected_parameters(self) -> pd.DataFrame:
        """Thesis Table 6.22: the parameter errors of the criteria's subsets."""
        study = self.study
        t622 = thesis_table(22).set_index(["criterion", "case"])
        rows = [{"criterion": c, "case": n, "quantity": key,
                 **self.compared(t622.loc[(c, n), column], *study[n].selected_mean(c, key), n)}
                for c in CRITERIA for n in study for key, column in PARAMETER_KEYS.items()]
        self.record("table_6_22", ["criterion", "case"],
                    {((c, n), column): (*study[n].selected_mean(c, key), n)
                     for c in CRITERIA for n in study
                     for key, column in PARAMETER_KEYS.items()}, PLANAR_RULE,
                    cell_rules={((c, 1), column): SOLVER
                                for c in CRITERIA for column in PARAMETER_KEYS.values()},
                    note=LINK_UNITS_RADIANS)
        return pd.DataFrame(rows)

    def _record_percentages(self, number: int, key: str) -> None:
        study = self.study
        cells = {("Baseline", f"case_{n}_pct"): (0.0, np.nan, n) for n in study}
        cells["Baseline", "average_pct"] = (0.0, np.nan, 1)
        for c in CRITERIA:
            for n, result in study.items():
                cells[c, f"case_{n}_pct"] = (*result.percentage_change(c, key), n)
            cells[c, "average_pct"] = (
                np.mean([study[n].percentage_change(c, key)[0] for n in study]), np.nan, 1)
        zero = Rule.exact(reason="the baseline's change from itself is 0 by definition")
        o3 = thesis_table(number).set_index("criterion").loc["O3"]
        self.record(
            f"table_6_{number}", "criterion", cells, PLANAR_RULE,
            column_rules={"average_pct": Rule.not_comparable(
                reason="the thesis's average is not the mean of its four cases (O3: mean "
                       f"{o3[[f'case_{n}_pct' for n in study]].mean():.1f}, "
                       f"printed {o3['average_pct']:.1f}) "
                       "and it does not say how it averaged; ours is the mean of our four "
                       "cases")},
            cell_rules={**{("Baseline", column): zero
                           for column in (*(f"case_{n}_pct" for n in study), "average_pct")},
                        **{(c, "case_1_pct"): SOLVER for c in CRITERIA}},
            note="100 (baseline - criterion) / baseline, positive = better than random poses")

    def percentages(self, number: int, key: str) -> pd.DataFrame:
        """Thesis Tables 6.23 (``key`` ``verification_rms``) and 6.24 (``parameter_error``): the
        criteria's percentage change from random poses per case, thesis beside here (± the
        standard error of the paired ratio), and the average of the four cases."""
        self._record_percentages(number, key)
        thesis = thesis_table(number).set_index("criterion")
        rows = []
        for c in CRITERIA:
            row = {"criterion": c}
            for n, result in self.study.items():
                value, error = result.percentage_change(c, key)
                row[f"case {n}, thesis"] = thesis.loc[c, f"case_{n}_pct"]
                row[f"case {n}, here"] = with_error(value, error, 3)
            row["average, thesis"] = thesis.loc[c, "average_pct"]
            row["average of the four, here"] = np.mean([self.study[n].percentage_change(c, key)[0]
                                                        for n in self.study])
            rows.append(row)
        return pd.DataFrame(rows)


def agreement_summary(tables: dict) -> list[str]:
    """One line per planar comparison (``{"6.17": frame, ...}``): the share of cells within two
    and three standard errors (and within three without case 1), the median relative difference
    and the largest |z| with its cell."""
    lines = []
    for name, table in tables.items():
        kept = table.dropna(subset=["z"])
        z, difference = kept["z"].abs(), kept["difference (%)"].abs()
        label_columns = [k for k in kept.columns
                         if k not in ("thesis", "here", "difference (%)", "z")]
        worst = kept.loc[z.idxmax()]
        without_case_1 = kept[kept["case"] != 1]["z"].abs()
        lines.append(f"Table {name}: {np.mean(z < 2):.0%} of {len(z)} within 2 standard errors, "
                     f"{np.mean(z < 3):.0%} within 3 ({np.mean(without_case_1 < 3):.0%} without "
                     f"case 1); median difference {difference.median():.1f}%; largest |z| "
                     f"{z.max():.0f} ({', '.join(f'{k} {worst[k]}' for k in label_columns)})")
    return lines


def speed_table(records, quick: bool):
    """The benchmarks (:func:`~linkcal.book.bench.pose_selection_benchmarks`) beside the naive
    in-run baseline and the thesis's times, with the speed-ups."""

    def cell(value, text):
        return "–" if not value else text.format(value)

    speed = pd.DataFrame([{"benchmark": r.name, "seconds": f"{r.seconds:.3g}",
                           "naive baseline (s)": cell(r.baseline_seconds, "{:.3g}"),
                           "thesis (s)": cell(r.thesis_seconds, "{:,.0f}"),
                           "× faster than naive": cell(r.baseline_seconds
                                                       and r.baseline_seconds / r.seconds,
                                                       "{:,.0f}"),
                           "× faster than thesis": cell(r.thesis_seconds
                                                        and r.thesis_seconds / r.seconds,
                                                        "{:,.0f}")}
                          for r in records])
    return book_table(speed, "Computation times on this machine (best of several runs) beside the "
                      "naive in-run baseline and the thesis's reported times"
                      + (" (the naive baselines timed on a sample and scaled, as the parameter "
                         "quick_bench asks; make bench times them in full)." if quick else "."),
                      "tab-6-speed")


def initial_rms_definitions(study: dict) -> pd.DataFrame:
    """The planar baseline's initial RMS per case (``{case: PlanarCaseResult}``) under each RMS
    definition of :func:`~linkcal.thesis.planar.position_rms` (mean over the pools of each pool's
    mean ± standard error over the pools, here the pools' population deviation over √pools, as
    the chapter has printed it), beside thesis Table 6.19's "initial" column: the check of which
    RMS the thesis printed."""
    t619 = thesis_table(19).set_index("case")
    rows = []
    for n, result in study.items():
        row = {"case": n, "thesis": t619.loc[n, "initial_rms_mm"]}
        for definition, values in result.initial_rms_by_definition.items():
            per_pool = values.mean(axis=1)
            row[definition] = with_error(per_pool.mean(), per_pool.std() / np.sqrt(len(per_pool)))
        rows.append(row)
    return pd.DataFrame(rows)
