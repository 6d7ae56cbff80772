"""``stlc certify``: scenario certificates for given data, or the data needed for a target eps.

With ``--samples N --dim D --beta B`` it prints the a priori bound (Helly dimension D) and the
paper's Theorem 1 (feature dimension p = D); ``--support K`` adds the wait-and-judge bound and
``--holdout-violations K --holdout-samples M`` the Clopper-Pearson hold-out bound. With ``--eps E``
it prints the smallest N reaching eps by exact inversion beside the explicit formula. The numbers
come from :mod:`stlc.certify`, imported inside :func:`run` so that registering the command stays
cheap.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Any

from stlc.diagnostics import code, fail

if TYPE_CHECKING:
    from stlc.certify import Certificate

BAD_OPTIONS = code(
    "certify-bad-options", "the options of `stlc certify` do not describe a certificate"
)

_REFERENCES = {
    "a_priori": "Calafiore 2010, Thm 3.3",
    "paper": "Chen et al. 2019, Thm 1",
    "wait_and_judge": "Campi & Garatti 2018",
    "holdout": "Clopper-Pearson 1934",
}
_TITLES = {
    "a_priori": "a priori",
    "paper": "paper Theorem 1",
    "wait_and_judge": "wait-and-judge",
    "holdout": "hold-out",
}
_IID = "samples are i.i.d. from a fixed (unknown) distribution"
_PARAM = {"a_priori": "d", "paper": "p", "wait_and_judge": "k", "holdout": "k"}


def register(subparsers: Any) -> None:
    """Add the ``certify`` parser; imports nothing heavy."""
    parser = subparsers.add_parser(
        "certify",
        help="scenario certificates: eps for given data, or data for a target eps",
        description=(
            "Compute exact scenario certificates P{violation probability > eps} <= beta for a "
            "learned bound, or (with --eps) the number of samples a target eps needs."
        ),
    )
    parser.add_argument(
        "--samples", type=_Count("--samples"), metavar="N", help="number of i.i.d. positives"
    )
    parser.add_argument(
        "--dim",
        type=_Count("--dim"),
        metavar="D",
        help="Helly dimension d of the program (also the paper's feature dimension p);"
        " needed with --samples or --eps",
    )
    parser.add_argument(
        "--beta", type=float, required=True, metavar="B", help="confidence parameter in (0, 1)"
    )
    parser.add_argument(
        "--support",
        type=_Count("--support"),
        metavar="K",
        help="support constraints observed (wait-and-judge)",
    )
    parser.add_argument(
        "--holdout-violations",
        type=_Count("--holdout-violations"),
        metavar="K",
        help="violations among held-out positives",
    )
    parser.add_argument(
        "--holdout-samples",
        type=_Count("--holdout-samples"),
        metavar="M",
        help="number of held-out positives",
    )
    parser.add_argument(
        "--eps", type=float, metavar="E", help="target eps: report the samples it needs"
    )
    parser.add_argument("--format", choices=("full", "concise", "json"), default="full")
    parser.set_defaults(run=run)


class _Count:
    """An argparse type for a count: an integer, also written as 1e7 or 36180.0. A number that
    is not whole is kept as a float, and text that is no number as the text, for
    :func:`_validate` to report as ``certify-bad-count`` (exit 2), as docs/certificates.md
    says."""

    def __init__(self, flag: str) -> None:
        self.flag = flag
        self.__name__ = "count"  # argparse names the type in its messages

    def __call__(self, text: str) -> int | float | str:
        try:
            return int(text)
        except ValueError:
            pass
        from decimal import Decimal, InvalidOperation

        try:
            value = float(text)
            exact = Decimal(text.strip())
        except (ValueError, InvalidOperation):
            return text
        if exact.is_finite() and exact.adjusted() > 400:  # `1e1000000` as an int took 50 s
            return math.inf
        # 1e300 is 10**300 exactly, not the double nearest it (1000000000000000052504...)
        if exact.is_finite() and exact == exact.to_integral_value():
            return int(exact)
        return value


def _validate(args: argparse.Namespace) -> None:
    """Option-level checks, with messages that name the options."""
    from decimal import Decimal

    from stlc.certify import BAD_BETA, BAD_COUNT, BAD_EPS, MAX_SAMPLES, TOO_FEW_SAMPLES

    for flag in ("samples", "dim", "support", "holdout_violations", "holdout_samples"):
        value = getattr(args, flag)
        # a count past MAX_SAMPLES: an int, or inf for one whose exponent _Count would not expand
        huge = value == math.inf or (isinstance(value, int) and value > MAX_SAMPLES)
        if huge:
            shown = "" if isinstance(value, float) else f" {Decimal(value):.3g}"
            raise fail(
                BAD_COUNT,
                f"--{flag.replace('_', '-')}{shown} is more than stlc counts ({MAX_SAMPLES:g})",
                help="the certificates' arithmetic is in doubles: counts up to 1e305",
            )
        if isinstance(value, float | str):
            shown = f"{value:g}" if isinstance(value, float) else repr(value)
            raise fail(
                BAD_COUNT,
                f"--{flag.replace('_', '-')} must be a whole number, not {shown}",
                help="counts of samples, dimensions and constraints are integers",
            )

    if (args.holdout_violations is None) != (args.holdout_samples is None):
        given, missing = (
            ("--holdout-violations", "--holdout-samples")
            if args.holdout_samples is None
            else ("--holdout-samples", "--holdout-violations")
        )
        raise fail(
            BAD_OPTIONS,
            f"{given} needs {missing}",
            help="the hold-out bound needs both the violation count and the hold-out size",
        )
    if args.support is not None and args.samples is None:
        raise fail(BAD_OPTIONS, "--support needs --samples", help="pass the N the program used")
    if args.samples is None and args.eps is None and args.holdout_samples is None:
        raise fail(
            BAD_OPTIONS,
            "nothing to certify: give --samples, --eps or the hold-out options",
            help="e.g. `stlc certify --samples 1000 --dim 10 --beta 1e-6`",
        )
    if args.dim is None and (args.samples is not None or args.eps is not None):
        raise fail(
            BAD_OPTIONS,
            f"{'--samples' if args.samples is not None else '--eps'} needs --dim",
            help="the a priori bound and Theorem 1 depend on the program's dimension D;"
            " the hold-out bound alone needs no --dim",
        )
    if not (0.0 < args.beta < 1.0):
        raise fail(
            BAD_BETA,
            f"--beta must lie strictly between 0 and 1, got {args.beta:g}",
            help="beta is the probability that the certificate itself is wrong; 1e-6 is usual",
        )
    if args.eps is not None and not (0.0 < args.eps < 1.0):
        raise fail(
            BAD_EPS,
            f"--eps must lie strictly between 0 and 1, got {args.eps:g}",
            help="eps is a violation probability, e.g. 0.01",
        )
    for flag, value in (
        ("--samples", args.samples),
        ("--dim", args.dim),
        ("--holdout-samples", args.holdout_samples),
    ):
        if value is not None and value < 1:
            raise fail(BAD_COUNT, f"{flag} must be positive, got {value}")
    for flag, value in (
        ("--support", args.support),
        ("--holdout-violations", args.holdout_violations),
    ):
        if value is not None and value < 0:
            raise fail(BAD_COUNT, f"{flag} must be non-negative, got {value}")
    if args.samples is not None:
        if args.dim > args.samples:
            raise fail(
                TOO_FEW_SAMPLES,
                f"--dim {args.dim} exceeds --samples {args.samples}",
                help="the scenario bounds need at least as many samples as the dimension;"
                " run with --eps to see how many samples a target eps needs",
            )
        if args.support is not None and args.support > args.samples:
            raise fail(
                TOO_FEW_SAMPLES,
                f"--support {args.support} exceeds --samples {args.samples}",
                help="support constraints are counted among the N samples",
            )
    if (
        args.holdout_samples is not None
        and args.holdout_violations is not None
        and args.holdout_violations > args.holdout_samples
    ):
        raise fail(
            TOO_FEW_SAMPLES,
            f"--holdout-violations {args.holdout_violations} exceeds"
            f" --holdout-samples {args.holdout_samples}",
            help="violations are counted among the held-out positives",
        )


def _compute(args: argparse.Namespace) -> dict[str, Any]:
    """All requested numbers as one JSON-ready object."""
    from stlc import certify

    notes: list[str] = []
    certs: dict[str, Certificate | None] = {
        "a_priori": None,
        "paper": None,
        "wait_and_judge": None,
        "holdout": None,
    }
    if args.samples is not None:
        n, d, beta = args.samples, args.dim, args.beta
        certs["a_priori"] = certify.a_priori_certificate(n, d, beta)
        if d + 2 < n:
            certs["paper"] = certify.paper_certificate(n, d, beta)
        else:
            notes.append(f"paper Theorem 1 not applicable: it needs p + 2 < N (p = {d}, N = {n})")
        if args.support is not None:
            certs["wait_and_judge"] = certify.wait_and_judge_certificate(n, args.support, beta)
    if args.holdout_samples is not None:
        certs["holdout"] = certify.holdout_certificate(
            args.holdout_samples, args.holdout_violations, args.beta
        )
    needed: dict[str, dict[str, Any]] | None = None
    if args.eps is not None:
        needed = {}
        # Theorem 1's Helly dimension first: the larger, so that an eps too small for either
        # is refused with the smallest eps that both take
        for kind, param, helly in (("paper", "p", args.dim + 3), ("a_priori", "d", args.dim)):
            exact = certify.min_samples(args.eps, helly, args.beta)
            explicit = certify.explicit_samples(args.eps, helly, args.beta)
            needed[kind] = {
                param: args.dim,
                "helly_dim": helly,
                "exact": exact,
                "explicit": explicit,
                "saving_percent": 100.0 * (explicit - exact) / explicit,
            }
        needed = {kind: needed[kind] for kind in ("a_priori", "paper")}
    out = {k: (c.to_json() if c is not None else None) for k, c in certs.items()}
    if out["holdout"] is not None:
        out["holdout"]["violations"] = args.holdout_violations  # as in check's report.json
    return {
        "inputs": {
            "samples": args.samples,
            "dim": args.dim,
            "beta": args.beta,
            "support": args.support,
            "holdout_samples": args.holdout_samples,
            "holdout_violations": args.holdout_violations,
            "eps": args.eps,
        },
        "certificates": out,
        "samples_needed": needed,
        "notes": notes,
    }


def _table(header: list[str], rows: list[list[str]], right: set[int]) -> list[str]:
    """Plain-text columns, left-aligned except the column indices in ``right``."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: list[str]) -> str:
        parts = [
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return "  " + "   ".join(parts).rstrip()

    return [line(header), *(line(r) for r in rows)]


def _render_full(result: dict[str, Any]) -> str:
    """The human report: one table of certificates, one of sample sizes, then notes."""
    inputs = result["inputs"]
    out: list[str] = []
    certs = {k: v for k, v in result["certificates"].items() if v is not None}
    if certs:
        out.append(f"scenario certificates at beta = {inputs['beta']:g}")
        out.append("(with confidence 1 - beta: P{a fresh sample violates the bound} <= eps)")
        out.append("")
        rows = [
            [
                _TITLES[k],
                _REFERENCES[k],
                str(c["N"]),
                f"{_PARAM[k]} = {c['dim_or_k']}",
                f"{c['eps']:#.6g}",
            ]
            for k, c in certs.items()
        ]
        out += _table(["certificate", "reference", "N", "param", "eps"], rows, right={2, 4})
        out.append("")
        out.append("holds when:")
        out.append(f"  all: {_IID}")
        for k, c in certs.items():
            rest = [a for a in c["assumptions"] if a != _IID]
            out.append(f"  {_TITLES[k]}: " + "; ".join(rest))
    needed = result["samples_needed"]
    if needed is not None:
        if out:
            out.append("")
        out.append(f"samples needed for eps = {inputs['eps']:g} at beta = {inputs['beta']:g}")
        out.append("")
        rows = []
        for kind, label in (
            ("a_priori", "a priori (sum to d-1)"),
            ("paper", "paper Thm 1 (sum to p+2)"),
        ):
            entry = needed[kind]
            param = "d" if kind == "a_priori" else "p"
            rows.append(
                [
                    label,
                    f"{param} = {entry[param]}",
                    str(entry["exact"]),
                    str(entry["explicit"]),
                    f"{entry['saving_percent']:.1f} %",
                ]
            )
        out += _table(
            ["bound", "dimension", "exact N", "explicit N", "saving"], rows, right={2, 3, 4}
        )
        out.append("")
        out.append("exact N:    smallest N with sum_{j=0}^{m} C(N,j) eps^j (1-eps)^(N-j) <= beta,")
        out.append("            m = d - 1 (a priori) or p + 2 (Theorem 1); bisection on integers")
        out.append("explicit N: ceil(2/eps (ln(1/beta) + m + 1))")
    for note in result["notes"]:
        out.append(f"note: {note}")
    return "\n".join(out) + "\n"


def run(args: argparse.Namespace) -> int:
    """Validate the options, compute the certificates and print them; exit 0."""
    _validate(args)
    result = _compute(args)
    if args.format == "json":
        sys.stdout.write(json.dumps(result, indent=2, allow_nan=False) + "\n")
    else:  # full and concise print the same report (concise shortens only diagnostics)
        sys.stdout.write(_render_full(result))
    return 0


__all__ = ["BAD_OPTIONS", "register", "run"]
