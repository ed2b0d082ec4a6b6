"""Nothing a user types can damage a file, hang or crash (issue 25).

Device nodes and FIFOs are private ones made in ``tmp_path`` (the tests run as root; the
real ``/dev`` nodes are never touched).
"""

import errno
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from linkcal.cli.commands import main
from linkcal.errors import InputError
from linkcal.files import write_text_atomic

HERE = Path(__file__).parent
PUMA = HERE.parent / "data" / "models" / "textbook" / "puma560.yaml"
UR5 = HERE.parent / "data" / "urdf" / "ur5_robot.urdf"


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("linkcal: error:") and "Traceback" not in err, err
    return err


def _null_device(path: Path) -> Path:
    """A private character device with /dev/null's numbers (1, 3)."""
    os.mknod(path, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    return path


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _folder(path: Path) -> Path:
    path.mkdir()
    return path


def _link_to_device(path: Path) -> Path:
    device = _null_device(path.with_name("device"))
    path.symlink_to(device)
    return path


# ------------------------------------------------------------------ writers refuse what is not a regular file
@pytest.mark.parametrize("make, kind", [(_null_device, "character device"), (_fifo, "FIFO"), (_folder, "folder"),
                                        (_link_to_device, "character device")])
def test_export_urdf_refuses_a_target_that_is_not_a_regular_file_and_leaves_it(tmp_path, capsys, make, kind):
    target = make(tmp_path / "target")
    before = os.stat(target)
    assert main(["export-urdf", str(PUMA), "--out", str(target)]) == 2
    assert kind in _one_error_line(capsys)
    after = os.stat(target)
    assert stat.S_IFMT(after.st_mode) == stat.S_IFMT(before.st_mode) and after.st_ino == before.st_ino
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


@pytest.mark.parametrize("make", [_null_device, _fifo, _link_to_device])
def test_the_writer_itself_refuses_a_device_or_fifo(tmp_path, make):
    target = make(tmp_path / "target")
    with pytest.raises(InputError, match="regular files only"):
        write_text_atomic(target, "text\n")
    assert not stat.S_ISREG(os.stat(target).st_mode)


def test_a_link_to_a_regular_file_is_written_through_and_stays_a_link(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("old\n")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    write_text_atomic(link, "new\n")
    assert link.is_symlink() and real.read_text() == "new\n"


# ------------------------------------------------------------------ an output onto the command's own input
def test_export_urdf_onto_its_input_chain_file_is_refused(tmp_path, capsys):
    chain = tmp_path / "chain.yaml"
    chain.write_bytes(PUMA.read_bytes())
    for out in (chain, tmp_path / "." / "chain.yaml"):
        assert main(["export-urdf", str(chain), "--out", str(out)]) == 2
        assert "is also this command's input" in _one_error_line(capsys)
    link = tmp_path / "link.yaml"
    link.symlink_to(chain)
    assert main(["export-urdf", str(chain), "--out", str(link)]) == 2
    _one_error_line(capsys)
    assert chain.read_bytes() == PUMA.read_bytes()


def test_import_urdf_onto_its_input_urdf_is_refused(tmp_path, capsys):
    robot = tmp_path / "robot.urdf"
    robot.write_bytes(UR5.read_bytes())
    assert main(["import-urdf", str(robot), "--base", "base_link", "--tip", "tool0", "--out", str(robot)]) == 2
    assert "is also this command's input" in _one_error_line(capsys)
    assert robot.read_bytes() == UR5.read_bytes()


def test_calibrate_onto_its_input_chain_or_pose_table_is_refused(tmp_path, capsys):
    chain = tmp_path / "chain.yaml"
    chain.write_bytes(PUMA.read_bytes())
    poses = tmp_path / "poses.csv"
    poses.write_text("q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,x_mm,y_mm,z_mm\n0,0,0,0,0,0,1,2,3\n")
    for out in (chain, poses):
        before = out.read_bytes()
        assert main(["calibrate", "--chain", str(chain), "--poses", str(poses), "--out", str(out)]) == 2
        assert "is also this command's input" in _one_error_line(capsys)
        assert out.read_bytes() == before


# ------------------------------------------------------------------ failed writes: one line, old file intact
def _fail_with(error):
    def fail(*args, **kwargs):
        raise error
    return fail


@pytest.mark.parametrize("where, error", [
    ("fsync", OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))),
    ("replace", PermissionError(errno.EACCES, os.strerror(errno.EACCES))),
    ("replace", OSError(errno.EROFS, os.strerror(errno.EROFS))),
])
def test_export_urdf_failing_to_write_is_one_line_and_keeps_the_old_file(tmp_path, capsys, monkeypatch, where,
                                                                           error):
    out = tmp_path / "robot.urdf"
    out.write_text("the old file\n")
    monkeypatch.setattr(os, where, _fail_with(error))
    assert main(["export-urdf", str(PUMA), "--out", str(out)]) == 2
    assert error.strerror in _one_error_line(capsys)
    monkeypatch.undo()
    assert out.read_text() == "the old file\n"
    assert [p.name for p in tmp_path.iterdir()] == ["robot.urdf"]  # no temporary file left


def test_a_full_private_device_is_refused_before_any_work(tmp_path, capsys):
    full = tmp_path / "full"
    os.mknod(full, 0o600 | stat.S_IFCHR, os.makedev(1, 7))  # /dev/full's numbers
    assert main(["import-urdf", str(UR5), "--base", "base_link", "--tip", "tool0", "--out", str(full)]) == 2
    assert "character device" in _one_error_line(capsys)
    assert stat.S_ISCHR(os.stat(full).st_mode)


def test_an_interrupted_write_keeps_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    out = tmp_path / "out.txt"
    out.write_text("old\n")
    monkeypatch.setattr(os, "fsync", _fail_with(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        write_text_atomic(out, "new\n")
    monkeypatch.undo()
    assert out.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_check_output_refuses_a_path_under_a_file(tmp_path):
    from linkcal.files import check_output

    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="--out"):
        check_output(tmp_path / "file" / "out.yaml", flag="--out")


# ------------------------------------------------------------------ bounded work
class _CountedName(str):
    """A column name that counts the equality comparisons made with it."""

    comparisons = 0

    def __eq__(self, other):
        _CountedName.comparisons += 1
        return str.__eq__(self, other)

    __hash__ = str.__hash__


def test_the_duplicate_column_check_is_linear_not_quadratic():
    from linkcal.measurement.logs import check_unique_columns

    n = 3000
    header = [_CountedName(f"c{i}") for i in range(n)] + [_CountedName("c7")]
    _CountedName.comparisons = 0
    with pytest.raises(InputError) as caught:
        check_unique_columns(header, "wide.csv")
    assert caught.value.column == n + 1 and "'c7' appears twice" in str(caught.value)
    assert _CountedName.comparisons < 10 * n  # list.index per column made about n²/2 = 4.5 million


def test_a_table_of_200000_columns_is_refused_with_its_first_repeated_column(tmp_path):
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.measurement.poses import read_poses

    table = tmp_path / "wide.csv"
    table.write_text(",".join(["qw"] * 200_000) + "\n" + ",".join(["1"] * 200_000) + "\n")
    with pytest.raises(InputError) as caught:
        read_poses(table, load_chain(PUMA))
    assert caught.value.column == 2 and "appears twice" in str(caught.value)


def test_dependent_relations_never_forms_the_left_factor(monkeypatch):
    from linkcal.identification import identifiability

    rng = np.random.default_rng(1)
    m = 3000
    matrix = rng.normal(size=(m, 4))
    matrix = np.column_stack([matrix, 2.0 * matrix[:, 0] - matrix[:, 1]])  # e = 2 a - b
    largest = []
    svd = np.linalg.svd

    def spy(a, *args, **kwargs):
        out = svd(a, *args, **kwargs)
        largest.append(max(np.size(part) for part in (out if isinstance(out, tuple) else (out,))))
        return out

    monkeypatch.setattr(np.linalg, "svd", spy)
    relations = identifiability.dependent_relations(matrix, list("abcde"))
    assert max(largest) <= m * 5  # a full U would hold m² = 9 million entries
    assert len(relations) == 1 and set(relations[0]) == {"a", "b", "e"}
    coefficients = relations[0]
    norms = np.linalg.norm(matrix, axis=0)
    combination = sum(c * matrix[:, "abcde".index(k)] / norms["abcde".index(k)] for k, c in coefficients.items())
    assert np.abs(combination).max() < 1e-9


@pytest.mark.parametrize("make, kind", [(_null_device, "character device"), (_fifo, "FIFO")])
def test_readers_refuse_devices_and_fifos_before_opening_them(tmp_path, capsys, make, kind):
    source = make(tmp_path / "poses.csv")
    assert main(["rank", "--chain", str(PUMA), "--poses", str(source)]) == 2  # a FIFO would block forever
    assert kind in _one_error_line(capsys)
    assert main(["pose", "--chain", str(source), "--joints", "0"]) == 2
    assert kind in _one_error_line(capsys)


def test_a_table_over_the_size_limit_is_refused_naming_the_limit_and_how_to_lift_it(tmp_path, capsys,
                                                                                    monkeypatch):
    table = tmp_path / "poses.csv"
    header = "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n"
    table.write_text(header + "0,0,0,0,0,0\n" * 200_000)  # 2.4 MB
    monkeypatch.setenv("LINKCAL_MAX_TABLE_MB", "1")
    assert main(["rank", "--chain", str(PUMA), "--poses", str(table)]) == 2
    err = _one_error_line(capsys)
    assert "limit of 1000000 bytes" in err and "LINKCAL_MAX_TABLE_MB" in err
    monkeypatch.setenv("LINKCAL_MAX_TABLE_MB", "3")
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.measurement.poses import read_poses

    assert len(read_poses(table, load_chain(PUMA))) == 200_000


# ------------------------------------------------------------------ Ctrl-C: one line, exit 130, nothing partial
_LAUNCHER = """
import os, signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)  # as from a terminal, whatever the suite inherited
{patch}
from linkcal.cli.commands import main
sys.exit(main(sys.argv[1:]))
"""
_WAIT = """
def wait(*args, **kwargs):
    print("ready", flush=True)
    time.sleep(120)
"""


@pytest.mark.parametrize("patch, arguments", [
    ("import linkcal.identification.identifiability as target\ntarget.identifiability_report = wait",
     ["rank", "--chain", str(PUMA)]),
    ("os.fsync = wait", ["export-urdf", str(PUMA), "--out", "OUT"]),  # interrupted inside the write
])
def test_ctrl_c_is_one_line_exit_130_and_leaves_the_old_output(tmp_path, patch, arguments):
    import signal

    out = tmp_path / "robot.urdf"
    out.write_text("the old file\n")
    arguments = [str(out) if a == "OUT" else a for a in arguments]
    process = subprocess.Popen([sys.executable, "-c", _LAUNCHER.format(patch=_WAIT + patch), *arguments],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=os.environ | {"PYTHONPATH": str(HERE.parent)})
    try:
        assert process.stdout.readline() == "ready\n"
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 130
    assert err == "linkcal: interrupted (Ctrl-C)\n"
    assert out.read_text() == "the old file\n" and [p.name for p in tmp_path.iterdir()] == ["robot.urdf"]


# ------------------------------------------------------------------ one number grammar, one plausibility rule
NUMBER_STRINGS = ["12", "-0.5", "+.5", "1e-3", "7.", "١٢", "１２", "1_0", "nan", "inf", "-inf", "0x10", "1e",
                  "--1", "", "1 2", "²"]


@pytest.mark.parametrize("text", NUMBER_STRINGS)
def test_the_command_line_pose_tables_and_chain_files_accept_the_same_numbers(tmp_path, text):
    import argparse

    from linkcal.cli.args import parse_number
    from linkcal.kinematics.units import LENGTH, parse_quantity
    from linkcal.measurement.logs import Columns

    verdicts = {}
    try:
        verdicts["command line"] = parse_number(text)
    except argparse.ArgumentTypeError:
        verdicts["command line"] = None
    try:
        verdicts["table"] = float(Columns("t.csv", ["x"], {"x": [text]}, np.array([2])).floats("x")[0])
    except InputError:
        verdicts["table"] = None
    try:
        verdicts["chain file"] = parse_quantity(f"{text} m", {LENGTH: "m"}, LENGTH)[0]
    except ValueError:
        verdicts["chain file"] = None
    assert len(set(verdicts.values())) == 1, verdicts
    assert (verdicts["table"] is None) == (text not in ("12", "-0.5", "+.5", "1e-3", "7."))


@pytest.mark.parametrize("seed", ["١٢", "１２", "1_0"])
def test_non_ascii_digits_are_refused_on_the_command_line(capsys, seed):
    with pytest.raises(SystemExit) as caught:
        main(["rank", "--model", "1", "--seed", seed])
    assert caught.value.code == 2 and "is not a number" in capsys.readouterr().err


def test_a_joint_angle_a_pose_table_refuses_is_refused_by_pose(tmp_path, capsys):
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.measurement.poses import read_poses

    table = tmp_path / "poses.csv"
    table.write_text("q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n1e300,0,0,0,0,0\n")
    with pytest.raises(InputError, match="implausibly large"):
        read_poses(table, load_chain(PUMA))
    assert main(["pose", "--chain", str(PUMA), "--joints", "1e300,0,0,0,0,0"]) == 2
    assert "implausibly large for an angle" in _one_error_line(capsys)
    assert main(["pose", "--chain", str(PUMA), "--joints", "721,0,0,0,0,0", "--degrees"]) == 2
    _one_error_line(capsys)
    assert main(["pose", "--chain", str(PUMA), "--joints", "719,0,0,0,0,0", "--degrees"]) == 0


@pytest.mark.parametrize("option, value", [("--world-to-base", "1e300,0,0,0,0,0"), ("--world-to-base", "0,0,0,0,0,800"),
                                           ("--length-bound-mm", "1e308"), ("--angle-bound-deg", "1e308")])
def test_import_urdf_refuses_values_its_own_chain_file_would_refuse(tmp_path, capsys, option, value):
    out = tmp_path / "arm.yaml"
    with pytest.raises(SystemExit) as caught:
        main(["import-urdf", str(UR5), "--base", "base_link", "--tip", "tool0", "--out", str(out), option, value])
    assert caught.value.code == 2 and not out.exists()
    assert capsys.readouterr().err.count("\n") == 1


def test_import_urdf_estimates_the_report_and_refuses_a_billion_poses(tmp_path, capsys):
    out = tmp_path / "arm.yaml"
    assert main(["import-urdf", str(UR5), "--base", "base_link", "--tip", "tool0", "--out", str(out),
                 "--poses", "1e9"]) == 2
    err = _one_error_line(capsys)
    assert "--poses" in err and "MB" in err and "--memory-limit-mb" in err and not out.exists()


# ------------------------------------------------------------------ names
@pytest.mark.parametrize("name", ["arm\x00", "arm\nrobot", "a\x1b[31mred", "\x7f", "  "])
def test_a_robot_name_with_a_control_character_is_one_line(tmp_path, capsys, name):
    out = tmp_path / "robot.urdf"
    with pytest.raises(SystemExit) as caught:
        main(["export-urdf", str(PUMA), "--out", str(out), "--robot-name", name])
    assert caught.value.code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--robot-name" in err


def test_a_printable_robot_name_is_written(tmp_path):
    import xml.etree.ElementTree as ET

    out = tmp_path / "robot.urdf"
    assert main(["export-urdf", str(PUMA), "--out", str(out), "--robot-name", "bras de Müller"]) == 0
    assert ET.parse(out).getroot().get("name") == "bras de Müller"


# ------------------------------------------------------------------ select warns as calibrate refuses
def _identical_poses(tmp_path, n=30) -> Path:
    table = tmp_path / "same.csv"
    table.write_text("q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n" + "0.1,0.2,0.3,0.4,0.5,0.6\n" * n)
    return table


def test_select_on_identical_poses_warns_on_stderr_and_in_json_naming_the_groups(tmp_path, capsys):
    import json

    table = _identical_poses(tmp_path)
    assert main(["select", "--chain", str(PUMA), "--poses", str(table), "--keep", "10", "--search",
                 "elimination", "--json"]) == 0
    captured = capsys.readouterr()
    warnings = json.loads(captured.out)["warnings"]
    assert [w.split(" (")[0] for w in warnings] == ["the pool", "the selected poses"]
    assert captured.err.count("linkcal: warning:") == 2 and "dependent groups: {" in captured.err
    # the premise: identical poses give at most six independent rows, fewer than the free parameters
    from linkcal.kinematics.chainfile import load_chain

    assert int(load_chain(PUMA).parameters.free.sum()) > 6


def test_select_on_varied_poses_of_an_identifiable_chain_gives_no_warning(tmp_path, capsys):
    import json

    from linkcal.identification.identifiability import identifiability_report
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.kinematics.chainwriter import write_chain

    chain = load_chain(PUMA)
    q = chain.random_configurations(np.random.default_rng(3), 60)
    held = identifiability_report(chain, q=q).held_constant  # what `rank` proposes to hold
    assert held
    held_chain = write_chain(chain.with_held(held), tmp_path / "held.yaml")
    table = tmp_path / "varied.csv"
    table.write_text("q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n"
                     + "".join(",".join(f"{v:.12f}" for v in row) + "\n" for row in q))
    for chain_file, warned in ((PUMA, True), (held_chain, False)):
        assert main(["select", "--chain", str(chain_file), "--poses", str(table), "--keep", "30", "--search",
                     "elimination", "--json"]) == 0
        captured = capsys.readouterr()
        assert bool(json.loads(captured.out)["warnings"]) == warned == ("warning" in captured.err)


# ------------------------------------------------------------------ one move-into-place for every file
@pytest.mark.parametrize("make", [_null_device, _fifo, _folder, _link_to_device])
def test_move_into_place_refuses_what_is_not_a_regular_file_and_keeps_both(tmp_path, make):
    from linkcal.files import move_into_place

    written = tmp_path / "notebook.running.ipynb"
    written.write_text("{}\n")
    target = make(tmp_path / "notebook.ipynb")
    before = os.stat(target)
    with pytest.raises(InputError, match="replaces regular files only"):
        move_into_place(written, target)
    assert os.stat(target).st_mode == before.st_mode and os.stat(target).st_ino == before.st_ino
    assert written.read_text() == "{}\n"


def test_move_into_place_replaces_a_regular_file_and_writes_through_a_link(tmp_path):
    from linkcal.files import move_into_place

    real = tmp_path / "real.ipynb"
    real.write_text("old\n")
    link = tmp_path / "notebook.ipynb"
    link.symlink_to(real)
    written = tmp_path / "running.ipynb"
    written.write_text("new\n")
    assert move_into_place(written, link) == link
    assert link.is_symlink() and real.read_text() == "new\n" and not written.exists()


def test_a_failed_move_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch):
    from linkcal.files import move_into_place

    target = tmp_path / "notebook.ipynb"
    target.write_text("old\n")
    written = tmp_path / "running.ipynb"
    written.write_text("new\n")
    monkeypatch.setattr(os, "replace", _fail_with(OSError(errno.EXDEV, os.strerror(errno.EXDEV))))
    with pytest.raises(InputError, match="unchanged") as caught:
        move_into_place(written, target)
    assert "\n" not in str(caught.value) and target.read_text() == "old\n" and written.read_text() == "new\n"


def test_files_are_moved_into_place_only_by_linkcal_files():
    """One implementation of the atomic move (issue 25): no module but linkcal/files.py renames a file;
    the campaign's staging folder is renamed as a whole (a folder, which the file writer refuses)."""
    import re

    renames = re.compile(r"\bos\.(replace|rename)\(")
    found = {str(path.relative_to(HERE.parent)) for path in (HERE.parent / "linkcal").rglob("*.py")
             if renames.search(path.read_text(encoding="utf-8"))}
    assert found == {"linkcal/files.py", "linkcal/thesis/campaign.py"}
    campaign = (HERE.parent / "linkcal" / "thesis" / "campaign.py").read_text(encoding="utf-8")
    assert set(re.findall(r"os\.replace\((\w+), (\w+)\)", campaign)) <= {("final", "previous"), ("staging", "final")}


# ------------------------------------------------------------------ long chains: estimated, bounded, progress
def long_chain_urdf(n_joints: int) -> str:
    """A serial URDF of ``n_joints`` revolute joints, axes alternating y and z, every origin tilted."""
    links = "".join(f'<link name="l{i}"/>' for i in range(n_joints + 1))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0.01 0 0.02" rpy="0 {0.3 if i % 2 else -0.3} 0.1"/>'
        f'<axis xyz="{"0 0 1" if i % 2 else "0 1 0"}"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(n_joints))
    return f'<?xml version="1.0"?>\n<robot name="long">{links}{joints}</robot>\n'


def _import_long(tmp_path, n_joints: int, *options) -> tuple[int, Path]:
    urdf = tmp_path / f"chain{n_joints}.urdf"
    urdf.write_text(long_chain_urdf(n_joints))
    out = tmp_path / "chain.yaml"
    return main(["import-urdf", str(urdf), "--base", "l0", "--tip", f"l{n_joints}", "--out", str(out),
                 *options]), out


def test_a_300_joint_import_is_refused_at_once_with_its_estimate_and_the_option_that_lifts_it(tmp_path, capsys):
    """Issue 25: a 300-joint chain (1812 parameters) ran past 5 minutes with no word; the report's ranks
    cost about n^3 (measured here: an estimate of 2070 GFLOP took 90 s with the limit lifted)."""
    code, out = _import_long(tmp_path, 300)
    assert code == 2 and not out.exists()
    err = _one_error_line(capsys)
    assert "1812 parameters" in err and "GFLOP" in err and "--max-gflop" in err and "--poses" in err


def test_the_work_estimate_grows_with_the_cube_of_the_parameters_and_bounds_a_small_arm_low(tmp_path):
    from linkcal.identification.identifiability import report_work_flops
    from linkcal.kinematics.chainfile import load_chain
    from linkcal.kinematics.urdf import chain_from_urdf

    arm = load_chain(PUMA)
    assert report_work_flops(arm, 120) < 1e9  # a 6-joint arm: far below any limit
    estimates = {}
    for n in (50, 100):
        path = tmp_path / f"long{n}.urdf"
        path.write_text(long_chain_urdf(n))
        estimates[n] = report_work_flops(chain_from_urdf(path, "l0", f"l{n}"), 1000, removal=False)
    assert 6 < estimates[100] / estimates[50] < 10  # about 2^3: more rows than parameters, cubic


def test_a_long_chain_on_too_few_poses_warns_that_the_rank_is_bounded_by_the_rows(tmp_path, capsys):
    code, out = _import_long(tmp_path, 12, "--poses", "10")  # 12 x 6 + 12 = 84 parameters, 60 rows
    assert code == 0 and out.exists()
    err = capsys.readouterr().err
    assert err.startswith("warning: 10 poses give 60 full-pose rows for 84 parameters") and "--poses 14 or" in err


def _reference_held(matrix, names, rtol=1e-9):
    """The held-set search as the thesis states it: every column in order, one rank each on the whole matrix."""
    from linkcal.identification import identifiability as ident

    matrix = matrix / np.linalg.norm(matrix, axis=0)
    members = {n for group in ident.dependent_groups(matrix, names, rtol) for n in group}
    reverse = list(reversed(range(matrix.shape[1])))
    order = [j for j in reverse if names[j] not in members] + [j for j in reverse if names[j] in members]
    kept = []
    for j in order:
        if np.linalg.matrix_rank(matrix[:, kept + [j]], tol=rtol * np.linalg.norm(matrix[:, kept + [j]], 2)) \
                == len(kept) + 1:
            kept.append(j)
    return [n for j, n in enumerate(names) if j not in kept]


@pytest.mark.parametrize("n_joints, n_poses", [(6, 200), (12, 8)])  # more rows than columns; fewer
def test_the_compressed_removal_test_and_held_set_equal_the_thesis_procedure(tmp_path, n_joints, n_poses):
    """The removal test and the held set run their ranks on R of Q R (square) and stop at full rank: the
    same answers as one rank per column of the whole Jacobian (numpy's matrix_rank, independently)."""
    from linkcal.identification import identifiability as ident
    from linkcal.identification import jacobians
    from linkcal.kinematics.urdf import chain_from_urdf

    path = tmp_path / "long.urdf"
    path.write_text(long_chain_urdf(n_joints))
    chain = chain_from_urdf(path, "l0", f"l{n_joints}")
    q = chain.random_configurations(np.random.default_rng(5), n_poses)
    matrix = jacobians.stack(ident.measurement_blocks(chain, q))
    names = list(chain.parameters.names)
    full = np.linalg.matrix_rank(matrix, tol=1e-9 * np.linalg.norm(matrix, 2))
    expected_removal = {n: np.linalg.matrix_rank(np.delete(matrix, j, axis=1),
                                                 tol=1e-9 * np.linalg.norm(np.delete(matrix, j, axis=1), 2)) == full
                        for j, n in enumerate(names)}
    assert ident.removal_test(matrix, names) == expected_removal
    assert ident.propose_held(matrix, names) == _reference_held(matrix, names)


def test_relations_keep_their_values_with_the_vectorised_elimination():
    """The row operations of the reduced row echelon form are done on all rows at once: the same
    products and differences as a loop over the rows, so the same relations to the last bit."""
    from linkcal.identification import identifiability as ident

    def looped(rows, tolerance=1e-8):  # the elimination written row by row, as before
        a = np.array(rows, dtype=float)
        pivot = 0
        for column in range(a.shape[1]):
            if pivot == a.shape[0]:
                break
            best = pivot + int(np.argmax(np.abs(a[pivot:, column])))
            if abs(a[best, column]) < tolerance:
                continue
            a[[pivot, best]] = a[[best, pivot]]
            a[pivot] /= a[pivot, column]
            for other in range(a.shape[0]):
                if other != pivot:
                    a[other] -= a[other, column] * a[pivot]
            pivot += 1
        a[np.abs(a) < tolerance] = 0.0
        return a

    rows = np.random.default_rng(2).normal(size=(7, 15))
    rows[:, 3] = 0.0
    assert np.array_equal(ident._reduced_row_echelon(rows), looped(rows))


def test_long_loops_show_a_progress_bar_on_stderr_when_asked_and_none_by_default(capsys):
    from linkcal.identification import identifiability as ident
    from linkcal.progress import progress_bar, progress_enabled

    matrix = np.random.default_rng(1).normal(size=(30, 6))
    ident.removal_test(matrix, list("abcdef"), progress=True)
    assert list(progress_bar(range(3), description="work", progress=True, delay=0.0)) == [0, 1, 2]
    out, err = capsys.readouterr()
    assert out == "" and "work:" in err and "/3" in err and "removal test" not in err  # work under a second: no bar
    assert progress_enabled() is False  # not a terminal, and under pytest
    ident.removal_test(matrix, list("abcdef"))
    assert capsys.readouterr().err == ""


_SLOW_RANKS = """
import linkcal.identification.identifiability as target
_rank = target.numerical_rank
calls = []
def numerical_rank(*args, **kwargs):  # each rank of the removal test as slow as a long chain's (0.1 s)
    calls.append(1)
    if len(calls) == 3:
        print("ready", flush=True)
    time.sleep(0.1)
    return _rank(*args, **kwargs)
target.numerical_rank = numerical_rank
"""


@pytest.mark.parametrize("arguments", [
    ["import-urdf", str(UR5), "--base", "base_link", "--tip", "tool0", "--out", "OUT"],
    ["rank", "--chain", str(PUMA), "--samples", "60"],
])
def test_ctrl_c_in_the_reports_loop_of_ranks_is_one_line_exit_130(tmp_path, arguments):
    """The removal test and the held-set search are Python loops of ranks: Ctrl-C is answered after the
    current one (here 0.1 s), with one line and exit 130, and no output file. (The loops were Python
    loops before too; this guards that no progress bar or handler in them swallows the interrupt.)"""
    import signal

    out = tmp_path / "arm.yaml"
    arguments = [str(out) if a == "OUT" else a for a in arguments]
    process = subprocess.Popen([sys.executable, "-c", _LAUNCHER.format(patch=_SLOW_RANKS), *arguments],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=os.environ | {"PYTHONPATH": str(HERE.parent)})
    try:
        assert process.stdout.readline() == "ready\n"
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 130 and err == "linkcal: interrupted (Ctrl-C)\n" and not out.exists()


def test_import_urdf_with_a_world_to_base_keeps_the_joint_limits(tmp_path, capsys):
    """Found by the command-line fuzz suite: --world-to-base replaced the joint limits by the plausibility
    limits (a name reused), and the identifiability report failed with an AttributeError traceback."""
    from linkcal.kinematics.chainfile import load_chain

    plain, placed = tmp_path / "plain.yaml", tmp_path / "placed.yaml"
    common = ["import-urdf", str(UR5), "--base", "base_link", "--tip", "tool0", "--poses", "20"]
    assert main(common + ["--out", str(plain)]) == 0
    assert main(common + ["--out", str(placed), "--world-to-base", "100,200,300,10,20,30"]) == 0
    chain, reference = load_chain(placed), load_chain(plain)
    assert chain.joint_limits.keys() == reference.joint_limits.keys() and len(chain.joint_limits) == 6
    for joint, (low, high) in reference.joint_limits.items():
        assert chain.joint_limits[joint] == pytest.approx((low, high), abs=1e-12)
    p = chain.parameters
    assert p.nominal[p.names.index("world_x")] == pytest.approx(0.1)
    assert p.nominal[p.names.index("world_roll")] == pytest.approx(np.radians(10))
