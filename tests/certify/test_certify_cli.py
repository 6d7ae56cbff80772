"""`stlc certify`: the command's run function directly, and through `stlc.cli.main`."""

from __future__ import annotations

import argparse
import json

import pytest

from stlc import certify
from stlc.cli import main
from stlc.commands import certify as command
from stlc.diagnostics import StlcError


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="stlc")
    command.register(parser.add_subparsers())
    return parser.parse_args(["certify", *argv])


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    args = _parse(argv)
    status = args.run(args)
    return status, capsys.readouterr().out


def test_json_certificates(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--samples", "1000", "--dim", "50", "--beta", "1e-6", "--support", "5"]
    argv += ["--holdout-violations", "3", "--holdout-samples", "1000", "--format", "json"]
    status, out = _run(argv, capsys)
    assert status == 0
    data = json.loads(out)
    assert data["inputs"]["samples"] == 1000 and data["inputs"]["beta"] == 1e-6
    certs = data["certificates"]
    assert certs["a_priori"]["eps"] == certify.a_priori_eps(1000, 50, 1e-6)
    assert certs["paper"]["eps"] == certify.paper_eps(1000, 50, 1e-6)
    assert certs["wait_and_judge"]["eps"] == certify.wait_and_judge_eps(1000, 5, 1e-6)
    assert certs["holdout"]["eps"] == certify.holdout_eps(1000, 3, 1e-6)
    assert certs["holdout"]["violations"] == 3  # as in check's report.json
    assert abs(certs["a_priori"]["eps"] - 0.08915172419254827) < 1e-7
    assert abs(certs["wait_and_judge"]["eps"] - 0.028927967528828646) < 1e-7
    assert data["samples_needed"] is None


def test_json_samples_needed(capsys: pytest.CaptureFixture[str]) -> None:
    status, out = _run(
        ["--eps", "0.01", "--beta", "1e-6", "--dim", "92", "--format", "json"], capsys
    )
    assert status == 0
    data = json.loads(out)
    assert all(v is None for v in data["certificates"].values())
    a_priori = data["samples_needed"]["a_priori"]
    assert a_priori["exact"] == certify.min_samples(0.01, 92, 1e-6) == 14472
    assert a_priori["explicit"] == 21164
    assert a_priori["saving_percent"] == pytest.approx(100 * (21164 - 14472) / 21164)
    paper = data["samples_needed"]["paper"]
    assert paper["p"] == 92 and paper["helly_dim"] == 95
    assert paper["exact"] == certify.min_samples(0.01, 95, 1e-6)


def test_full_table(capsys: pytest.CaptureFixture[str]) -> None:
    status, out = _run(["--eps", "0.01", "--beta", "1e-6", "--dim", "92"], capsys)
    assert status == 0
    assert "14472" in out and "21164" in out and "31.6 %" in out
    status, out = _run(
        ["--samples", "1000", "--dim", "5", "--beta", "1e-6", "--support", "1"], capsys
    )
    assert status == 0
    assert "a priori" in out and "wait-and-judge" in out and "hold-out" not in out
    assert f"{certify.a_priori_eps(1000, 5, 1e-6):#.6g}" in out
    assert "holds when" in out


def test_paper_not_applicable_is_a_note(capsys: pytest.CaptureFixture[str]) -> None:
    status, out = _run(
        ["--samples", "10", "--dim", "9", "--beta", "0.1", "--format", "json"], capsys
    )
    assert status == 0
    data = json.loads(out)
    assert data["certificates"]["paper"] is None
    assert data["certificates"]["a_priori"]["eps"] == certify.a_priori_eps(10, 9, 0.1)
    assert any("p + 2 < N" in note for note in data["notes"])


def test_holdout_alone(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--dim", "3", "--beta", "1e-6", "--holdout-violations", "0"]
    status, out = _run([*argv, "--holdout-samples", "1000", "--format", "json"], capsys)
    assert status == 0
    assert json.loads(out)["certificates"]["holdout"]["eps"] == certify.holdout_eps(1000, 0, 1e-6)


@pytest.mark.parametrize(
    ("argv", "code"),
    [
        (["--samples", "0", "--dim", "1", "--beta", "0.1"], certify.BAD_COUNT),
        (["--samples", "-3", "--dim", "1", "--beta", "0.1"], certify.BAD_COUNT),
        (["--samples", "100", "--dim", "0", "--beta", "0.1"], certify.BAD_COUNT),
        (["--samples", "100", "--dim", "1", "--beta", "0"], certify.BAD_BETA),
        (["--samples", "100", "--dim", "1", "--beta", "1.5"], certify.BAD_BETA),
        (["--samples", "100", "--dim", "101", "--beta", "0.1"], certify.TOO_FEW_SAMPLES),
        (
            ["--samples", "100", "--dim", "1", "--beta", "0.1", "--support", "101"],
            certify.TOO_FEW_SAMPLES,
        ),
        (["--samples", "100", "--dim", "1", "--beta", "0.1", "--support", "-1"], certify.BAD_COUNT),
        (["--dim", "1", "--beta", "0.1", "--eps", "0"], certify.BAD_EPS),
        (["--dim", "1", "--beta", "0.1", "--eps", "1"], certify.BAD_EPS),
        (["--dim", "1", "--beta", "0.1"], command.BAD_OPTIONS),
        (["--samples", "100", "--beta", "0.1"], command.BAD_OPTIONS),
        (["--beta", "0.1", "--eps", "0.01"], command.BAD_OPTIONS),
        (["--dim", "1", "--beta", "0.1", "--support", "3"], command.BAD_OPTIONS),
        (
            ["--samples", "100", "--dim", "1", "--beta", "0.1", "--holdout-violations", "1"],
            command.BAD_OPTIONS,
        ),
        (
            ["--samples", "100", "--dim", "1", "--beta", "0.1", "--holdout-samples", "1"],
            command.BAD_OPTIONS,
        ),
        (
            ["--dim", "1", "--beta", "0.1", "--holdout-violations", "5", "--holdout-samples", "4"],
            certify.TOO_FEW_SAMPLES,
        ),
    ],
)
def test_bad_input_raises(argv: list[str], code: str) -> None:
    args = _parse(argv)
    with pytest.raises(StlcError) as info:
        args.run(args)
    assert info.value.diagnostics[0].code == code
    assert info.value.exit_code == 2
    assert info.value.diagnostics[0].message


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--beta", "0.1", "--holdout-violations", "1"], "--holdout-violations needs"),
        (["--beta", "0.1", "--holdout-samples", "50"], "--holdout-samples needs"),
        (["--beta", "0.1", "--support", "3", "--dim", "3"], "--support needs --samples"),
    ],
)
def test_a_half_given_option_says_what_it_misses_even_alone(argv: list[str], message: str) -> None:
    """Alone, these were "nothing to certify", not the message docs/certificates.md lists."""
    args = _parse(argv)
    with pytest.raises(StlcError) as info:
        args.run(args)
    assert info.value.diagnostics[0].message.startswith(message)


# ----------------------------------------------------------------- through stlc.cli.main


def test_main_ok(capsys: pytest.CaptureFixture[str]) -> None:
    from stlc.cli import main

    status = main(["certify", "--eps", "0.01", "--beta", "1e-6", "--dim", "92", "--format", "json"])
    assert status == 0
    assert json.loads(capsys.readouterr().out)["samples_needed"]["a_priori"]["exact"] == 14472


def test_main_bad_input_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    from stlc.cli import main

    assert main(["certify", "--samples", "10", "--dim", "11", "--beta", "0.1"]) == 2
    assert certify.TOO_FEW_SAMPLES in capsys.readouterr().err


def test_main_missing_required_option_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    from stlc.cli import main

    with pytest.raises(SystemExit) as info:
        main(["certify", "--samples", "10", "--dim", "2"])  # no --beta
    assert info.value.code == 2
    assert main(["certify", "--samples", "10", "--beta", "0.1"]) == 2
    assert "--samples needs --dim" in capsys.readouterr().err


def test_the_hold_out_bound_alone_needs_no_dimension(capsys: pytest.CaptureFixture[str]) -> None:
    """docs/certificates.md: the hold-out options alone are something to certify."""
    from stlc.cli import main

    argv = ["certify", "--beta", "1e-6", "--holdout-violations", "0", "--holdout-samples", "1000"]
    assert main([*argv, "--format", "json"]) == 0
    certs = json.loads(capsys.readouterr().out)["certificates"]
    assert certs["holdout"]["eps"] == pytest.approx(0.0137205, abs=1e-7)
    assert certs["a_priori"] is None and certs["paper"] is None


def test_concise_prints_the_report_and_one_line_diagnostics(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from stlc.cli import main

    argv = ["certify", "--samples", "1000", "--dim", "10", "--beta", "1e-6"]
    assert main(argv) == 0
    full = capsys.readouterr().out
    assert main([*argv, "--format", "concise"]) == 0
    assert capsys.readouterr().out == full
    assert (
        main(["certify", "--samples", "10", "--dim", "11", "--beta", "0.1", "--format", "concise"])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"[{certify.TOO_FEW_SAMPLES}]" in err


def test_counts_are_whole_numbers_and_may_be_written_1e4(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """`--samples 10.5` was a usage error where docs/certificates.md promises
    certify-bad-count; `--samples 1e4` is the count 10000."""
    assert main(["certify", "--samples", "10.5", "--dim", "3", "--beta", "1e-6"]) == 2
    assert "error[certify-bad-count]" in capsys.readouterr().err
    # text that is no number at all is the same error (it was argparse's usage-error)
    assert main(["certify", "--samples", "100", "--dim", "abc", "--beta", "1e-6"]) == 2
    assert "error[certify-bad-count]: --dim must be a whole number, not 'abc'" in (
        capsys.readouterr().err
    )
    argv = ["certify", "--dim", "3", "--beta", "1e-6", "--format", "json"]
    assert main([*argv, "--samples", "1e4"]) == 0
    assert json.loads(capsys.readouterr().out)["inputs"]["samples"] == 10000


def test_a_count_in_exponent_notation_is_that_integer_exactly(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """`--samples 1e300` counted 1000000000000000052504... (the double nearest 10^300)."""
    argv = ["certify", "--dim", "3", "--beta", "1e-6", "--format", "json"]
    assert main([*argv, "--samples", "1e300"]) == 0
    assert json.loads(capsys.readouterr().out)["inputs"]["samples"] == 10**300


@pytest.mark.parametrize(
    ("argv", "code"),
    [
        (["--eps", "1e-320", "--dim", "3"], certify.BAD_EPS),
        (["--eps", "5e-324", "--dim", "1"], certify.BAD_EPS),
        (["--eps", "1e-300", "--dim", "1000000"], certify.BAD_EPS),
        (["--samples", "1e400", "--dim", "3"], certify.BAD_COUNT),
        (["--samples", "1e1000000", "--dim", "3"], certify.BAD_COUNT),  # took 50 s as an int
        (["--samples", "1e999999999999999999", "--dim", "3"], certify.BAD_COUNT),  # MemoryError
        (["--samples", "1" + "0" * 320, "--dim", "3"], certify.BAD_COUNT),
        (["--holdout-violations", "0", "--holdout-samples", "1e306"], certify.BAD_COUNT),
    ],
)
def test_counts_beyond_doubles_are_refused(
    argv: list[str], code: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """An eps below about 1e-308 overflowed 2 / eps (internal error, exit 3), and sample
    counts beyond doubles overflowed the tails."""
    assert main(["certify", "--beta", "1e-6", *argv]) == 2
    assert f"error[{code}]" in capsys.readouterr().err


def test_the_smallest_eps_the_refusal_names_works(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["certify", "--beta", "1e-6", "--eps", "1e-320", "--dim", "3"]) == 2
    hint = capsys.readouterr().err.split("choose eps >= ")[1].split()[0]
    argv = ["certify", "--beta", "1e-6", "--eps", hint, "--dim", "3", "--format", "json"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)
