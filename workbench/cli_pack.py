"""``demfem pack`` (``python -m cases pack``): fill a solid with bonded spherical elements, write the domain
and its quality report."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from common.files import atomic_write_text

from .plots import plot_quality


def add_pack_parser(sub) -> None:
    from dem import DEFAULT_GAP

    p = sub.add_parser("pack", help="fill a solid with bonded spherical elements", description=(
        "Pack a solid with N elements (radii uniform in rbar [1 - d/2, 1 + d/2], rbar from eq. 1 of the "
        "paper) or with a given mean radius, bond the contacts, write the domain (.npz) and its quality "
        "report (JSON and PNG: coordination and eccentricity histograms)."))
    p.add_argument("--shape", required=True, help="a built-in solid (rod, plate, notch, coax, ...: an unknown name "
                   "lists them all) or a STEP file (.step, .stp)")
    size = p.add_mutually_exclusive_group(required=True)
    size.add_argument("--n", type=int, help="target number of elements")
    size.add_argument("--rbar", type=float, help="mean radius [m]")
    p.add_argument("--seed", type=int, default=0, help="packing seed (default 0)")
    p.add_argument("--dispersion", type=float, default=0.25, help="radius dispersion in [0, 1) (default 0.25)")
    p.add_argument("--gap", type=float, default=DEFAULT_GAP,
                   help=f"contact tolerance: bonded if |xi - xj| <= (1 + gap)(ri + rj) (default {DEFAULT_GAP})")
    p.add_argument("-o", "--output", type=Path, required=True, help="domain file to write (.npz)")
    p.add_argument("--vtp", type=Path, help="also write the elements for ParaView (.vtp, radius as point data)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _container(shape: str):
    import geometry

    if shape in geometry.SOLIDS:
        return geometry.SOLIDS[shape]().container()
    path = Path(shape)
    if path.suffix.lower() in (".step", ".stp"):
        return geometry.from_step(path, faces={}).container()
    raise ValueError(f"unknown shape {shape!r}; valid: {', '.join(geometry.SOLIDS)} or a .step/.stp file")


def pack_command(args) -> int:
    """``python -m cases pack``: a packed, bonded domain and its quality report."""
    from dem import pack, quality

    try:
        if args.output.suffix != ".npz":
            raise ValueError(f"--output must end in .npz, got {str(args.output)!r}")
        for flag, path in (("--output", args.output), ("--vtp", args.vtp)):
            # before any work: a bad folder must not leave the other files written
            if path is not None and not path.parent.is_dir():
                raise FileNotFoundError(f"{flag}: output folder {str(path.parent)!r} does not exist or is not "
                                        "a folder")
            if path is not None and not os.access(path.parent, os.W_OK):
                raise PermissionError(f"{flag}: output folder {str(path.parent)!r} is not writable")
        if args.vtp is not None and args.vtp.suffix != ".vtp":
            raise ValueError(f"--vtp must end in .vtp, got {str(args.vtp)!r}")
        container = _container(args.shape)
        domain = pack(container, n=args.n, rbar=args.rbar, dispersion=args.dispersion, seed=args.seed,
                      progress=not args.quiet).with_contacts(args.gap)
        domain.meta["shape"] = args.shape
        q = quality(domain, container)
        domain.meta["quality"] = {k: v for k, v in q.items() if not k.endswith("hist")}
        domain.save(args.output)
        stem = args.output.with_suffix("")
        atomic_write_text(stem.with_name(stem.name + "_quality.json"), json.dumps(q, indent=1))
        plot_quality(q, stem.with_name(stem.name + "_quality.png"), title=f"{args.shape}, seed {args.seed}")
        if args.vtp:
            domain.export_vtp(args.vtp)
    except (ValueError, TypeError, KeyError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{domain.n} elements, {len(domain.bonds)} bonds, rbar {1e6 * domain.rbar:.1f} um, packing fraction "
          f"{q['fraction']:.3f} (core {q['fraction_core']:.3f}), coordination {q['coordination_mean']:.2f} "
          f"[{q['coordination_min']}-{q['coordination_max']}], mean overlap {q['overlap_mean_rbar']:.3f} rbar, "
          f"{q['isolated_elements']} isolated, {q['components']} component(s); packed in "
          f"{domain.meta['packing']['wall_s']:.1f} s -> {args.output}")
    return 0
