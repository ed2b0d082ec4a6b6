"""Figures of the linkage and its four-bar, of the measurement selection and of the scorecard,
in millimetres and degrees (display units)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from linkcal.kinematics import fourbar
from linkcal.kinematics.chain import Chain
from linkcal.kinematics.pose_errors import rotation_error, translation_error

__all__ = ["linkage_polylines", "draw_linkage", "draw_frame", "fourbar_world_points", "VERDICT_COLOURS",
           "draw_scorecard", "draw_selection_errors", "draw_straight_lines", "draw_log_rates"]


def fourbar_world_points(chain: Chain, q, p=None) -> np.ndarray | None:
    """World positions of O2, A, B, O4 of the chain's four-bar, ``(N, 4, 3)``.

    The four-bar lies in the x-y plane of the frame in which the crank joint
    rotates. Returns None for chains without a general four-bar closure.
    """
    closures = [c for c in chain.closures if c.type == "fourbar"]
    if not closures:
        return None
    closure = closures[0]
    q = chain.check_joints(q)
    p = chain.parameters.nominal if p is None else np.asarray(p, dtype=float)
    row = chain.crank_row(closure)
    frames = chain.frames(q, p)
    crank_plane = frames[:, row]  # pose of the frame before the crank row
    values = chain.link_values(q, p)
    lengths = {}
    for key, term in closure.lengths.items():
        lengths[key] = term.value if term.kind == "constant" else p[..., chain.parameters.index(term.name)]
    points_2d = fourbar.fourbar_points(values[:, row, 0], lengths["ground"], lengths["crank"],
                                       lengths["coupler"], lengths["follower"], closure.ground_angle,
                                       closure.branch)
    points = np.stack([np.concatenate([pt, np.zeros(pt.shape[:-1] + (1,)), np.ones(pt.shape[:-1] + (1,))], -1)
                       for pt in points_2d], axis=1)  # (N, 4, 4) homogeneous
    return np.einsum("nij,nkj->nki", crank_plane, points)[..., :3]


def linkage_polylines(chain: Chain, q, p=None) -> np.ndarray:
    """Frame origins from base to tool, ``(N, n_frames, 3)``, in world metres."""
    return chain.frames(q, p)[:, :, :3, 3]


def draw_frame(ax, pose, length: float = 60.0, scale: float = 1e3, label: str | None = None) -> None:
    """Draw the x (red), y (green), z (blue) axes of a 4x4 pose on 3-D axes (mm)."""
    origin = pose[:3, 3] * scale
    for axis, colour in zip(range(3), ("tab:red", "tab:green", "tab:blue")):
        tip = origin + pose[:3, axis] * length
        ax.plot(*np.stack([origin, tip]).T, color=colour, linewidth=1.5)
    if label:
        ax.text(*origin, label, fontsize=8)


def draw_linkage(ax, chain: Chain, q, p=None, colours=None, labels=None, frame_length: float = 60.0) -> None:
    """Draw the chain (and its four-bar, if any) for each configuration in ``q``, in mm."""
    q = chain.check_joints(q)
    origins = linkage_polylines(chain, q, p) * 1e3
    bars = fourbar_world_points(chain, q, p)
    tools = chain.forward(q, p)
    colours = colours or plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(q.shape[0]):
        colour = colours[i % len(colours)]
        label = labels[i] if labels is not None else None
        ax.plot(*origins[i].T, "-o", color=colour, markersize=3, linewidth=2, label=label)
        if bars is not None:
            loop = bars[i][[0, 1, 2, 3, 0]] * 1e3
            ax.plot(*loop.T, "--", color=colour, linewidth=1)
        draw_frame(ax, tools[i], frame_length)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    _equal_3d(ax, np.concatenate([origins.reshape(-1, 3)] + ([bars.reshape(-1, 3) * 1e3] if bars is not None else [])))


def _equal_3d(ax, points: np.ndarray) -> None:
    centre = (points.max(0) + points.min(0)) / 2
    radius = (points.max(0) - points.min(0)).max() / 2 * 1.1
    ax.set_xlim(centre[0] - radius, centre[0] + radius)
    ax.set_ylim(centre[1] - radius, centre[1] + radius)
    ax.set_zlim(centre[2] - radius, centre[2] + radius)
    ax.set_box_aspect((1, 1, 1))


#: verdict colours of the scorecard figure (agreement green, difference red, no comparison grey)
VERDICT_COLOURS = {"exact": "#1a7f37", "within tolerance": "#57ab5a", "within Monte Carlo error": "#8ddb8c",
                   "differs": "#cf222e", "not comparable": "#afb8c1", "not reproduced": "#6e7781"}


def draw_scorecard(summary, ax=None):
    """Horizontal bars, one per thesis table, split by the verdicts of its cells.

    ``summary`` is :func:`linkcal.book.scorecard.summary`'s table. Bars show the
    share of the table's cells, so large and small tables read alike.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 0.18 * len(summary) + 1.2))
    from linkcal.book.scorecard import table_title

    labels = [table_title(t) for t in summary["table"]]
    y = np.arange(len(summary))[::-1]
    left = np.zeros(len(summary))
    for verdict, colour in VERDICT_COLOURS.items():
        share = summary[verdict].to_numpy(float) / summary["cells"].to_numpy(float)
        if share.any():
            ax.barh(y, share, left=left, color=colour, label=verdict, height=0.8)
        left += share
    ax.set_yticks(y, labels, fontsize=7)
    ax.set_xlim(0, 1)
    ax.set_xlabel("share of the table's cells")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=7, frameon=False)
    return ax


def draw_selection_errors(report, quantity: str, figure_numbers):
    """The pose errors of a :class:`linkcal.measurement.pipeline.MeasurementReport` before (all
    raw poses, with the cutoff dashed) and after the measurement selection (thesis 5.2.2),
    against the end-effector's x position and the J1 angle: a 2 x 2 figure, as the thesis's
    figures 5.6 to 5.13.

    ``quantity`` is ``"translation"`` (mm) or ``"rotation"`` (deg); ``figure_numbers`` are the
    thesis's figure numbers ``((x initial, x final), (J1 initial, J1 final))`` for the titles.
    """
    if quantity == "translation":
        values = translation_error(report.errors) * 1e3
        cutoff, label = report.result.translation_cutoff * 1e3, "translation error (mm)"
    elif quantity == "rotation":
        values = np.degrees(rotation_error(report.errors))
        cutoff, label = np.degrees(report.result.rotation_cutoff), "rotation error (deg)"
    else:
        raise ValueError(f"quantity must be 'translation' or 'rotation', got {quantity!r}")
    kept = report.result.kept
    abscissas = ((report.raw.position[:, 0] * 1e3, "x position (mm)"),
                 (np.degrees(report.raw.q[:, 0]), "J1 angle (deg)"))
    fig, axes = plt.subplots(2, 2, figsize=(8, 6), sharey="row")
    for row, (abscissa, name) in enumerate(abscissas):
        for column, (mask, stage) in enumerate(((np.ones_like(kept), "initial"), (kept, "final"))):
            ax = axes[row, column]
            ax.plot(abscissa[mask], values[mask], ".", markersize=3)
            if column == 0:
                ax.axhline(cutoff, color="tab:red", linewidth=0.8, linestyle="--", label="cutoff")
                ax.legend(fontsize=7)
            ax.set_title(f"{stage} (thesis figure 5.{figure_numbers[row][column]})", fontsize=9)
            ax.set_xlabel(name)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def draw_straight_lines(lines):
    """Distance from the fitted line (mm) and tracker indicator against the normalised position
    on the line, one panel per move of :func:`linkcal.thesis.budget.straight_lines` (thesis
    figures 5.3 to 5.5)."""
    fig, axes = plt.subplots(1, len(lines), figsize=(10, 3.2), sharey=True)
    for ax, (axis, line) in zip(axes, lines.items()):
        ax.plot(line["position"], line["distance"] * 1e3, ".", markersize=3,
                label="distance to the line")
        ax.plot(line["position"], line["indicator"] * 1e3, ".", markersize=2, alpha=0.5,
                label="tracker indicator")
        ax.set_title(f"{axis}-direction (thesis figure 5.{3 + 'xyz'.index(axis)})", fontsize=9)
        ax.set_xlabel("normalised position on the line")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("mm")
    axes[0].legend(fontsize=7)
    return fig


def draw_log_rates(encoders, tracker, recording):
    """Rows per whole second of an encoder log and of a tracker log (the end-effector tool's
    rows), over the recording, on a log scale (thesis 5.2.1)."""
    encoder_seconds, encoder_counts = np.unique(encoders.timestamp, return_counts=True)
    rows = tracker.tool == recording.end_effector_tool
    tracker_seconds, tracker_counts = np.unique(tracker.timestamp[rows], return_counts=True)
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.step(encoder_seconds - encoder_seconds[0], encoder_counts, where="post",
            label="encoder samples")
    ax.step(tracker_seconds - encoder_seconds[0], tracker_counts, where="post",
            label="tracker frames")
    ax.set_xlabel("time since the first encoder sample (s)")
    ax.set_ylabel("rows per second")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def draw_pose_count_sweep(ax, sweep, study, key: str, thesis_baseline, thesis_criteria, label: str):
    """Book Figures 6.2 and 6.3: ``key`` of the planar sweep (``{count: PlanarCaseResult}``) against
    the number of poses over the minimum, random subsets and each criterion's with standard errors,
    log-log; crosses are the thesis's values at the cases of ``study`` (the baseline's, and the
    criteria's case by case in criterion order)."""
    from linkcal.selection.criteria import CRITERIA

    ratio = np.array([r.case.ratio for r in sweep.values()])
    means = np.array([r.baseline_mean(key) for r in sweep.values()])
    ax.errorbar(ratio, means[:, 0], means[:, 1], color="k", linewidth=2, label="random (baseline)")
    for c in CRITERIA:
        values = np.array([r.selected_mean(c, key) for r in sweep.values()])
        ax.errorbar(ratio, values[:, 0], values[:, 1], marker="o", markersize=3, linewidth=1, label=c)
    ax.plot([r.case.ratio for r in study.values()], thesis_baseline, "kx", markersize=9,
            label="thesis, baseline")
    ax.plot(np.repeat([r.case.ratio for r in study.values()], len(CRITERIA)), thesis_criteria, "r+",
            markersize=8, label="thesis, criteria")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("poses / minimum number of poses")
    ax.set_ylabel(label)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
