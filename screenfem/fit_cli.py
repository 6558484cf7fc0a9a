"""``screenfem fit``: κ̃ and model choice from a LAMMPS dump pair.

    screenfem fit --lammps BEFORE.dump AFTER.dump --wall-radius R
                  [--center X Y] [--inflated ID] [--bins N] [--branch screened] [--json]

Pipeline: :func:`screenfem.inflation_io.inflation_from_dumps` (pair by id;
inflated particle = the one whose radius grew; r_in, d0 from it) →
:func:`screenfem.profiles.profile_from_result` (N equal bins on
[r_in, r_out], rattlers flagged in a ``rattler`` column excluded) →
:func:`screenfem.fit.fit_kappa` on the bins holding ≥ 3 particles, weighted
by 1/d_err² (``--unweighted``: equal weights). With ``--json`` stdout
carries exactly one JSON object; errors are one line on stderr and a
non-zero exit status (2 for bad arguments, 1 for bad data).
"""

import argparse
import json
import sys

from .fit import Branch, fit_kappa
from .inflation_io import inflation_from_dumps
from .profiles import profile_from_result

__all__ = ["main"]

_MIN_COUNT = 3


class _ArgumentError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line on stderr instead of usage + message
        raise _ArgumentError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="screenfem fit", description="Fit κ̃ to the angle-averaged radial displacement."
    )
    p.add_argument(
        "--lammps",
        nargs=2,
        metavar=("BEFORE", "AFTER"),
        required=True,
        help="LAMMPS dump custom files before and after the inflation (last snapshot used)",
    )
    p.add_argument(
        "--wall-radius",
        type=float,
        default=None,
        help="container radius r_out (default: detected as max |x - c| + radius)",
    )
    p.add_argument(
        "--center",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="origin of r (default: the inflated particle's position before)",
    )
    p.add_argument(
        "--inflated",
        type=int,
        default=None,
        metavar="ID",
        help="id of the inflated particle (default: the one whose radius grew)",
    )
    p.add_argument(
        "--bins", type=int, default=20, help="radial bins on [r_in, r_out] (default 20)"
    )
    p.add_argument(
        "--branch",
        choices=[b.name.lower() for b in Branch],
        default="anomalous",
        help="sign of mu of the one-parameter model (default anomalous)",
    )
    p.add_argument("--alpha", type=float, default=0.01, help="significance level (default 0.01)")
    p.add_argument("--kappa-tilde-max", type=float, default=40.0, help="upper end of the scan")
    p.add_argument(
        "--unweighted",
        action="store_true",
        help="equal weights for all bins (default: 1/standard error squared)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def _run(args) -> dict:
    data = inflation_from_dumps(
        args.lammps[0],
        args.lammps[1],
        wall_radius=args.wall_radius,
        center=args.center,
        inflated_id=args.inflated,
    )
    prof = profile_from_result(data, bins=args.bins, center=data.center)
    r, d, w = prof.fit_inputs(min_count=_MIN_COUNT)
    fit = fit_kappa(
        r,
        d,
        r_in=data.r_in,
        r_out=data.r_out,
        d0=1.0,
        weights=None if args.unweighted else w,
        branch=Branch[args.branch.upper()],
        alpha=args.alpha,
        kappa_tilde_max=args.kappa_tilde_max,
    )
    out = fit.to_dict()
    # d was divided by the physical d0 in the profile; report the physical one.
    out["d0"] = data.d0
    out.update(
        inflated_id=data.inflated_id,
        center=data.center.tolist(),
        r_out_detected=data.r_out_detected,
        n_particles=int(data.ids.size),
        n_rattlers=int(data.rattlers.sum()),
        bins=args.bins,
        weighted=not args.unweighted,
        before=data.before_path,
        after=data.after_path,
    )
    return out


def _table(out: dict) -> str:
    err = out["kappa_tilde_err"]
    rows = [
        ("model", out["model"]),
        ("kappa_tilde", f"{out['kappa_tilde']:.6g}" + ("" if err is None else f" +- {err:.3g}")),
        ("best fit kappa_tilde", f"{out['best_kappa_tilde']:.6g}"),
        ("p-value (F-test vs elastic)", f"{out['p_value']:.3g}"),
        ("residual / elastic residual", f"{out['residual']:.4g} / {out['elastic_residual']:.4g}"),
        ("AIC fit / elastic", f"{out['aic_fit']:.4g} / {out['aic_elastic']:.4g}"),
        (
            "r_in, r_out" + (" (detected)" if out["r_out_detected"] else ""),
            f"{out['r_in']:.6g}, {out['r_out']:.6g}",
        ),
        ("d0", f"{out['d0']:.6g}"),
        ("inflated id", str(out["inflated_id"])),
        ("points (bins used) / particles", f"{out['n_points']} / {out['n_particles']}"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``screenfem fit``; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
    except _ArgumentError as e:
        print(f"screenfem fit: error: {e}", file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return int(e.code or 0)
    try:
        out = _run(args)
    except (ValueError, OSError) as e:
        msg = " ".join(str(e).split())
        print(f"screenfem fit: error: {msg}", file=sys.stderr)
        return 1
    print(json.dumps(out) if args.json else _table(out))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
