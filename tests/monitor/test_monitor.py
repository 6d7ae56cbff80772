"""``stlc monitor`` end to end on the CSV fixtures in tests/monitor/data/.

data/specs.stl declares signals x, y and p: vec2 sampled every 0.1 s and four specs (horizons of
10, 8, 5 and 0 samples). good.csv satisfies them all; violated.csv has x = 1.2 at t = 0.7 s. Each
other fixture is one bad input, which must give exit status 2 and a coded diagnostic naming the
row or column, never a traceback. Values are checked against brute-force numpy written here and
against the Python API (``stlc.load``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import stlc.api
from stlc.cli import main

FloatArray = npt.NDArray[np.float64]

DATA = Path(__file__).parent / "data"
SPECS = str(DATA / "specs.stl")
ROOT = Path(__file__).resolve().parents[2]
NAMES = ["Bounded", "Response", "Near", "Past"]


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run ``stlc monitor SPECS ARGS...`` in-process; return (status, stdout, stderr)."""
    status = main(["monitor", SPECS, *args])
    out, err = capsys.readouterr()
    return status, out, err


def trace(name: str) -> str:
    return str(DATA / name)


def _spec_and_trace(tmp_path: Path, spec: str, rows: str) -> tuple[str, str]:
    """``spec`` and the CSV ``rows`` written as ``s.stl`` and ``t.csv`` in ``tmp_path``;
    their paths."""
    (tmp_path / "s.stl").write_text(spec)
    (tmp_path / "t.csv").write_text(rows)
    return str(tmp_path / "s.stl"), str(tmp_path / "t.csv")


def read_columns(path: str) -> dict[str, FloatArray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=np.float64)
    return {h: body[:, i] for i, h in enumerate(header)}


def brute_always(values: FloatArray, b: int) -> FloatArray:
    """min over [t, min(t + b, n - 1)], one window at a time."""
    n = len(values)
    return np.array([values[t : min(t + b, n - 1) + 1].min() for t in range(n)])


# --------------------------------------------------------------------------------- good input


def test_all_specs_hold_json(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(capsys, "--trace", trace("good.csv"), "--format", "json")
    assert status == 0
    doc = json.loads(out)
    assert set(doc) == {"trace", "samples", "dt", "results"}
    assert doc["trace"] == trace("good.csv")
    assert doc["samples"] == 20
    assert doc["dt"] == pytest.approx(0.1, rel=1e-12)
    assert [r["spec"] for r in doc["results"]] == NAMES
    for r in doc["results"]:
        assert set(r) == {"spec", "robustness", "satisfied"}
        assert r["satisfied"] is True
    by_name = {r["spec"]: r["robustness"] for r in doc["results"]}
    cols = read_columns(trace("good.csv"))
    assert by_name["Bounded"] == (1 - cols["x"][:11]).min()
    p = np.stack([cols["p[0]"], cols["p[1]"]], axis=-1)
    assert by_name["Near"] == pytest.approx((2 - np.linalg.norm(p[:6], axis=-1)).min(), abs=1e-15)
    assert by_name["Past"] == "inf"  # historically[0.1 s, ...] at t = 0: empty window
    # Response = always[0,5]((x >= 0.5) -> eventually[0,3](y <= 0.2)), brute force at t = 0
    x, y = cols["x"], cols["y"]
    inner = [max(-(x[t] - 0.5), max(0.2 - y[t : t + 4])) for t in range(6)]
    assert by_name["Response"] == min(inner)


def test_violation_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(capsys, "--trace", trace("violated.csv"), "--format", "json")
    assert status == 1
    results = {r["spec"]: r for r in json.loads(out)["results"]}
    assert results["Bounded"]["robustness"] == 1 - 1.2
    assert results["Bounded"]["satisfied"] is False
    assert all(results[n]["satisfied"] for n in NAMES if n != "Bounded")


def test_a_trace_with_a_byte_order_mark_reads_like_one_without(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Spreadsheets' "CSV UTF-8" export starts the file with a byte-order mark."""
    marked = tmp_path / "marked.csv"
    marked.write_bytes(b"\xef\xbb\xbf" + Path(trace("violated.csv")).read_bytes())
    plain = run(capsys, "--trace", trace("violated.csv"), "--format", "json")
    status, out, err = run(capsys, "--trace", str(marked), "--format", "json")
    assert status == plain[0] == 1, err
    assert json.loads(out)["results"] == json.loads(plain[1])["results"]


def test_a_trace_from_standard_input(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import io

    plain = run(capsys, "--trace", trace("violated.csv"), "--format", "json")
    monkeypatch.setattr("sys.stdin", io.StringIO(Path(trace("violated.csv")).read_text()))
    status, out, err = run(capsys, "--trace", "-", "--format", "json")
    assert status == 1, err
    doc = json.loads(out)
    assert doc["trace"] == "-" and doc["results"] == json.loads(plain[1])["results"]


def test_signal_out_never_overwrites_the_trace_or_the_spec(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = tmp_path / "run.csv"
    copy.write_bytes(Path(trace("good.csv")).read_bytes())
    for target in (str(copy), SPECS):
        status, _, err = run(capsys, "--trace", str(copy), "--signal-out", target)
        assert status == 2 and "error[cannot-write]" in err, err
    assert copy.read_bytes() == Path(trace("good.csv")).read_bytes()


def test_signal_out_into_a_missing_folder_makes_no_folders(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A typo in --signal-out's folder created the whole tree (write_atomic made its folder),
    though its docstring promised cannot-write (a helper's audit)."""
    target = tmp_path / "typo" / "deeper" / "rho.csv"
    status, _, err = run(capsys, "--trace", trace("good.csv"), "--signal-out", str(target))
    assert status == 2 and "error[cannot-write]" in err, err
    assert not (tmp_path / "typo").exists()


@pytest.mark.parametrize("target", ["/dev/stdout", "/dev/fd/1", "link"])
def test_signal_out_to_standard_output_appends_to_its_file(tmp_path: Path, target: str) -> None:
    """`--signal-out /dev/stdout >> log` renamed the CSV onto `log` (the path resolves to
    it): the log's earlier lines and the summary were gone. It is written through now, also
    through a link to /dev/stdout."""
    if target == "link":
        (tmp_path / "out.csv").symlink_to("/dev/stdout")
        target = str(tmp_path / "out.csv")
    log = tmp_path / "log.txt"
    log.write_text("an earlier line\n")
    with open(log, "a") as fh:
        proc = subprocess.run(
            [sys.executable, "-m", "stlc", "monitor", SPECS, "--trace",
             trace("good.csv"), "--signal-out", target, "--format", "concise"],
            stdout=fh, stderr=subprocess.PIPE, text=True, timeout=60, check=False,
        )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    text = log.read_text()
    assert text.startswith("an earlier line\ntime,"), text
    assert "good.csv:" in text and "robustness" in text


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_signal_out_into_a_fifo_keeps_the_fifo(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A device or FIFO was replaced by a regular file (as root, `/dev/null` too)."""
    import stat
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    status, _, err = run(capsys, "--trace", trace("good.csv"), "--signal-out", str(fifo))
    reader.join(timeout=30)
    assert status == 0, err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got and got[0].startswith("time,")


@pytest.mark.parametrize("fmt", ["full", "concise"])
def test_text_formats(capsys: pytest.CaptureFixture[str], fmt: str) -> None:
    status, out, _ = run(capsys, "--trace", trace("violated.csv"), "--format", fmt)
    assert status == 1
    assert "20 samples" in out
    lines = {line.split()[0]: line for line in out.splitlines()[1:]}
    assert set(lines) == set(NAMES)
    assert "VIOLATED" in lines["Bounded"]
    assert "holds" in lines["Near"]


def test_spec_selection_reads_only_the_signals_it_needs(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """only_x.csv has no y and no p: fine for Bounded alone, a missing column for all."""
    status, out, _ = run(
        capsys, "--trace", trace("only_x.csv"), "--spec", "Bounded", "--format", "json"
    )
    assert status == 0
    assert [r["spec"] for r in json.loads(out)["results"]] == ["Bounded"]
    status, _, err = run(capsys, "--trace", trace("only_x.csv"))
    assert status == 2
    assert "trace-missing-column" in err


def test_signal_out_writes_every_robustness_signal(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out_csv = tmp_path / "rho.csv"
    status, out, _ = run(
        capsys, "--trace", trace("violated.csv"), "--signal-out", str(out_csv), "--format", "json"
    )
    assert status == 1
    rho = read_columns(str(out_csv))
    assert list(rho) == ["time", *NAMES]
    cols = read_columns(trace("violated.csv"))
    np.testing.assert_array_equal(rho["time"], cols["time"])
    # every sample, end-of-trace truncation included
    np.testing.assert_array_equal(rho["Bounded"], brute_always(1 - cols["x"], 10))
    signals = {"x": cols["x"], "y": cols["y"], "p": np.stack([cols["p[0]"], cols["p[1]"]], -1)}
    specs = stlc.api.load(SPECS)
    for name in NAMES:
        np.testing.assert_array_equal(rho[name], specs[name].robustness(signals))
    results = {r["spec"]: r["robustness"] for r in json.loads(out)["results"]}
    assert results["Bounded"] == rho["Bounded"][0]
    assert np.isinf(rho["Past"][0]) and rho["Past"][0] > 0


# ---------------------------------------------------------------------------------- bad input

BAD = [
    ("missing_column.csv", "trace-missing-column", ["`y`"]),
    ("missing_component.csv", "trace-missing-column", ["`p[1]`"]),
    ("extra_column.csv", "trace-extra-column", ["`w`"]),
    ("duplicate_column.csv", "trace-duplicate-column", ["`x`"]),
    # p[00] is p[0] again: the later column won, silently (a helper's audit)
    ("component_written_twice.csv", "trace-duplicate-column", ["`p[00]` repeats `p[0]`"]),
    ("non_numeric.csv", "trace-not-numeric", ["row 5", "`y`", "abc"]),
    ("nan.csv", "trace-nan", ["row 7", "`x`"]),
    ("non_uniform.csv", "trace-non-uniform", ["row 8"]),
    ("decreasing.csv", "trace-time-order", ["row 13"]),
    ("row_length.csv", "trace-row-length", ["row 10"]),
    ("no_time.csv", "trace-no-time", ["`t`"]),
    ("empty.csv", "trace-empty", []),
    ("dt_mismatch.csv", "trace-dt-mismatch", ["0.2", "0.1"]),
    ("short.csv", "trace-too-short", ["`Bounded`", "5 samples"]),
    ("does_not_exist.csv", "trace-unreadable", ["does_not_exist.csv"]),
]


@pytest.mark.parametrize(("fixture", "code", "fragments"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_a_coded_diagnostic(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    fixture: str,
    code: str,
    fragments: list[str],
) -> None:
    out_csv = tmp_path / "rho.csv"
    status, out, err = run(capsys, "--trace", trace(fixture), "--signal-out", str(out_csv))
    assert status == 2
    assert f"error[{code}]" in err
    first = err.splitlines()[0]
    for fragment in fragments:
        assert fragment in first, (fragment, first)
    assert "Traceback" not in err and "internal-error" not in err
    assert not out_csv.exists()
    status, out, err = run(capsys, "--trace", trace(fixture), "--format", "json")
    assert status == 2
    assert [d["code"] for d in json.loads(out)["diagnostics"]] == [code]
    where = LOCATED.get(fixture)
    if where is not None:  # the diagnostic points at the line (and cell) it is about
        d = json.loads(out)["diagnostics"][0]
        assert d["file"] == trace(fixture) and (d["line"], d["column"]) == where, d


#: fixture -> (line, column) of the diagnostic: trace diagnostics had no location at all
LOCATED = {
    "extra_column.csv": (1, 20),
    "duplicate_column.csv": (1, 20),
    "component_written_twice.csv": (1, 20),
    "non_numeric.csv": (5, 14),
    "nan.csv": (7, 5),
    "non_uniform.csv": (8, 1),
    "decreasing.csv": (13, 1),
    "row_length.csv": (10, 1),
    "no_time.csv": (1, 1),
    "missing_column.csv": (1, 1),
}


def _retimed(tmp_path: Path, times: list[str]) -> str:
    """good.csv with its time column replaced by ``times`` (as written)."""
    lines = Path(trace("good.csv")).read_text().splitlines()
    body = [f"{t},{line.split(',', 1)[1]}" for t, line in zip(times, lines[1:], strict=False)]
    path = tmp_path / "retimed.csv"
    path.write_text("\n".join([lines[0], *body]) + "\n")
    return str(path)


def test_rounded_timestamps_are_the_grid_they_stand_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Times written with too few digits (here 0.1 s steps as float32, and with a +-3 ms
    jitter) are within RTAMT's tolerance of a tenth of a step: same values as good.csv."""
    n = len(Path(trace("good.csv")).read_text().splitlines()) - 1
    jitter = [f"{k * 0.1 + (0.003 if k % 3 == 1 else 0.0):.3f}" for k in range(n)]
    f32 = [repr(float(np.float32(k * 0.1))) for k in range(n)]
    _, want, _ = run(capsys, "--trace", trace("good.csv"), "--format", "json")
    for times in (jitter, f32):
        status, out, err = run(capsys, "--trace", _retimed(tmp_path, times), "--format", "json")
        assert status == 0, err
        assert json.loads(out)["results"] == json.loads(want)["results"]


def test_a_dropped_sample_is_named_at_its_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The row after the gap is named, not the first row (whose step differs from the mean)."""
    n = len(Path(trace("good.csv")).read_text().splitlines()) - 1
    times = [f"{(k if k < 12 else k + 1) * 0.1:.1f}" for k in range(n)]  # 1.2 s is missing
    status, _, err = run(capsys, "--trace", _retimed(tmp_path, times))
    assert status == 2 and "error[trace-non-uniform]" in err
    assert "row 14 is 0.2 s after the previous one, the other samples are 0.1 s apart" in err
    # steps each within the tolerance that drift off the grid: half 0.097 s, half 0.103 s
    times = [
        f"{k * 0.097 if k < n // 2 else (n // 2) * 0.097 + (k - n // 2) * 0.103:.4f}"
        for k in range(n)
    ]
    status, _, err = run(capsys, "--trace", _retimed(tmp_path, times))
    assert status == 2 and "off the grid of step" in err, err


def test_a_semicolon_separated_trace_gets_a_hint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Spreadsheets set to a decimal comma export `;`-separated files."""
    semi = tmp_path / "semi.csv"
    semi.write_text(Path(trace("good.csv")).read_text().replace(",", ";"))
    status, _, err = run(capsys, "--trace", str(semi))
    assert status == 2 and "error[trace-no-time]" in err
    assert "separated by ';'" in err, err


def test_a_spec_named_twice_is_evaluated_once(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(
        capsys, "--trace", trace("good.csv"), "--spec", "Near", "--spec", "Near", "--format", "json"
    )
    assert status == 0 and [r["spec"] for r in json.loads(out)["results"]] == ["Near"]


def test_unknown_spec(capsys: pytest.CaptureFixture[str]) -> None:
    status, _, err = run(capsys, "--trace", trace("good.csv"), "--spec", "Bounde")
    assert status == 2
    assert "error[unknown-spec]" in err
    assert "Bounded" in err  # the suggestion


# ------------------------------------------------------------------------- real processes


def _process(*args: str) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, "-m", "stlc", "monitor", SPECS, *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=60,
        check=False,
    )


def test_process_good_and_bad() -> None:
    good = _process("--trace", trace("good.csv"), "--format", "json")
    assert good.returncode == 0, good.stderr
    assert json.loads(good.stdout)["samples"] == 20
    bad = _process("--trace", trace("nan.csv"))
    assert bad.returncode == 2
    assert "error[trace-nan]" in bad.stderr and "Traceback" not in bad.stderr
    assert bad.stdout == ""


def test_api_spec_without_dt(tmp_path: Path) -> None:
    """A signal-only file without `dt`: the API asks for one with a coded error, and an
    explicit dt turns seconds into samples (0.5 s at dt = 0.25 is 2 samples)."""
    path = tmp_path / "nodt.stl"
    path.write_text("signal x: real\nspec Low = always[0, 0.5] (x <= 1)\n")
    specs = stlc.api.load(str(path))
    with pytest.raises(stlc.api.StlcError) as err:
        specs["Low"]
    assert [d.code for d in err.value.diagnostics] == ["trace-dt-mismatch"]
    x = np.array([0.0, 0.5, 2.0, 0.0, 0.0])
    np.testing.assert_array_equal(
        specs.spec("Low", dt=0.25).robustness({"x": x}), brute_always(1 - x, 2)
    )


@pytest.mark.parametrize("dt", [-0.1, 0, 0.0, float("inf"), float("nan"), "x", True])
def test_api_dt_must_be_a_positive_duration(tmp_path: Path, dt: object) -> None:
    path = tmp_path / "nodt.stl"
    path.write_text("signal x: real\nspec Low = always[0, 0.5] (x <= 1)\n")
    with pytest.raises(stlc.api.StlcError) as err:
        stlc.api.load(str(path)).spec("Low", dt=dt)  # type: ignore[arg-type]
    assert [d.code for d in err.value.diagnostics] == ["bad-period"]


@pytest.mark.parametrize("tau", [0.0, -1.0, float("inf"), float("nan")])
def test_api_a_bad_smoothing_temperature_is_refused_when_compiling(
    tmp_path: Path, tau: float
) -> None:
    """It was refused only at the first evaluation, away from the call that gave it."""
    path = tmp_path / "s.stl"
    path.write_text("signal x: real\nspec Low = always[0, 0.5] (x <= 1)\n")
    with pytest.raises(stlc.api.StlcError) as err:
        stlc.api.load(str(path)).spec("Low", dt=0.1, smooth=True, temperature=tau)
    assert [d.code for d in err.value.diagnostics] == ["bad-temperature"]


def test_api_bad_signals_are_coded_and_short_traces_warn(tmp_path: Path) -> None:
    from stlc.robustness.compile import TraceTooShortWarning

    path = tmp_path / "two.stl"
    path.write_text("param dt = 0.1 s\nsignal x: real\nsignal y: real\n"
                    "spec Both = always[0, 1 s] (x <= y)\n")  # fmt: skip
    spec = stlc.api.load(str(path))["Both"]
    for signals in (
        {"x": np.zeros(20)},
        {"x": np.zeros(20), "y": np.zeros(7)},
        # numpy broadcast these silently: y stretched to T = 20, or a [20, 20] result
        {"x": np.zeros(20), "y": np.zeros(1)},
        {"x": np.zeros(20), "y": np.zeros((20, 1))},
        # numpy's own ValueError and IndexError
        {"x": [[0.0, 1.0, 2.0], [0.0, 1.0]], "y": np.zeros((2, 3))},
        {"x": np.float64(1.0), "y": 2.0},
    ):
        for method in (spec.robustness, spec.value):
            with pytest.raises(stlc.api.StlcError) as err:
                method(signals)
            assert [d.code for d in err.value.diagnostics] == ["bad-trace-shape"]
    short = {"x": np.zeros((3, 5)), "y": np.ones((3, 5))}
    with pytest.warns(TraceTooShortWarning, match="has 5 samples but rho\\(0\\) reads 11") as rec:
        assert spec.value(short).shape == (3,)
    assert rec[0].filename == __file__  # the caller's line, not stlc's
    empty = {"x": np.zeros(0), "y": np.zeros(0)}
    with pytest.warns(TraceTooShortWarning, match="has 0 samples"):
        assert spec.robustness(empty).shape == (0,)
    with pytest.raises(stlc.api.StlcError, match="no samples, so rho"):
        spec.value(empty)  # was +-inf for some formulas and numpy's IndexError for others


@pytest.mark.parametrize("op", ["eventually", "always"])
def test_an_unbounded_window_that_opens_after_the_trace_is_too_short(
    tmp_path: Path, capsys: Any, op: str
) -> None:
    """`eventually[5 s, inf]` on a 0.3 s trace was -inf without a word (and `always` +inf,
    "holds"): the window is empty. Unbounded windows that open inside the trace are fine."""
    spec = f"signal x: real\nspec late = {op}[5 s, inf] (x > 0)\nspec now = always (x > 0)\n"
    rows = "time,x\n" + "".join(f"{k / 10},1\n" for k in range(4))
    spec_file, trace = _spec_and_trace(tmp_path, spec, rows)
    assert main(["monitor", spec_file, "--trace", trace, "--spec", "late"]) == 2
    err = capsys.readouterr().err
    assert "error[trace-too-short]" in err and "looks at least 50 samples (5 s) ahead" in err
    assert main(["monitor", spec_file, "--trace", trace, "--spec", "now"]) == 0
    capsys.readouterr()
    late = stlc.api.load(spec_file).spec("late", dt=0.1)
    with pytest.warns(UserWarning, match="opens a window 50 samples ahead"):
        late.robustness({"x": np.ones(4)})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert late.value({"x": np.ones(51)}) == 1.0


def test_api_a_period_too_small_for_a_bound_is_coded(tmp_path: Path) -> None:
    """dt = 1e-320 made `1 s` an infinite number of samples: OverflowError from round()."""
    path = tmp_path / "s.stl"
    path.write_text("signal x: real\nspec a = always[0, 1 s] (x > 0)\n")
    with pytest.raises(stlc.api.StlcError) as err:
        stlc.api.load(str(path)).spec("a", dt=1e-320)
    assert [d.code for d in err.value.diagnostics] == ["interval-too-long"]


def test_api_a_vector_signal_needs_its_component_axis(tmp_path: Path) -> None:
    """A vec2 passed as [T] was reported as a shape mismatch with the other signals."""
    path = tmp_path / "vec.stl"
    path.write_text("param dt = 1 s\nsignal x: real\nsignal p: vec2\n"
                    "spec v = always (norm(p) < 3 and x < 2)\n")  # fmt: skip
    spec = stlc.api.load(str(path))["v"]
    with pytest.raises(
        stlc.api.StlcError, match=r"`p` .* of shape \[3\]; it needs \[\.\.\., T, 2\]"
    ):
        spec.robustness({"x": np.ones(3), "p": np.ones(3)})
    rho = spec.robustness({"x": [1.0, 2.0, 3.0], "p": [[1.0, 1.0]] * 3})  # lists are arrays
    assert rho.tolist() == [-1.0, -1.0, -1.0]


def test_index_by_a_call_is_not_an_interval(tmp_path: Path) -> None:
    """`v[min(i, 1)]` indexes v (its comma sits inside parentheses), while `F[0, 2]` right
    after a name is still the interval of the `eventually` alias."""
    path = tmp_path / "index.stl"
    path.write_text(
        "param dt = 1\nparam i = 0\nsignal v: vec3\n"
        "spec Low = always[0, 2] (v[min(i, 1)] <= 1)\nspec Some = F[0, 2] (v[2] > 0)\n"
    )
    specs = stlc.api.load(str(path))
    v = np.array([[0.5, 9.0, -1.0], [0.2, 9.0, 1.0], [0.1, 9.0, -1.0], [0.0, 9.0, -1.0]])
    np.testing.assert_array_equal(specs["Low"].robustness({"v": v}), brute_always(1 - v[:, 0], 2))
    assert specs["Some"].robustness({"v": v})[0] == 1.0


# the plant of the falsify tests' constant specs (it also declares them; only `plant` is imported)
CONSTANT_SYSTEM = (ROOT / "tests" / "falsify_cli" / "data" / "constant.stl").read_text()


def test_a_spec_without_signals_is_a_constant(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`always true` reads no signal: its robustness is +inf at every sample (and `false`'s
    -inf), with the trace's length."""
    (tmp_path / "plant.stl").write_text(CONSTANT_SYSTEM)
    spec = tmp_path / "k.stl"
    spec.write_text(
        'import plant from "plant.stl"\n'
        "spec konst = always[0, 0.2 s] true\nspec never = always[0, 0.2 s] false\n"
    )
    data = tmp_path / "t.csv"
    data.write_text("time,x,u\n0,0,0\n0.1,0,0\n0.2,0,0\n0.3,0,0\n")
    status = main(["monitor", str(spec), "--trace", str(data), "--format", "json"])
    results = json.loads(capsys.readouterr().out)["results"]
    assert status == 1
    assert [(r["robustness"], r["satisfied"]) for r in results] == [("inf", True), ("-inf", False)]
    out = tmp_path / "rho.csv"
    main(["monitor", str(spec), "--trace", str(data), "--signal-out", str(out)])
    columns = read_columns(str(out))
    assert np.all(columns["konst"] == np.inf) and np.all(columns["never"] == -np.inf)
    assert columns["time"].shape == (4,)
    # --signal-out never replaces a file the spec imports either
    status = main(
        ["monitor", str(spec), "--trace", str(data), "--signal-out", str(tmp_path / "plant.stl")]
    )
    assert status == 2 and "error[cannot-write]" in capsys.readouterr().err
    assert (tmp_path / "plant.stl").read_text() == CONSTANT_SYSTEM


def test_an_undefined_predicate_is_a_diagnostic_not_nan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`log(x - 5)` below x = 5 is NaN: monitor reports where (exit 2), never `NaN` in JSON."""
    spec, data = _spec_and_trace(
        tmp_path,
        "param dt = 0.1 s\nsignal x: real\nspec l = always[0, 0.2 s] log(x - 5) > 0\n",
        "time,x\n0,6\n0.1,7\n0.2,4\n",
    )
    status = main(["monitor", spec, "--trace", data, "--format", "json"])
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert status == 2 and diag["code"] == "undefined-robustness"
    assert "from t = 0.2 s (sample 2)" in diag["message"] and diag["line"] == 3
    # the same verdict when the whole robustness signal is computed for --signal-out (the
    # bounded window's moving minimum must not skip the NaN)
    out = tmp_path / "rho.csv"
    args = ["monitor", spec, "--trace", data, "--format", "json"]
    status = main([*args, "--signal-out", str(out)])
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert status == 2 and diag["code"] == "undefined-robustness" and not out.exists()


@pytest.mark.parametrize(
    ("formula", "sample"),
    [
        ("eventually[2, 3 s] (log(y) > 0)", 3),  # log(y) is NaN at 1 (unread) and 3
        ("(x > -5) until[0, 4 s] (log(y) > 0 and x > 0)", 1),
        ("always[0, 4 s] (x > 0 or log(y) > 5)", 1),
        ("(sqrt(x) > 0) since[0, 1 s] (y > 0) or eventually[3, 4 s] (log(y) > 0)", 3),
    ],
)
def test_an_undefined_robustness_names_a_sample_the_spec_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], formula: str, sample: int
) -> None:
    """It named the first NaN predicate sample, which the spec may never read."""
    spec, data = _spec_and_trace(
        tmp_path,
        f"param dt = 1 s\nsignal x: real\nsignal y: real\nspec u = {formula}\n",
        "time,x,y\n0,-1,2\n1,-1,-1\n2,1,0\n3,-1,-2\n4,1,1\n",
    )
    assert main(["monitor", spec, "--trace", data, "--format", "json"]) == 2
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert diag["code"] == "undefined-robustness"
    assert f"from t = {sample} s (sample {sample})" in diag["message"], diag["message"]


def test_a_nan_the_spec_never_reads_leaves_the_verdict_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`sqrt(x)` is NaN at t = 0, which `since[0, 1]` does not read at t = 0 (its left operand
    holds on (t', t], empty there): monitor said `holds` (robustness 2) without --signal-out
    and undefined-robustness with it."""
    spec, data = _spec_and_trace(
        tmp_path,
        "param dt = 1 s\nsignal x: real\nsignal y: real\n"
        "spec s = (sqrt(x) > 0) since[0, 1 s] (y > 0)\n",
        "time,x,y\n0,-1,2\n1,1,0\n2,1,0\n",
    )
    args = ["monitor", spec, "--trace", data, "--format", "json"]
    out = tmp_path / "rho.csv"
    for extra in ([], ["--signal-out", str(out)]):
        assert main([*args, *extra]) == 0
        (result,) = json.loads(capsys.readouterr().out)["results"]
        assert result["robustness"] == 2.0
    assert read_columns(str(out))["s"].tolist() == [2.0, 1.0, 0.0]


def test_an_exact_equality_scores_zero_not_minus_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`k == 2` where k is 2 scores -|k - 2| = -0.0, which printed as `-0` and `-0.0`."""
    spec, data = _spec_and_trace(
        tmp_path, "param dt = 1 s\nsignal k: int\nspec e = k == 2\n", "time,k\n0,2\n1,3\n"
    )
    out = tmp_path / "rho.csv"
    assert main(["monitor", spec, "--trace", data, "--format", "concise"]) == 0
    assert "robustness +0  holds" in capsys.readouterr().out
    argv = ["monitor", spec, "--trace", data, "--signal-out", str(out)]
    assert main([*argv, "--format", "json"]) == 0
    value = json.loads(capsys.readouterr().out)["results"][0]["robustness"]
    assert value == 0.0 and math.copysign(1.0, value) == 1.0
    assert out.read_text().splitlines()[1] == "0,0.0"


def test_a_quoted_header_reads_like_a_plain_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Spreadsheets may quote header cells: `"time","x",...` names the same columns."""
    lines = Path(trace("good.csv")).read_text().splitlines(keepends=True)
    quoted = tmp_path / "quoted.csv"
    quoted.write_text(
        ",".join(f'"{h}"' for h in lines[0].strip().split(",")) + "\n" + "".join(lines[1:])
    )
    plain = run(capsys, "--trace", trace("good.csv"), "--format", "json")
    again = run(capsys, "--trace", str(quoted), "--format", "json")
    assert again[0] == plain[0] == 0
    assert json.loads(again[1])["results"] == json.loads(plain[1])["results"]
    comma = tmp_path / "comma.csv"
    comma.write_text(lines[0].strip() + ",\n" + "".join(line.strip() + ",\n" for line in lines[1:]))
    status, _, err = run(capsys, "--trace", str(comma))
    assert status == 2 and "the header ends with a comma" in err
    # quoted cells too, every one or some
    cells = tmp_path / "cells.csv"
    body = [
        ",".join(f'"{c}"' if i % 2 else c for i, c in enumerate(line.strip().split(",")))
        for line in lines[1:]
    ]
    cells.write_text(lines[0] + "\n".join(body) + "\n")
    again = run(capsys, "--trace", str(cells), "--format", "json")
    assert again[0] == 0 and json.loads(again[1])["results"] == json.loads(plain[1])["results"]


def test_digit_separators_are_not_numbers_and_signal_out_needs_a_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Python's float() reads `1_000`; a CSV cell like that is a typo, not a thousand. And
    `--signal-out -` is refused (stdout carries the report) rather than creating a file `-`."""
    lines = Path(trace("good.csv")).read_text().splitlines(keepends=True)
    bad = tmp_path / "sep.csv"
    bad.write_text(lines[0] + lines[1] + "0.1,1_0,0.1,0.1,0.95\n" + "".join(lines[3:]))
    status, _, err = run(capsys, "--trace", str(bad))
    assert status == 2 and "error[trace-not-numeric]" in err and "row 3, column `x`: `1_0`" in err
    monkeypatch.chdir(tmp_path)
    status, _, err = run(capsys, "--trace", trace("good.csv"), "--signal-out", "-")
    assert status == 2 and "error[cannot-write]" in err and not (tmp_path / "-").exists()


def test_api_iterates_over_specs_and_assumptions(tmp_path: Path) -> None:
    system = "system p {\n  param dt = 0.1 s\n  state x: real\n  input u: real in [0, 1]\n"
    system += "  dynamics discrete(dt) {\n    x' = x + u\n  }\n}\n"
    path = tmp_path / "a.stl"
    path.write_text(system + "spec s = x > 0\nassume calm on p = always[0, 0.1 s] (u < 0.9)\n")
    specs = stlc.api.load(str(path))
    assert (list(specs), len(specs), "calm" in specs) == (["s", "calm"], 2, True)
    only = tmp_path / "b.stl"
    only.write_text(system + "assume calm on p = always[0, 0.1 s] (u < 0.9)\n")
    rho = stlc.api.load(str(only)).robustness({"u": np.array([0.5, 0.7])})
    np.testing.assert_allclose(rho, [0.2, 0.2])
    with pytest.raises(stlc.api.StlcError) as err:  # two of them: which one?
        specs.robustness({"x": np.zeros(3), "u": np.zeros(3)})
    assert [d.code for d in err.value.diagnostics] == ["ambiguous-spec"]
    assert "`s`, `calm`" in str(err.value)
    # an unknown name is the coded unknown-spec, and still the KeyError of a Mapping
    with pytest.raises(stlc.api.UnknownSpecError) as unknown:
        specs["clam"]
    assert isinstance(unknown.value, KeyError) and "nope" not in specs
    assert unknown.value.diagnostics[0].code == "unknown-spec"
    assert unknown.value.diagnostics[0].help == "did you mean `calm`?"
    assert str(unknown.value) == "[unknown-spec] no spec or assumption named `clam`"


def test_api_spec_without_signals_takes_the_shape_of_those_passed(tmp_path: Path) -> None:
    """`always[0, 0.2 s] (1 < 2)` reads no signal: its shape [..., T] comes from any signal
    passed, less a vector's component axis; passing none is a coded error."""
    path = tmp_path / "k.stl"
    path.write_text(
        "param dt = 0.1 s\nsignal x: real\nsignal p: vec2\n"
        "spec k = always[0, 0.2 s] (1 < 2)\nspec t = true\n"
    )
    specs = stlc.api.load(str(path))
    np.testing.assert_array_equal(specs["k"].robustness({"x": np.zeros((2, 5))}), np.ones((2, 5)))
    np.testing.assert_array_equal(specs["k"].value({"p": np.zeros((3, 5, 2))}), np.ones(3))
    assert specs["t"].robustness({"p": np.zeros((4, 2))}).shape == (4,)
    with pytest.raises(stlc.api.StlcError) as err:
        specs["k"].value({})
    assert [d.code for d in err.value.diagnostics] == ["bad-trace-shape"]


def test_a_json_run_that_fails_lists_the_warnings_it_printed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A warning (here a state without equation) printed before a trace error is in the JSON
    diagnostics too, as when the file itself has an error."""
    spec = tmp_path / "w.stl"
    spec.write_text(
        "system p {\n  param dt = 0.1 s\n  state x: real\n  state m: real\n"
        "  input u: real in [0, 1]\n  dynamics discrete(dt) {\n    x' = x + u\n  }\n}\n"
        "spec s on p = x > 0\n"
    )
    data = tmp_path / "t.csv"
    data.write_text("time,m\n0,0\n0.1,0\n")
    status = main(["monitor", str(spec), "--trace", str(data), "--format", "json"])
    out, err = capsys.readouterr()
    codes = [d["code"] for d in json.loads(out)["diagnostics"]]
    assert status == 2 and codes == ["state-without-equation", "trace-missing-column"]
    assert "warning[state-without-equation]" in err  # and on stderr, as it was printed


@pytest.mark.parametrize(
    ("column", "cell", "fragment"),
    [
        ("g", "2", "a member's index, 0 to 1 (low, high)"),
        ("g", "0.5", "a member's index"),
        ("n", "1.5", "an integer"),
        ("n", "inf", "an integer"),  # inf == round(inf): it passed as an integer
        ("b", "0.3", "0 (false) or 1 (true)"),
    ],
)
def test_a_cell_outside_its_type_is_a_coded_diagnostic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], column: str, cell: str, fragment: str
) -> None:
    """Modes are member indices, ints integers, bools 0 or 1: anything else was read as a
    value no signal of the type has (a mode 7, a bool 0.3 that counted as true)."""
    spec = tmp_path / "ty.stl"
    spec.write_text(
        "param dt = 1 s\ntype Gear = enum { low, high }\n"
        "signal g: Gear\nsignal n: int\nsignal b: bool\n"
        "spec s = always[0, 1] (g == high and n >= 1 and b)\n"
    )
    cells = {"g": "1", "n": "2", "b": "1"}
    good = "time,g,n,b\n" + "".join(f"{t},1,2,1\n" for t in range(3))
    data = tmp_path / "t.csv"
    data.write_text(good)
    assert main(["monitor", str(spec), "--trace", str(data)]) == 0
    cells[column] = cell
    data.write_text(good + f"3,{cells['g']},{cells['n']},{cells['b']}\n")
    status = main(["monitor", str(spec), "--trace", str(data)])
    err = capsys.readouterr().err
    assert status == 2 and "error[trace-bad-value]" in err
    assert f"row 5, column `{column}` is {cell}" in err and fragment in err


def test_a_mode_may_be_written_by_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A hand-written trace with `high` in a mode's column was trace-not-numeric, whose help
    said only that every cell is a number. A member's name is read as its index; another
    word is still refused, and the help names the members."""
    spec = tmp_path / "ty.stl"
    spec.write_text(
        "param dt = 1 s\ntype Gear = enum { low, high }\nsignal g: Gear\nsignal n: int\n"
        "spec s = always[0, 2] (g == high)\nspec e = eventually[0, 2] (g == low)\n"
    )
    data = tmp_path / "t.csv"
    data.write_text('time,g,n\n0,high,1\n1, "high" ,2\n2,1,3\n')
    assert main(["monitor", str(spec), "--trace", str(data), "--format", "json"]) == 1
    results = {r["spec"]: r["satisfied"] for r in json.loads(capsys.readouterr().out)["results"]}
    assert results == {"s": True, "e": False}
    data.write_text("time,g,n\n0,high,1\n1,hgih,2\n2,low,3\n")
    assert main(["monitor", str(spec), "--trace", str(data)]) == 2
    err = capsys.readouterr().err
    assert "`hgih` is not a number nor a member's name" in err
    assert "`g` holds a member of low, high, by name or index" in err
    data.write_text("time,g,n\n0,high,low\n1,high,2\n2,low,3\n")  # n is no enum
    assert main(["monitor", str(spec), "--trace", str(data)]) == 2
    assert "`low` is not a number\n" in capsys.readouterr().err


def test_one_sample_without_a_declared_period(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One sample gives no period: a window in seconds is trace-too-short, not an interval
    off the grid of a 1 s period the user never declared; a spec without windows is fine."""
    spec = tmp_path / "one.stl"
    spec.write_text("signal x: real\nspec w = always[0, 0.2 s] (x > 0)\nspec now = x > 0\n")
    data = tmp_path / "t.csv"
    data.write_text("time,x\n0,1\n")
    status = main(["monitor", str(spec), "--trace", str(data), "--spec", "w"])
    err = capsys.readouterr().err
    assert status == 2 and "error[trace-too-short]" in err and "no sampling period" in err
    assert main(["monitor", str(spec), "--trace", str(data), "--spec", "now"]) == 0


def test_an_imported_param_or_let_means_what_it_means_in_its_own_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`derived = base * 3` in lib.stl reads lib's `base` (2), not the importer's (100), and
    an imported param may be used by the importer's own params."""
    (tmp_path / "lib.stl").write_text(
        "param base = 2\nparam derived = base * 3\nlet dl = base + 1\n"
    )
    spec = tmp_path / "use.stl"
    spec.write_text(
        'import derived, dl from "lib.stl"\nparam base = 100\nparam more = derived + 1\n'
        "signal s: real\nspec a = s > derived\nspec b = s > dl\nspec c = s > more\n"
    )
    data = tmp_path / "t.csv"
    data.write_text("time,s\n0,7\n0.1,7\n")
    status = main(["monitor", str(spec), "--trace", str(data), "--format", "json"])
    results = json.loads(capsys.readouterr().out)["results"]
    assert status == 0
    assert [r["robustness"] for r in results] == [1.0, 4.0, 0.0]


@pytest.mark.parametrize(
    ("lib_dt", "main_dt"), [(None, None), (None, "1 s"), ("1 s", "0.5 s"), ("0.5 s", "1 s")]
)
def test_a_named_spec_is_lowered_at_the_period_of_the_spec_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], lib_dt: str | None, main_dt: str | None
) -> None:
    """`spec top = base` pasted base in with its windows counted in samples of base's own
    file's period (or all zero when that declares none): top was violated where base held."""
    decl = "" if lib_dt is None else f"param dt = {lib_dt}\n"
    (tmp_path / "lib.stl").write_text(
        decl + "signal x: real\nspec base = eventually[0, 2] (x > 0)\n"
    )
    decl = "" if main_dt is None else f"param dt = {main_dt}\n"
    spec = tmp_path / "main.stl"
    spec.write_text(
        f'import base from "lib.stl"\n{decl}spec top = base\nspec top2 = always[0, 1] base\n'
    )
    step = 0.5 if main_dt == "0.5 s" else 1.0
    n = round(3 / step) + 1  # samples 0 .. 3 s; x > 0 only at t = 2 s
    rows = "".join(f"{k * step:g},{5 if k * step == 2 else -1}\n" for k in range(n))
    data = tmp_path / "t.csv"
    data.write_text("time,x\n" + rows)
    # base itself is lowered at its own file's period, which may not be the trace's
    chosen = ["--spec", "top", "--spec", "top2"]
    status = main(["monitor", str(spec), "--trace", str(data), *chosen, "--format", "json"])
    results = json.loads(capsys.readouterr().out)["results"]
    assert status == 0, results
    assert [(r["spec"], r["robustness"]) for r in results] == [("top", 5.0), ("top2", 5.0)]
    lowered = stlc.api.load(str(spec)).spec("top", dt=0.5)
    assert lowered.value({"x": np.array([-1, -1, -1, -1, 5, -1.0])}) == 5.0


def test_columns_no_chosen_spec_reads_are_not_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """falsify writes every state, and one the spec does not read may be NaN (`y' = sqrt(x)`
    for x < 0): monitor refused its own counterexample with trace-nan. A vector column with
    only some components, read by no chosen spec, was an internal error (KeyError)."""
    spec, data = _spec_and_trace(
        tmp_path,
        "param dt = 1 s\nsignal x: real\nsignal y: real\nsignal p: vec2\n"
        "spec a = always[0, 1 s] (x <= 2)\nspec b = always[0, 1 s] (p[0] <= 2)\n",
        "time,x,y,p[0]\n0,1,nan,3\n1,1,nan,3\n",
    )
    assert main(["monitor", spec, "--trace", data, "--spec", "a", "--format", "json"]) == 0
    (result,) = json.loads(capsys.readouterr().out)["results"]
    assert result["robustness"] == 1.0
    assert main(["monitor", spec, "--trace", data, "--spec", "b"]) == 2
    assert "error[trace-missing-column]" in capsys.readouterr().err
    (tmp_path / "t.csv").write_text("time,x,y,p[0],p[1]\n0,1,nan,3,0\n1,1,2,3,0\n")
    assert main(["monitor", spec, "--trace", data]) == 1  # b is violated; no spec reads y
    assert "error[trace-nan]" not in capsys.readouterr().err
    (tmp_path / "t.csv").write_text("time,x,y,p[0],p[1]\n0,nan,0,3,0\n1,1,2,3,0\n")
    assert main(["monitor", spec, "--trace", data, "--spec", "a"]) == 2  # a reads x
    assert "error[trace-nan]" in capsys.readouterr().err


def test_kron_is_the_kronecker_product_whatever_the_dimensions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`[1, x, x] * [1, w]` (vec3 by vec3) is componentwise; kron(...) is the 9-vector."""
    spec = tmp_path / "k.stl"
    spec.write_text(
        "param dt = 0.1 s\nsignal w: vec2\nsignal x: real\n"
        "let f = kron([1, x, x], [1, w])\nlet c = [1, x, x] * [1, w]\n"
        "spec k = f[5] > 0\nspec m = c[2] > 0\nspec s = kron(2, w)[1] > 0\n"
    )
    data = tmp_path / "t.csv"
    data.write_text("time,w[0],w[1],x\n0,1,2,3\n")
    status = main(["monitor", str(spec), "--trace", str(data), "--format", "json"])
    results = json.loads(capsys.readouterr().out)["results"]
    assert status == 0
    # f[5] = x * w[1] = 6; c[2] = x * w[1] = 6 too, but c has 3 components; 2 * w[1] = 4
    assert [r["robustness"] for r in results] == [6.0, 6.0, 4.0]
    spec.write_text(spec.read_text().replace("c[2] > 0", "c[5] > 0"))
    assert main(["monitor", str(spec), "--trace", str(data)]) == 2
    assert "error[" in capsys.readouterr().err


def test_lookup_tables_interpolate_and_hold_their_border(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """interp1 against np.interp and interp2 against scipy's bilinear RegularGridInterpolator
    on points inside, on and outside the grid (outside: the nearest border value)."""
    from scipy.interpolate import RegularGridInterpolator

    xs, ys = [0.0, 1.0, 2.5], [-1.0, 0.0, 10.0, 11.0]
    zs = np.arange(12.0).reshape(3, 4) ** 1.5
    rows = ", ".join("[" + ", ".join(f"{float(v)!r}" for v in row) + "]" for row in zs)
    spec = tmp_path / "lut.stl"
    spec.write_text(
        "param dt = 0.1 s\nsignal x: real\nsignal y: real\n"
        f"let z = interp2(x, y, {xs}, {ys}, [{rows}])\n"
        f"let w = interp1(x, {xs}, [3, -1, 4])\n"
        "spec two = always (z > -100)\nspec one = always (w > -100)\n"
    )
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-1, 3.5, 40), xs, [0.5, -5.0]])
    y = np.concatenate([rng.uniform(-2, 12, 40), ys[:3], [20.0, -9.0]])
    data = tmp_path / "t.csv"
    data.write_text(
        "time,x,y\n"
        + "".join(
            f"{k / 10!r},{float(a)!r},{float(b)!r}\n"
            for k, (a, b) in enumerate(zip(x, y, strict=True))
        )
    )
    out = tmp_path / "rho.csv"
    status = main(["monitor", str(spec), "--trace", str(data), "--signal-out", str(out)])
    capsys.readouterr()
    assert status == 0
    got = read_columns(str(out))
    oracle = RegularGridInterpolator((xs, ys), zs, method="linear")
    clamped = np.stack([np.clip(x, xs[0], xs[-1]), np.clip(y, ys[0], ys[-1])], axis=1)
    # robustness of always(f > -100) at each sample is min over the rest of f + 100
    want = np.minimum.accumulate((oracle(clamped) + 100.0)[::-1])[::-1]
    np.testing.assert_allclose(got["two"], want, rtol=0, atol=1e-9)
    want1 = np.minimum.accumulate((np.interp(x, xs, [3, -1, 4]) + 100.0)[::-1])[::-1]
    np.testing.assert_allclose(got["one"], want1, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        ("interp2(x, x, [0, 1], [0, 1], [1, 2, 3])", "zs has 3 entries, not 2 x 2 = 4"),
        ("interp2(x, x, [0, 1], [1, 0], [1, 2, 3, 4])", "strictly increasing ys"),
        ("interp2(x, x, [0], [0, 1], [1, 2])", "xs has 1 entry"),
        ("interp2(x, [0, 1], [0, 1], [1, 2, 3, 4])", "takes 5 arguments"),
        ("interp2(x, x, [0, x], [0, 1], [1, 2, 3, 4])", "must be known when the file"),
    ],
)
def test_a_malformed_lookup_table_is_located(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], call: str, message: str
) -> None:
    spec = tmp_path / "lut.stl"
    spec.write_text(f"signal x: real\nspec a = {call} > 0\n")
    assert main(["compile", str(spec)]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "lut.stl:2:" in err


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            "interp2(x, x, [0, 1, 2], [0, 1], [[0, 1, 2], [10, 11, 12]])",
            "zs has 2 rows for 3 xs",
        ),
        ("interp2(x, x, [0, 1], [0, 1], [[1, 2, 3], [4]])", "row 1 of `interp2`'s zs has 3"),
    ],
)
def test_a_table_written_by_rows_must_have_the_grid_s_shape(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], call: str, message: str
) -> None:
    """A transposed or ragged nested table has the right number of entries in total, and was
    read silently in the wrong places."""
    spec = tmp_path / "lut.stl"
    spec.write_text(f"signal x: real\nspec a = {call} > 0\n")
    assert main(["compile", str(spec)]) == 2
    err = capsys.readouterr().err
    assert "error[dimension-mismatch]" in err and message in err


def test_an_infinite_table_entry_of_weight_zero_adds_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """0 * inf in the bilinear blend made a grid point next to an infinite entry NaN."""
    spec = tmp_path / "lut.stl"
    spec.write_text(
        "param dt = 1\nparam cap = inf\nsignal x: real\nsignal y: real\n"
        "spec a = interp2(x, y, [0, 1], [0, 1], [[0, cap], [1, 3]]) >= 0\n"
    )
    data = tmp_path / "t.csv"
    data.write_text("time,x,y\n0,0,0\n1,0.5,0\n2,0,1\n3,1,0.5\n")
    out = tmp_path / "rho.csv"
    assert main(["monitor", str(spec), "--trace", str(data), "--signal-out", str(out)]) == 0
    capsys.readouterr()
    # the robustness of a bare predicate at each sample is its value there
    assert list(read_columns(str(out))["a"]) == [0.0, 0.5, np.inf, 2.0]


def test_a_file_level_let_of_a_condition_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`let e = x <= y` read by `spec s = e` scored +-inf (a bool's robustness) instead of
    y - x; inside a system it is already a type error."""
    spec = tmp_path / "l.stl"
    spec.write_text("signal x: real\nsignal y: real\nlet e = x <= y\nspec s = e\n")
    assert main(["compile", str(spec)]) == 2
    err = capsys.readouterr().err
    assert "error[type-mismatch]: let `e` is a condition" in err and "l.stl:3:9" in err


def _period(tmp_path: Path, capsys: pytest.CaptureFixture[str], spec: str, times: Any) -> Any:
    """Monitor ``spec`` over a trace of x = 1 at ``times`` (written as given): the inferred
    ``dt`` (the run holding, exit 0), or the message of the one diagnostic (exit 2)."""
    path, data = _spec_and_trace(tmp_path, spec, "time,x\n" + "".join(f"{t},1\n" for t in times))
    status = main(["monitor", path, "--trace", data, "--format", "json"])
    out = json.loads(capsys.readouterr().out)
    assert status == (0 if "dt" in out else 2), out
    return out["dt"] if "dt" in out else out["diagnostics"][0]["message"]


def test_absolute_timestamps_give_the_period_they_stand_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Unix-time stamps (1.7e9 s, written as %.1f) made the inferred dt 0.100000005 s, so a
    0.5 s bound was interval-off-grid; a true period of 0.1000001 s is kept as it is."""
    spec = "signal x: real\nspec a = always[0, 0.5 s] (x > 0)\n"
    unix = [f"{1_700_000_000.0 + 0.1 * k:.1f}" for k in range(20)]
    assert _period(tmp_path, capsys, spec, unix) == 0.1
    odd = [repr(k * 0.1000001) for k in range(20)]
    assert "not a multiple of dt = 0.1000001 s" in _period(tmp_path, capsys, spec, odd)


@pytest.mark.parametrize(
    "write", [lambda k: f"{k / 30:.3f}", lambda k: repr(float(np.float32(k / 30)))]
)
def test_a_30_hz_trace_written_rounded_has_the_period_one_thirtieth(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], write: Any
) -> None:
    """30 Hz timestamps in milliseconds (0.033, 0.067, ...) or as float32 were read as
    0.03333 s, of which a 1 s bound is not a whole multiple (interval-off-grid); they stand
    for 1/30 s. Exact timestamps 0.0333 s apart keep 0.0333 s."""
    spec = "signal x: real\nspec a = always[0, 1] (x > 0)\n"
    assert _period(tmp_path, capsys, spec, map(write, range(61))) == 1 / 30
    exact = [f"{k * 0.0333:.4f}" for k in range(61)]
    assert "not a multiple of dt = 0.0333 s" in _period(tmp_path, capsys, spec, exact)


def test_a_decimal_step_in_milliseconds_is_not_taken_for_a_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """0.0055 s steps written as %.3f fit 1/182 s too; the decimal, with fewer digits than
    the rate, is the period. A subnormal step (1e-310 s) has no rate (it overflowed)."""
    spec = "signal x: real\nspec a = always[0, 0.11] (x > 0)\n"
    ms = [f"{k * 0.0055:.3f}" for k in range(61)]
    assert _period(tmp_path, capsys, spec, ms) == 0.0055
    spec = "signal x: real\nspec a = always (x > 0)\n"
    assert _period(tmp_path, capsys, spec, ["0", "1e-310", "2e-310"]) == 1e-310


def test_a_look_ahead_of_one_sample_is_singular(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`looks 1 samples (1 s) ahead` (a helper's audit)."""
    spec = tmp_path / "one.stl"
    spec.write_text("param dt = 1 s\nsignal x: real\nspec s = eventually[0, 1] (x > 0)\n")
    data = tmp_path / "t.csv"
    data.write_text("time,x\n0,1\n")
    assert main(["monitor", str(spec), "--trace", str(data)]) == 2
    assert "looks 1 sample (1 s) ahead" in capsys.readouterr().err


def test_every_interval_off_the_trace_s_grid_is_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With the period taken from the trace, only the first spec's bad interval was reported
    (a declared `param dt` reported them all)."""
    spec = tmp_path / "off.stl"
    spec.write_text(
        "signal x: real\nspec a = always[0, 0.15] (x > 0)\n"
        "spec b = historically[0.05, 0.1] (x > 0)\nspec ok = always[0, 0.2] (x > 0)\n"
    )
    data = tmp_path / "t.csv"
    data.write_text("time,x\n" + "".join(f"{t / 10},1\n" for t in range(5)))
    assert main(["monitor", str(spec), "--trace", str(data), "--format", "json"]) == 2
    diags = json.loads(capsys.readouterr().out)["diagnostics"]
    assert [(d["code"], d["line"]) for d in diags] == [
        ("interval-off-grid", 2),
        ("interval-off-grid", 3),
    ]


def test_a_member_named_like_a_number_is_the_member(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`enum { off, nan }`: `nan` read as member 1 in a trace that also held `off`, and as
    a missing value (trace-nan) in one that did not. (`inf` is a reserved word, refused as
    a member: bad-enum.)"""
    spec = tmp_path / "e.stl"
    spec.write_text(
        "param dt = 1 s\ntype M = enum { off, nan }\nsignal m: M\n"
        "spec s = always[0, 2] (m == nan)\n"
    )
    data = tmp_path / "t.csv"
    for cells in (("nan", "nan", "nan"), ("nan", "1", "nan")):
        data.write_text("time,m\n" + "".join(f"{t},{c}\n" for t, c in enumerate(cells)))
        assert main(["monitor", str(spec), "--trace", str(data)]) == 0, capsys.readouterr()


TWO_PERIODS = """system a {
  param dt = 0.1 s
  state x: real
  dynamics discrete(dt) { x' = x }
}
system b {
  param dt = 0.2 s
  state x: real
  dynamics discrete(dt) { x' = x }
}
spec sa on a = always[0, 1 s] (x < 0.5)
spec sb on b = always[0, 1 s] (x < 0.5)
"""


@pytest.mark.parametrize(
    "chosen", [[], ["--spec", "sa", "--spec", "sb"], ["--spec", "sb", "--spec", "sa"]]
)
def test_specs_of_two_periods_cannot_share_a_trace(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], chosen: list[str]
) -> None:
    """Only the first chosen spec's dt was checked: `sb` (0.2 s) was evaluated on a 0.1 s
    trace, its 1 s window read as 10 samples, and reported violated."""
    rows = "time,x\n" + "".join(f"{k / 10},{0.9 if k == 7 else 0}\n" for k in range(11))
    spec, csv_path = _spec_and_trace(tmp_path, TWO_PERIODS, rows)
    assert main(["monitor", spec, "--trace", csv_path, *chosen]) == 2
    err = capsys.readouterr().err
    assert "error[trace-dt-mismatch]" in err and "one trace has one sampling period" in err
    assert main(["monitor", spec, "--trace", csv_path, "--spec", "sa"]) == 1
    assert main(["monitor", spec, "--trace", csv_path, "--spec", "sb"]) == 2


def test_api_satisfied_and_specs_robustness_warn_at_the_caller_and_refuse_non_mappings(
    tmp_path: Path,
) -> None:
    """Through satisfied() and Specs.robustness() the short-trace warning pointed at api.py;
    a list of arrays or None failed inside numpy (ValueError, TypeError); a numpy integer dt
    was bad-period; and an unbounded spec's repr said `horizon=None s`."""
    from stlc.robustness.compile import TraceTooShortWarning

    path = tmp_path / "one.stl"
    path.write_text("param dt = 0.1 s\nsignal x: real\nspec Low = always[0, 1 s] (x <= 1)\n")
    specs = stlc.api.load(str(path))
    short = {"x": np.zeros(5)}
    with pytest.warns(TraceTooShortWarning) as rec:
        specs["Low"].satisfied(short)
    assert rec[0].filename == __file__
    with pytest.warns(TraceTooShortWarning) as rec:
        specs.robustness(short)
    assert rec[0].filename == __file__
    for bad in ([np.zeros(20)], None):
        with pytest.raises(stlc.api.StlcError) as err:
            specs["Low"].robustness(bad)  # type: ignore[arg-type]
        assert [d.code for d in err.value.diagnostics] == ["bad-trace-shape"]
    with pytest.raises(stlc.api.StlcError, match="holds complex numbers"):
        specs["Low"].robustness({"x": np.zeros(20) + 1j})  # numpy's ComplexWarning before
    assert specs.spec("Low", dt=np.int64(1)).dt == 1.0
    path.write_text("param dt = 0.1 s\nsignal x: real\nspec Ever = always (x <= 1)\n")
    assert "horizon=unbounded" in repr(stlc.api.load(str(path))["Ever"])
