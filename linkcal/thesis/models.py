"""Where the project's data live, and loaders for them.

``data/models/model-N.yaml`` holds the thesis's four models and
``data/thesis/*.csv`` the thesis's reported tables (see ``data/README.md``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

from linkcal.errors import InputError
from linkcal.kinematics.chain import Chain
from linkcal.kinematics.chainfile import load_chain
from linkcal.measurement.logs import Recording

if TYPE_CHECKING:  # for annotations only: pandas is imported where it is used, so importing linkcal stays quick
    import pandas as pd

__all__ = ["DATA_DIR", "MODELS", "ENCODER_JOINTS", "COUNTS_PER_REVOLUTION", "model_path", "load_model",
           "thesis_recording", "load_thesis_table", "thesis_table_caption", "DERIVED_TABLES",
           "POOL_TABLES", "RATIO_COLUMNS", "pool_ratios", "thesis_pool_ratios"]

#: the repository's ``data/`` folder (the package is installed in editable mode)
DATA_DIR = Path(__file__).resolve().parents[2] / "data"
#: the thesis's four kinematic models (thesis Table 3.2)
MODELS = (1, 2, 3, 4)

#: the thesis robot's encoder-equipped joints, in the order of its logs and of the models' joint vector
ENCODER_JOINTS = ("J1", "J2", "J4", "J5")

#: counts per joint revolution of the thesis robot (thesis 5.1.1, eq. 5.1-5.4): encoder cycles per
#: revolution, four edges per cycle (quadrature) and the gear ratios between encoder and joint, as
#: restored in the book's appendix "Restoring Table 3.1"
COUNTS_PER_REVOLUTION = {
    "J1": 4 * 500 * 134 * 4,   # 500 ppr motor encoder, quadrature, 134:1 gearbox, 4:1 external gear
    "J2": 4 * 500 * 134 * 4,
    "J4": 4 * 1000 * 16 // 10,  # 1000 cycles, quadrature, 1.6:1 external gear
    "J5": 4 * 200 * 1,          # 200 cycles, quadrature, direct
}


def model_path(model: int) -> Path:
    """Path of thesis model ``model`` (1-4)."""
    if model not in MODELS:
        raise InputError(f"unknown model {model!r}; the thesis has models 1, 2, 3 and 4", "--model")
    return DATA_DIR / "models" / f"model-{model}.yaml"


def load_model(model: int) -> Chain:
    """One of the thesis's four models as a :class:`~linkcal.kinematics.chain.Chain`."""
    return load_chain(model_path(model))


def thesis_recording() -> Recording:
    """The recording settings of the thesis's lab: encoders at 100 Hz, the Polaris at 20 Hz,
    and the encoder gains of thesis eq. 5.1-5.4 for J1, J2, J4, J5.

    The default a caller passes (``load_set(..., default_recording=...)``) for a
    set of the thesis's robot that has no ``recording.yaml``; never for another robot.
    """
    return Recording(encoder_rate_hz=100.0, tracker_frame_rate_hz=20.0,
                     counts_per_revolution=dict(COUNTS_PER_REVOLUTION))


def load_thesis_table(name: str) -> "pd.DataFrame":
    """A table transcribed from the thesis, ``data/thesis/<name>.csv``, or a table derived from them.

    Lines starting with ``#`` hold the table number, caption and units. A name of
    :data:`DERIVED_TABLES` is computed from the transcribed tables, never typed
    (``ratios_6``: :func:`thesis_pool_ratios`).
    """
    if name in DERIVED_TABLES:
        return thesis_pool_ratios()[0]
    path = DATA_DIR / "thesis" / f"{name}.csv"
    if not path.exists():
        raise InputError("no such transcribed thesis table", str(path))
    import pandas as pd

    return pd.read_csv(path, comment="#")


def thesis_table_caption(name: str) -> str:
    """The caption of a transcribed thesis table for a book table, from its first ``#`` line.

    The book numbers its own tables, so the thesis's number moves into the
    text: ``Table 7.1: Experimental Calibration, Model 1.`` becomes
    ``Experimental Calibration, Model 1 (thesis Table 7.1).``
    """
    path = DATA_DIR / "thesis" / f"{name}.csv"
    with path.open(encoding="utf-8") as handle:
        for line in handle:
            if line.startswith("#"):
                text = line.lstrip("#").strip()
                numbered = re.match(r"Table (\d+\.\d+):\s*(.*?)\.?$", text)
                return f"{numbered.group(2)} (thesis Table {numbered.group(1)})." if numbered else text
    return name


#: tables computed from the transcribed ones, by name: what they hold
DERIVED_TABLES = {
    "ratios_6": "ratios of Tables 6.1 to 6.13: random subsets over their pool, each search over random subsets",
}
#: the thesis tables of each pool size (thesis 6.3.1, 6.3.2) that :func:`pool_ratios` reads; the pool of 100
#: has no exhaustive search (thesis 6.3.2: too costly, 1e29 subsets)
POOL_TABLES = {
    20: {"baseline": "table_6_1", "elimination": "table_6_2", "random_10": "table_6_3", "random_100": "table_6_4",
         "exhaustive": "table_6_5"},
    100: {"baseline": "table_6_10", "elimination": "table_6_11", "random_10": "table_6_12",
          "random_100": "table_6_13"},
}
#: the value columns of ``ratios_6``
RATIO_COLUMNS = ("random_over_pool", "elimination_over_random", "random10_over_random", "random100_over_random",
                 "exhaustive_over_random")
#: random subsets and random-search trials behind each statistic of Tables 6.1-6.13 (thesis 6.3.1: ten)
THESIS_TRIALS = 10


def pool_ratios(tables, trials: int) -> tuple["pd.DataFrame", "pd.DataFrame"]:
    """What the pose-selection tables say independently of the particular pool (thesis 6.3.1, 6.3.2).

    ``tables`` maps the names of :data:`POOL_TABLES` to frames in the layout of
    those thesis tables (a ``criterion`` column and the thesis's column names);
    ``trials`` is the number of random subsets and of random-search trials
    behind their averages. Per criterion and pool size: the share of the pool's
    criterion a random subset keeps (random average over the full pool), and
    the gain of each search over random subsets (the elimination's and the
    exhaustive search's final value, the random searches' averages, each over
    the random subsets' average).

    The pool's value is the full-set column of Tables 6.1 and 6.10. Tables 6.2
    and 6.11 repeat it as their initial value, except that 6.11 prints O5's as
    4.008E-04 where 6.10 prints 4.008E-02 (a misprint: the thesis's text says
    O5 fell from the full set to 3.444E-02); the ratios never read 6.11's initial
    value, so they rest on the consistent 4.008E-02.

    Returns the ratios and their standard errors (same layout: ``criterion``,
    ``pool``, :data:`RATIO_COLUMNS`). An error propagates the standard error of
    each average, its standard deviation over ``sqrt(trials)``, through the
    ratio (first order; the random subsets and the random searches are
    independent draws); pool values and the searches' final values are not
    random. A search a pool size lacks (exhaustive for 100) is NaN.
    """
    import numpy as np
    import pandas as pd

    root = np.sqrt(trials)
    values, errors = [], []
    for pool, names in POOL_TABLES.items():
        missing = [name for name in names.values() if name not in tables]
        if missing:
            raise ValueError(f"pool ratios need tables {', '.join(missing)}")
        frame = {kind: tables[name].set_index("criterion") for kind, name in names.items()}
        baseline = frame["baseline"]
        full = baseline[f"full_set_{pool}_value"]
        prefix = next(c for c in baseline.columns if c.endswith("_average"))[: -len("average")]
        average, spread = baseline[f"{prefix}average"], baseline[f"{prefix}std_dev"] / root
        relative = spread / average  # relative standard error of the random subsets' average
        ratio = {"random_over_pool": average / full}
        error = {"random_over_pool": spread / full}
        for kind, column in (("elimination", "elimination_over_random"), ("exhaustive", "exhaustive_over_random")):
            if kind in frame:
                ratio[column] = frame[kind]["final_value"] / average
                error[column] = ratio[column] * relative
        for kind, column in (("random_10", "random10_over_random"), ("random_100", "random100_over_random")):
            search = frame[kind]
            ratio[column] = search["average"] / average
            error[column] = ratio[column] * np.hypot(relative, search["std_dev"] / root / search["average"])
        for out, parts in ((values, ratio), (errors, error)):
            part = pd.DataFrame(parts).reindex(columns=list(RATIO_COLUMNS))
            part.insert(0, "pool", pool)
            out.append(part.rename_axis("criterion").reset_index())
    return pd.concat(values, ignore_index=True), pd.concat(errors, ignore_index=True)


def thesis_pool_ratios() -> tuple["pd.DataFrame", "pd.DataFrame"]:
    """:func:`pool_ratios` of the thesis's own Tables 6.1-6.13 (ten trials each): the ``ratios_6`` table
    the scorecard judges, and its standard errors."""
    names = {name for names in POOL_TABLES.values() for name in names.values()}
    return pool_ratios({name: load_thesis_table(name) for name in names}, THESIS_TRIALS)
