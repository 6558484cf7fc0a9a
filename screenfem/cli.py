"""Command line: ``screenfem run | demo | converge | dem | fit | sweep``.

Sub-commands of other modules (``run``, ``dem``, ``fit``, ``sweep``) are imported
only when used, so ``screenfem demo`` never imports numba and only
``screenfem sweep`` imports dask.
"""

import argparse
import importlib
import sys
from pathlib import Path

__all__ = ["main"]

# sub-command → module with ``main(argv) -> int`` (imported lazily)
_DELEGATES = {
    "run": ("screenfem.runner", "run a TOML scene: closed form, 1D, FEM or DEM as needed"),
    "dem": ("screenfem.dem.cli", "discrete-element simulations (numba): bench, run"),
    "fit": ("screenfem.fit", "fit kappa_tilde to DEM/LAMMPS displacement data"),
    "sweep": ("screenfem.sweep", "run a scene's [sweep] grid of DEM + fit tasks on dask.distributed"),
}


def _demo(args) -> int:
    from .demo import DemoScene, run_demo

    scene = DemoScene(degrees=tuple(args.degrees), hs=tuple(args.h))
    run_demo(Path(args.out), scene, force=args.force)
    return 0


def _converge(args) -> int:
    from .convergence import ConvergenceScene, plot_work_precision, work_precision, write_results

    scene = ConvergenceScene(r_in=args.r_in, kappa_tilde=args.kappa_tilde, lam=args.lam,
                             screened=args.screened)
    rows = work_precision(scene, tuple(args.degrees), tuple(args.h), echo=print)
    out = Path(args.out)
    write_results(rows, scene, out)
    plot_work_precision(rows, out / "work_precision.png")
    print(f"wrote {out / 'work_precision.csv'}, .json and .png")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="screenfem", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="paper scene: FEM vs closed form, error/time table and figure")
    d.add_argument("--out", default="screenfem-demo", help="output directory (default %(default)s)")
    d.add_argument("--degrees", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4, 5, 6])
    d.add_argument("--h", type=float, nargs="+", default=[0.2, 0.1, 0.05],
                   help="element sizes in units of r_out (default %(default)s)")
    d.add_argument("--force", action="store_true", help="recompute even if DIR/summary.json is current")
    d.set_defaults(func=_demo)
    c = sub.add_parser("converge", help="work-precision sweep: degree x h against the closed form")
    c.add_argument("--out", default="screenfem-converge", help="output directory (default %(default)s)")
    c.add_argument("--degrees", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4, 5, 6])
    c.add_argument("--h", type=float, nargs="+", default=[0.2, 0.1, 0.05, 0.025])
    c.add_argument("--r-in", type=float, default=0.1, help="r_in/r_out (default %(default)s)")
    c.add_argument("--kappa-tilde", type=float, default=6.2)
    c.add_argument("--lam", type=float, default=3.0)
    c.add_argument("--screened", action="store_true", help="mu < 0 (I1/K1 branch)")
    c.set_defaults(func=_converge)
    for name, (_, text) in _DELEGATES.items():
        sub.add_parser(name, help=text, add_help=False)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``screenfem`` console script; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in _DELEGATES:
        module, _ = _DELEGATES[argv[0]]
        try:
            mod = importlib.import_module(module)
        except ImportError as e:
            print(f"screenfem {argv[0]}: {e}", file=sys.stderr)
            return 2
        return int(mod.main(argv[1:]) or 0)
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as e:
        print(f"screenfem {args.command}: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
