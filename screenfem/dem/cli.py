"""Command line of the DEM: ``screenfem dem bench`` and ``screenfem dem run``.

``bench`` prints one JSON object on stdout (with ``--json``); ``run`` executes
the full protocol (random packing → compression to P̃ → inflation of the
central large disk → deflation) into ``--out DIR`` with atomic checkpoints,
``--resume`` continuing a killed run exactly, and a progress line on a TTY.
Errors are one line on stderr and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

__all__ = ["main"]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v}")
    return v


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="screenfem dem",
                 description="Discrete-element simulation of frictional disks.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    b = sub.add_parser("bench", help="particle-steps per second of the MD kernel")
    b.add_argument("--n", type=_positive_int, default=4000, help="number of disks")
    b.add_argument("--steps", type=_positive_int, default=1000, help="MD steps per repeat")
    b.add_argument("--repeats", type=_positive_int, default=3, help="repeats (median reported)")
    b.add_argument("--threads", type=_positive_int, default=None,
                   help="threads of the force kernel (default: NUMBA_NUM_THREADS if set, "
                   "else 1 = the serial kernel; 2 threads measured slower here)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--json", action="store_true", help="print one JSON object only")
    r = sub.add_parser("run", help="full protocol: compress, inflate, deflate")
    r.add_argument("--n", type=_positive_int, default=16000, help="number of disks (16000)")
    r.add_argument("--pressure", type=_positive_float, default=2e-7,
                   help="target P~ = P/k_n (2e-7)")
    r.add_argument("--seed", type=int, default=0, help="seed of the initial packing")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--method", choices=["hertz-scaling", "paper"], default="hertz-scaling")
    r.add_argument("--mu", type=float, default=0.5, help="friction coefficient (0.5)")
    r.add_argument("--d0-fraction", type=float, default=0.1,
                   help="inflation as a fraction of the disk radius (0.1)")
    r.add_argument("--no-deflate", action="store_true", help="skip the deflation step")
    r.add_argument("--resume", action="store_true", help="continue from checkpoints in --out")
    r.add_argument("--checkpoint-every", type=_positive_float, default=60.0,
                   help="seconds between checkpoints (60)")
    r.add_argument("--threads", type=_positive_int, default=1,
                   help="threads of the force loop (1 = the serial kernel; another value "
                   "gives another, equally valid run)")
    r.add_argument("--quiet", action="store_true", help="no progress line")
    return ap


def _bench(args) -> int:
    from screenfem.dem.bench import measure

    if args.threads is not None:
        from screenfem.dem._lazy import kernels

        kernels()
        import numba

        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    res = measure(args.n, args.steps, args.repeats, args.seed, threads=args.threads)
    res["threads_requested"] = args.threads
    if args.json:
        print(json.dumps(res))
    else:
        print(f"N={res['n']} steps={res['steps']}: {res['particle_steps_per_s'] / 1e6:.2f} M "
              f"particle-steps/s (median of {res['repeats']}, {res['threads']} thread)")
    return 0


def _run(args) -> int:
    import dataclasses

    from screenfem.dem.io import load_compression, save_compression, save_inflation
    from screenfem.dem.packing import random_packing
    from screenfem.dem.params import ContactLaw, Numerics
    from screenfem.dem.progress import Progress
    from screenfem.dem.inflation import inflate_center
    from screenfem.dem.protocol import CompressionMethod, ProtocolParams, compress, params_to_dict

    params = ProtocolParams(pressure=args.pressure, method=CompressionMethod(args.method),
                            d0_fraction=args.d0_fraction, deflate=not args.no_deflate,
                            law=ContactLaw(mu=args.mu), numerics=Numerics(threads=args.threads))
    os.makedirs(args.out, exist_ok=True)
    done_c = os.path.join(args.out, "compressed.npz")
    done_i = os.path.join(args.out, "inflation.npz")
    if not args.resume and (os.path.exists(done_c) or os.path.exists(done_i)):
        raise ValueError(f"{args.out} already holds results; pass --resume or another --out")
    progress = Progress(force=False) if args.quiet else Progress()
    t0 = time.monotonic()
    if args.resume and os.path.exists(done_c):
        compressed = load_compression(done_c)
        if dataclasses.replace(compressed.params, numerics=params.numerics) != params:
            raise ValueError(f"{done_c} was made with other parameters")
    else:
        packing = random_packing(args.n, params.packing_fraction, seed=args.seed)
        compressed = compress(packing, params, checkpoint=os.path.join(args.out, "compress.ckpt"),
                              resume=args.resume, checkpoint_every=args.checkpoint_every,
                              progress=progress)
        save_compression(done_c, compressed)
    t1 = time.monotonic()
    inflation = inflate_center(compressed, checkpoint=os.path.join(args.out, "inflate.ckpt"),
                               resume=args.resume, checkpoint_every=args.checkpoint_every,
                               progress=progress)
    save_inflation(done_i, inflation)
    t2 = time.monotonic()
    summary = {"n": compressed.packing.n, "seed": args.seed, "pressure": compressed.pressure,
               "pressure_wall": compressed.pressure_wall, "target": params.pressure,
               "method": compressed.method.value,
               "packing_fraction": compressed.packing.packing_fraction,
               "fire_steps_compress": compressed.fire_steps,
               "fire_steps_inflate": inflation.fire_steps, "inflated": inflation.inflated,
               "r_in": inflation.r_in, "r_out": inflation.r_out, "d0": inflation.d0,
               "pressure_after": inflation.pressure_after,
               "rattlers": int(compressed.rattlers.sum()),
               "wall_time_compress_s_this_session": t1 - t0,
               "wall_time_inflate_s": t2 - t1,
               "params": params_to_dict(compressed.params)}
    tmp = os.path.join(args.out, "summary.json.tmp")
    with open(tmp, "w") as f:
        json.dump(summary, f, indent=1)
    os.replace(tmp, os.path.join(args.out, "summary.json"))
    print(json.dumps({k: summary[k] for k in ("n", "pressure", "pressure_after", "inflated",
                                              "fire_steps_compress", "fire_steps_inflate")}))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``screenfem dem``; returns the exit status."""
    ap = _parser()
    args = ap.parse_args(argv)
    try:
        return _bench(args) if args.command == "bench" else _run(args)
    except (ValueError, OSError, ImportError, RuntimeError) as e:
        print(f"screenfem dem {args.command}: error: {e}".splitlines()[0], file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"screenfem dem {args.command}: interrupted (checkpoints kept)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
