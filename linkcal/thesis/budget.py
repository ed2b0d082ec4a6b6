"""The digital twin's error budget and tracker studies (thesis chapter 5, on the twin).

What the measurement chapter of the book computes on the twin of the thesis's lab
(:mod:`linkcal.thesis.campaign`): the campaign folder it reads (:func:`open_campaign`), the
table of the twin's error sources (:func:`error_sources`), the comparison of the two tool fits
under marker noise (:func:`tool_fit_noise`, thesis 5.1.3 and 7.3) and the error budget, one
source at a time (:func:`error_budget`): the twin records the same motion with only some of its
error sources, runs the pipeline of thesis 5.2 and compares the kept poses with the true
linkage and with the nominal model; and the straight moves of the reference robot that bound
the tracker's error in motion (:func:`straight_lines`, thesis 5.1.3), the static noise of the
reference tool (:func:`static_noise`) and the rules that tell tools apart
(:func:`tool_distance_rules`, thesis 5.1.2).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from linkcal.kinematics.chain import Chain
from linkcal.kinematics.pose_errors import pose_error_components, pose_error_rms
from linkcal.measurement.logs import ENCODER_FILE, OK, TRACKER_FILE, read_tracker_log
from linkcal.measurement.pipeline import prepare_poses_from_logs
from linkcal.measurement.tracker import (
    distance_to_line,
    fit_line,
    fit_rms,
    markers_from_tool2world,
    static_position_rms,
    tool2world_from_markers,
    tool_distances,
)
from linkcal.thesis import campaign as twin
from linkcal.thesis.models import DATA_DIR

__all__ = ["CampaignFolder", "open_campaign", "error_sources", "ALL_BUT_LINKAGE", "LINKAGE_SOURCES",
           "budget_cases", "kept_rms", "error_budget", "TOOL_FITS", "tool_fit_noise", "true_markers",
           "lines_folder", "straight_lines", "line_distances", "tool_distance_rules", "static_noise"]

#: the row of the budget with the sources of the thesis's simulation (7.3) and the twin's other
#: measurement errors: everything but the linkage's own errors
ALL_BUT_LINKAGE = "all but the linkage's own errors"
#: the linkage's own errors: the thesis's simulation had a rigid, exactly known linkage
LINKAGE_SOURCES = ("model_error", "encoder_offsets", "link_compliance")
#: the tool fits compared by :func:`tool_fit_noise`: method of
#: :func:`linkcal.measurement.tracker.tool2world_from_markers` -> label
TOOL_FITS = {"cross": "cross products", "lstsq": "least squares"}
_DEFAULT_SEED = 2009  # the seed of the committed campaign when a folder has no campaign.yaml


@dataclass(frozen=True)
class CampaignFolder:
    """A folder of measurement sets and the twin's settings that recorded it."""

    folder: Path
    sets: list[Path]
    config: twin.CampaignConfig
    seed: int
    #: whether the folder has the twin's ``campaign.yaml`` (else ``config`` is the default)
    recorded_by_twin: bool

    def set_named(self, name: str) -> Path:
        """The set called ``name``, or the first set when there is none of that name."""
        return next((p for p in self.sets if p.name == name), self.sets[0])


def open_campaign(data_dir="") -> CampaignFolder:
    """The campaign in ``data_dir`` (empty: the committed ``data/campaign``).

    ``data_dir`` is either one set (a folder with the encoder log) or a folder of sets, one
    sub-folder each. Its ``campaign.yaml`` gives the twin's configuration and seed; a folder
    without one (a lab's own logs) gets the default configuration and seed.
    """
    folder = Path(data_dir) if data_dir else DATA_DIR / "campaign"
    sets = ([folder] if (folder / ENCODER_FILE).exists()
            else sorted(p for p in folder.iterdir() if (p / ENCODER_FILE).exists()))
    path = folder / twin.CAMPAIGN_FILE
    if path.exists():
        return CampaignFolder(folder, sets, twin.load_config(path),
                              yaml.safe_load(path.read_text(encoding="utf-8"))["seed"], True)
    return CampaignFolder(folder, sets, twin.default_config(), _DEFAULT_SEED, False)


def error_sources(config: twin.CampaignConfig) -> pd.DataFrame:
    """The twin's error sources (:data:`linkcal.thesis.campaign.SOURCES`): what each models, its
    size in ``config`` (in the units of the campaign file: mm, degrees, seconds) and the thesis
    section that gives the evidence for it."""
    rows = [
        ("model_error", "true link parameters and base transform off nominal",
         f"{len(config.model_error.deviations)} parameters", "5.2.2, Table 7.2"),
        ("encoder_offsets", "hand-zeroed relative encoders (true δ ≠ 0)",
         ", ".join(f"{j} {v:+.2f}°" for j, v in config.encoder_offsets.offsets_deg.items()), "7.1"),
        ("quantisation", "whole encoder counts", "eq. 5.1-5.4 gains", "5.1.1"),
        ("backlash", "gear play between joint and encoder, preload on J1, J2",
         ", ".join(f"{j} ±{v:g}°" for j, v in config.backlash.half_width_deg.items()), "5.2.1, 7.3"),
        ("tracker_accuracy", "volumetric marker error (smooth over the volume)",
         f"{config.tracker_accuracy.rms_mm:g} mm RMS per marker", "5.1.2"),
        ("tracker_jitter", "frame-to-frame marker noise",
         f"{config.tracker_jitter.rms_mm:g} mm RMS per marker", "5.1.3"),
        ("tool_geometry", "markers mounted off their definition",
         f"fit residual {config.tool_geometry.fit_residual_mm:g} mm", "5.1.3"),
        ("bad_frames", "one marker's image disturbed (high indicator)",
         f"{config.bad_frames.rate:.0%} of frames", "5.2.2"),
        ("outliers", "a reflection taken for a marker (low indicator)",
         f"{config.outliers.rate:.0%} of frames", "5.2.2"),
        ("dropouts", "tool not seen (status missing)", f"mean {config.dropouts.mean_duration_s:g} s",
         "5.2.1"),
        ("out_of_volume", "tool outside the calibrated volume", "a box in the tracker frame", "5.1.3"),
        ("sync", "whole-second stamps on two clocks, tracker latency",
         f"{config.sync.clock_offset_s:+g} s, {config.sync.latency_s * 1e3:g} ms", "5.2.1"),
        ("link_compliance", "elastic rotation of the end-effector with the configuration "
         "(a hypothesis)",
         f"{config.link_compliance.rms_deg:g}° RMS (3-D), wavelengths "
         + "-".join(f"{w:g}" for w in config.link_compliance.wavelength_deg) + "° of joint angle",
         "2.5, 3.5, 7.3, 8.4"),
    ]
    return pd.DataFrame(rows, columns=["source", "model", "size in this campaign", "thesis section"])


def budget_cases(config: twin.CampaignConfig, duration_s: float) -> list[tuple[str, twin.CampaignConfig]]:
    """The configurations of the error budget, by name: every source off (``"none"``), each
    source alone (named after it), all but the linkage's own errors (:data:`ALL_BUT_LINKAGE`)
    and all (``"all"``); each records ``duration_s`` of motion and no straight lines."""
    base = dataclasses.replace(
        config, motion=dataclasses.replace(config.motion, duration_s=duration_s),
        lines=dataclasses.replace(config.lines, enabled=False))
    cases = [("none", base.with_sources(only=()))]
    cases += [(source, base.with_sources(only=[source])) for source in twin.SOURCES]
    cases += [(ALL_BUT_LINKAGE, base.with_sources(off=list(LINKAGE_SOURCES))), ("all", base)]
    return cases


def kept_rms(report, chain: Chain, p=None) -> tuple[float, float]:
    """The pooled RMS translation (m) and rotation (rad) error of the poses a
    :class:`linkcal.measurement.pipeline.MeasurementReport` kept, against ``chain`` at parameters
    ``p`` (default nominal): against the twin's true linkage, the measurement error alone."""
    kept = report.raw.subset(report.result.kept)
    return pose_error_rms(pose_error_components(kept.tool2world, chain.forward(kept.q, p)))


def error_budget(config: twin.CampaignConfig, campaign_seed: int, chain: Chain, duration_s: float,
                 seed: int = 0, **pipeline) -> pd.DataFrame:
    """The pooled RMS error of the kept poses of each of :func:`budget_cases`, in SI units.

    Each case records the first set of ``config`` with ``campaign_seed`` and runs
    :func:`linkcal.measurement.pipeline.prepare_poses_from_logs` with ``chain`` (the nominal
    model), ``seed`` and the ``pipeline`` settings (``indicator_cutoff_mm``, ``cutoff_factor``,
    ...), first-sample pairing. One row per case: ``sources``, ``kept`` poses, the translation
    (m) and rotation (rad) RMS (pooled over the three components, thesis 5.2.2) against the true
    rigid linkage (``truth_translation``, ``truth_rotation``) and against the nominal model
    (``nominal_translation``, ``nominal_rotation``).
    """
    rows = []
    for name, case in budget_cases(config, duration_s):
        simulated = twin.simulate_campaign(case, campaign_seed, sets=[config.sets[0]])
        _, _, report = prepare_poses_from_logs(*simulated.sets[0].logs(), chain, seed, **pipeline)
        truth_t, truth_r = kept_rms(report, simulated.chain, simulated.true_values)
        nominal_t, nominal_r = report.rms("kept")
        rows.append({"sources": name, "kept": int(report.result.kept.sum()),
                     "truth_translation": truth_t,
                     "truth_rotation": truth_r, "nominal_translation": nominal_t,
                     "nominal_rotation": nominal_r})
    return pd.DataFrame(rows)


def tool_fit_noise(chain: Chain, q, noises: dict[str, np.ndarray]) -> pd.DataFrame:
    """The pose error of the two tool fits (:data:`TOOL_FITS`) on noisy markers (thesis 5.1.3).

    ``q`` are configurations of ``chain``; ``noises`` maps a label to the measured markers
    ``(N, M, 3)`` of the chain's end-effector tool (``chain.markers``) at them, in metres. One
    row per noise and fit: the RMS translation (mm) and rotation (deg) errors of the fitted
    against the true tool pose, pooled over the three components, and the mean fit indicator
    (the markers' RMS residual, mm).
    """
    geometry = np.stack(list(chain.markers.values()))
    true_pose = chain.forward(q)
    rows = []
    for noise, measured in noises.items():
        for method, label in TOOL_FITS.items():
            fitted = tool2world_from_markers(measured, geometry, method)
            translation_rms, rotation_rms = pose_error_rms(pose_error_components(fitted, true_pose))
            rows.append({"marker noise": noise, "fit": label,
                         "RMS translation (mm)": translation_rms * 1e3,
                         "RMS rotation (deg)": np.degrees(rotation_rms),
                         "mean indicator (mm)": fit_rms(measured, geometry, fitted).mean() * 1e3})
    return pd.DataFrame(rows)


def true_markers(chain: Chain, q) -> np.ndarray:
    """The end-effector tool's markers ``(N, M, 3)`` at configurations ``q``, without error."""
    return markers_from_tool2world(chain.forward(q), np.stack(list(chain.markers.values())))


def lines_folder(campaign: CampaignFolder) -> Path:
    """The straight-line recordings of ``campaign``, or the committed campaign's where it has none."""
    own = campaign.folder / twin.LINES_DIR
    return own if own.exists() else DATA_DIR / "campaign" / twin.LINES_DIR


def straight_lines(folder) -> dict[str, pd.DataFrame]:
    """The F200i's straight moves along x, y and z (thesis 5.1.3, figures 5.3 to 5.5), by axis.

    ``folder`` holds one tracker log per axis (``x/tracker.csv`` ...). A straight line is fitted
    to each move's measured positions (:func:`linkcal.measurement.tracker.fit_line`); one row per
    frame: its ``position`` along the line (0 to 1), its ``distance`` from the line and the
    tracker's ``indicator`` (metres).
    """
    lines = {}
    for axis in "xyz":
        log = read_tracker_log(Path(folder) / axis / TRACKER_FILE)
        distance, position = distance_to_line(log.translation, *fit_line(log.translation))
        lines[axis] = pd.DataFrame({"position": position, "distance": distance,
                                    "indicator": log.rms_error})
    return lines


def line_distances(lines: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Frames, median, mean and largest distance (mm) from the fitted line of each of
    :func:`straight_lines`."""
    return pd.DataFrame([{"F200i move": axis, "frames": len(line),
                          "median distance (mm)": np.median(line["distance"]) * 1e3,
                          "mean distance (mm)": line["distance"].mean() * 1e3,
                          "largest distance (mm)": line["distance"].max() * 1e3}
                         for axis, line in lines.items()])


def tool_distance_rules(tools: dict[str, np.ndarray], minimum_spacing_mm: float,
                        minimum_difference_mm: float) -> pd.DataFrame:
    """The tracker's rules for telling tools apart (thesis 5.1.2), per tool: its markers' mutual
    distances (mm), the smallest of them and the smallest difference between two of them, and
    whether the smallest distance is at least ``minimum_spacing_mm`` and the smallest difference
    at least ``minimum_difference_mm``. ``tools`` maps a name to its markers ``(M, 3)``, metres."""
    rows = []
    for name, markers in tools.items():
        distances = np.sort(tool_distances(markers)) * 1e3
        rows.append({"tool": name,
                     "marker distances (mm)": ", ".join(f"{d:.1f}" for d in distances),
                     "smallest distance (mm)": distances.min(),
                     "smallest difference (mm)": np.diff(distances).min(),
                     "rules met": bool(distances.min() >= minimum_spacing_mm
                                       and np.diff(distances).min() >= minimum_difference_mm)})
    return pd.DataFrame(rows)


def static_noise(sets, recording) -> dict[str, float]:
    """The static position RMS (m) of the reference tool, which stands still throughout, in the
    tracker log of each set folder (thesis 5.1.3), by set name; ``recording`` names the tools."""
    noise = {}
    for folder in sets:
        log = read_tracker_log(Path(folder) / TRACKER_FILE, tools=recording.tools)
        rows = (log.tool == recording.reference_tool) & (log.status == OK)
        noise[Path(folder).name] = static_position_rms(log.translation[rows])
    return noise
