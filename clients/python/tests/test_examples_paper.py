"""The paper examples, baseline.py and reproduce_paper.py, run with --quick against a real server
(conftest's `endpoint`): their files exist, their numbers parse and are the reference ones
(SPEC.md vectors 2-6), and the fixed T_set from the paper's start fails in stride 10."""
import json
import os
import pathlib
import re
import subprocess
import sys

import pytest

import wheelgait

PYTHON_DIR = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = PYTHON_DIR / "examples"
FIGURES = PYTHON_DIR.parents[1] / "docs" / "figures"
PNG = b"\x89PNG\r\n\x1a\n"
PROGRESS = re.compile(r"^\[\s*\d+\.\d s\] .*left: ", re.M)


def run_example(script, endpoint, *args):
    # The examples import the wheelgait this test imported (installed, or the checkout's).
    package_root = str(pathlib.Path(wheelgait.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), "--endpoint", endpoint,
                           "--quick", *args], capture_output=True, text=True, timeout=900,
                          env=env)
    assert proc.returncode == 0, "%s failed:\n%s\n%s" % (script, proc.stdout, proc.stderr)
    assert PROGRESS.search(proc.stdout), "no progress lines with elapsed time:\n" + proc.stdout
    return proc.stdout


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG, path
    assert 5_000 < len(data) < 150_000, (path, len(data))


def markdown_rows(text):
    """The body rows of every Markdown table in text, as lists of cells."""
    rows = []
    for line in text.splitlines():
        if line.startswith("|") and not re.match(r"^\|\s*-", line):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


@pytest.fixture(scope="module")
def paper(endpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    stdout = run_example("reproduce_paper.py", endpoint, "--out", str(out), "--seed", "3")
    return out, stdout, json.loads((out / "reproduce_paper.json").read_text())


def zero_gain_policy(path, offset):
    """A saved policy (learn_stride.py's format) without feedback: the fixed T_set (and α)."""
    path.write_text(json.dumps({
        "format": "wheelgait-linear-policy-1", "mode": "stride",
        "action_names": ["T_set", "alpha"][:len(offset)],
        "observation_names": ["theta1", "theta2", "dtheta1", "dtheta2"],
        "M": [[0.0] * 4 for _ in offset], "mean": [0.0] * 4, "std": [1.0] * 4,
        "offset": offset, "low": [0.5, 0.2][:len(offset)], "high": [2.0, 1.2][:len(offset)]}))
    return path


def zero_tick_policy(path):
    """A saved tick policy (learn_tick.py's format) with W = 0: the zero residual."""
    path.write_text(json.dumps({
        "format": "wheelgait-tick-policy-1", "mode": "tick", "W": [[[0.0] * 5]],
        "mean": [0.0] * 4, "std": [1.0] * 4, "u_max": 5.0, "hold": 30, "segments": 1,
        "dt": 0.01}))
    return path


def zero_mlp_policy(path):
    """A saved PPO tick policy (ppo_tick.py's format) whose network outputs 0."""
    path.write_text(json.dumps({
        "format": "wheelgait-tick-mlp-policy-1", "mode": "tick", "mean": [0.0] * 9,
        "std": [1.0] * 9, "clip": 10.0, "activation": "tanh",
        "layers": [{"W": [[0.1] * 9] * 3, "b": [0.0] * 3}, {"W": [[0.0] * 3], "b": [0.0]}],
        "u_max": 5.0, "hold": 30, "dt": 0.01}))
    return path


@pytest.fixture(scope="module")
def baseline(endpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("baseline")
    one = zero_gain_policy(out / "fixed_tset.json", [1.12842])
    two = zero_gain_policy(out / "fixed_tset_alpha.json", [1.12842, 0.5])
    tick = zero_tick_policy(out / "zero_residual.json")
    mlp = zero_mlp_policy(out / "zero_mlp.json")
    stdout = run_example("baseline.py", endpoint, "--out", str(out), "--seed", "500",
                         "--policy", str(one), "--policy", str(two), "--policy", str(tick),
                         "--policy", str(mlp))
    return out, stdout, json.loads((out / "baseline.json").read_text())


def test_reproduce_paper_writes_every_file(paper):
    out, _, _ = paper
    for name in ("fig3a", "fig3b", "fig4", "fig5", "fig6", "fig7"):
        assert_png(out / (name + ".png"))
    for name in ("table2.md", "report.md"):
        assert (out / name).stat().st_size > 200


def test_table2_is_the_reference_fixed_point_and_multiplier(paper):
    out, _, numbers = paper
    t = numbers["table2"]
    assert t["T_set_star"] == pytest.approx(1.1284205476, abs=1e-9)  # SPEC vector 2
    assert t["period"] == pytest.approx(1.228447, abs=1e-6)
    assert t["post_impact"][2] == pytest.approx(1.175851750, abs=1e-9)  # SPEC vector 1
    assert t["multiplier_1d"] == pytest.approx(3.8439, abs=1e-3)  # SPEC vector 4, not 1.43484
    assert t["multiplier_1d_fd1e-5"] == pytest.approx(3.8439, abs=1e-3)
    assert t["eigenvalue_moduli"][0] == pytest.approx(3.8439, abs=1e-3)
    assert max(t["eigenvalue_moduli"][1:]) < 1e-6
    assert t["rollout"]["growth_median"] == pytest.approx(3.84, abs=0.05)
    # SPEC vector 3: the printed T_set fails in stride 10, Fz reaching 0 at 2.122 s; pinned, the
    # hip reaches the ground at 2.260 s.
    assert (t["rollout"]["failed_stride"], t["rollout"]["outcome"]) == (10, "lift_off")
    assert t["rollout"]["failure_time_in_stride"] == pytest.approx(2.122, abs=1e-3)
    assert (t["rollout_pinned"]["failed_stride"], t["rollout_pinned"]["outcome"]) == (10, "fall")
    assert t["rollout_pinned"]["failure_time_in_stride"] == pytest.approx(2.260, abs=1e-3)
    # The Markdown table carries the same numbers.
    rows = {r[0]: r for r in markdown_rows((out / "table2.md").read_text())}
    assert float(rows["T_set [s]"][2].split()[0]) == pytest.approx(t["T_set_star"], abs=1e-10)
    assert float(rows["multiplier J_θ̇1 (Eq. 19)"][2].split()[0]) == pytest.approx(3.8439,
                                                                                  abs=1e-4)
    assert rows["multiplier J_θ̇1 (Eq. 19)"][1] == "1.43484"
    report = (out / "report.md").read_text()
    assert "1.43484" in report and "3.8439" in report


def test_fig4_boundaries_are_the_reference_ones(paper):
    _, _, numbers = paper
    f4 = numbers["fig4"]
    step = 0.35 / (f4["points"] - 1)  # the quick grid's spacing
    # SPEC vector 5: first completed stride at or just above each boundary.
    assert 0.98932 <= f4["pinned"]["first_completed"] <= 0.98932 + step + 1e-9
    assert f4["pinned"]["below"] == "fall"
    assert 1.0766 <= f4["lift_off_checked"]["first_completed"] <= 1.0766 + step + 1e-9
    assert f4["lift_off_checked"]["below"] == "lift-off"
    assert 1.17028 - step - 1e-9 <= f4["pinned"]["last_completed"] <= 1.17028
    assert f4["pinned"]["above_early_contact"]


def test_fig3_band_moves_to_larger_rates_with_alpha(paper):
    _, _, numbers = paper
    for name, panel in numbers["fig3"].items():
        lows = [s["dtheta1_valid"][0] for s in panel]
        assert all(s["valid"] > 0 for s in panel), name
        assert lows == sorted(lows) and lows[0] < lows[-1], (name, lows)
        for s in panel:
            assert s["outcomes"]["lift-off"] > s["valid"]  # most of the plane lifts off


def test_fig5_tick_rollout_fails_like_the_stride_rollout(paper):
    _, _, numbers = paper
    f5 = numbers["fig5"]
    assert (f5["failed_stride"], f5["outcome"]) == (10, "lift_off")
    assert f5["duration"] == pytest.approx(11.181 + 2.122, abs=0.01)
    if "fz_range_first_stride" in f5:  # protocol 1.1 reports u, Fx and Fz per tick
        lo, hi = f5["fz_range_first_stride"]
        assert 1.7061 <= lo < 3.0 and 20.0 < hi <= 27.719 + 1e-3  # sampled, inside SPEC's
        assert f5["u_max_first_stride"] <= 5.2454 + 1e-3


def test_fig6_stance_leg_reverses(paper):
    _, _, numbers = paper
    f6 = numbers["fig6"]
    # Forward after the impact (θ1 from -α/2), then back under the swing leg's counter-torque.
    assert 0.3 < f6["stance_reversal_time"] < 0.5
    assert -0.25 < f6["stance_reversal_theta1"] < 0.25


def test_fig7_period_two_orbit_is_the_reference_one(paper):
    _, _, numbers = paper
    f7 = numbers["fig7"]
    spec = [(-0.2936758, 1.3877550, 0.2264599), (-0.2813238, 1.3753721, 0.3850894)]
    got = sorted((x[0], x[2], x[3]) for x in f7["period2_states"])
    for g, s in zip(got, sorted(spec)):
        assert g == pytest.approx(s, abs=1e-6)
    assert sorted(f7["period2_periods"]) == pytest.approx([0.987836, 1.019306], abs=1e-6)
    assert all(f7["period2_early_contact"])
    assert f7["period2_stable"] and max(f7["period2_eigenvalue_moduli"]) < 0.25
    p1 = f7["period1_state"]
    assert (p1[0], p1[2], p1[3]) == pytest.approx((-0.2884487, 1.3861168, 0.2922775), abs=1e-6)
    mu = max(f7["period1_eigenvalues"], key=lambda v: abs(complex(*v)))
    assert mu[0] == pytest.approx(-1.206, abs=2e-3) and mu[1] == 0.0


def test_baseline_writes_table_plot_and_numbers(baseline):
    out, stdout, numbers = baseline
    assert_png(out / "baseline.png")
    rows = markdown_rows((out / "baseline.md").read_text())[1:]
    assert len(rows) == len(numbers["results"]) == 10  # 4 + 4 policies on Table II, 2 on Fig. 7
    for row, r in zip(rows, numbers["results"]):
        median, q1, q3 = map(float, re.match(r"([\d.]+) \[([\d.]+), ([\d.]+)\]", row[3]).groups())
        assert (median, q1, q3) == (r["noisy"]["median"], r["noisy"]["q1"], r["noisy"]["q3"])
        assert q1 <= median <= q3 <= numbers["cap"]
        reached, n = map(int, re.match(r"(\d+) of (\d+)", row[4]).groups())
        assert (reached, n) == (r["noisy"]["reached_cap"], 16)
        assert sum(r["noisy"]["outcomes"].values()) == 16
    assert "left: nothing" in stdout


def test_baseline_fixed_T_set_fails_in_stride_10_and_deadbeat_walks(baseline):
    _, _, numbers = baseline
    by_name = {r["controller"]: r for r in numbers["results"] if r["gait_key"] == "table2"}
    printed = by_name["fixed T_set = 1.12842 (printed)"]["paper_start"]
    assert printed["strides"] == [9]  # 9 strides completed: it fails in stride 10 (SPEC 3)
    assert printed["outcomes"] == {"lift_off": 1}
    law = numbers["laws"]["table2"]
    assert law["multiplier"] == pytest.approx(3.8439, abs=1e-3)
    assert law["T0"] == pytest.approx(1.1284205476, abs=1e-9)
    deadbeat = [r for name, r in by_name.items() if name.startswith("deadbeat on θ̇1")][0]
    assert law["rate_gain"] == pytest.approx(-2.43, abs=0.01)  # example.py's gain
    assert deadbeat["paper_start"]["outcomes"] == {"cap": 1}
    assert numbers["laws"]["fig7"]["multiplier"] == pytest.approx(-1.206, abs=2e-3)
    fig7 = [r for r in numbers["results"] if r["gait_key"] == "fig7"]
    assert all(r["paper_start"]["outcomes"] == {"cap": 1} for r in fig7)  # period-2 / deadbeat


def test_checked_in_figures_are_modest_pngs():
    names = ["fig3a", "fig3b", "fig4", "fig5", "fig6", "fig7", "baseline"]
    missing = [n for n in names if not (FIGURES / (n + ".png")).exists()]
    assert not missing, "docs/figures lacks %s" % missing
    for n in names:
        assert_png(FIGURES / (n + ".png"))


def test_baseline_policy_without_feedback_equals_the_fixed_T_set(baseline):
    _, _, numbers = baseline
    rows = {r["controller"]: r for r in numbers["results"] if r["gait_key"] == "table2"}
    fixed = rows["fixed T_set = 1.12842 (printed)"]
    for name in ("policy fixed_tset.json", "policy fixed_tset_alpha.json"):
        assert rows[name]["paper_start"] == fixed["paper_start"], name
        assert rows[name]["noisy"] == fixed["noisy"], name


def test_baseline_zero_tick_residual_fails_like_the_fixed_T_set(baseline):
    """A tick-mode policy file is walked in tick mode: the zero residual on the printed T_set
    fails where the fixed T_set does (tick and stride mode integrate the same stride; at the
    benchmark's tolerance 1e-10 they agree to ~1e-7 over ten strides, far from the failures)."""
    _, _, numbers = baseline
    rows = {r["controller"]: r for r in numbers["results"] if r["gait_key"] == "table2"}
    fixed = rows["fixed T_set = 1.12842 (printed)"]
    for name in ("policy zero_residual.json", "policy zero_mlp.json"):  # ARS's and PPO's formats
        tick = rows[name]
        assert tick["paper_start"]["strides"] == fixed["paper_start"]["strides"] == [9], name
        assert tick["paper_start"]["outcomes"] == {"lift_off": 1}, name
        assert tick["noisy"]["strides"] == fixed["noisy"]["strides"], name
        assert tick["noisy"]["outcomes"] == fixed["noisy"]["outcomes"], name


def test_baseline_writes_to_a_new_folder_not_the_committed_results(endpoint, tmp_path):
    """baseline.py --quick rewrote examples/results/baseline.* (issue 20)."""
    committed = EXAMPLES / "results" / "baseline.json"
    before = committed.read_bytes() if committed.exists() else None
    done = subprocess.run([sys.executable, str(EXAMPLES / "baseline.py"), "--endpoint", endpoint,
                           "--quick", "--starts", "2", "--cap", "3", "--gaits", "table2"],
                          capture_output=True, text=True, timeout=300, cwd=str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "baseline_out" / "baseline.json").read_text())["results"]
    assert (committed.read_bytes() if committed.exists() else None) == before
