"""Command line: ``dpdesign demo`` (the main job on an embedded default) and friends."""

from __future__ import annotations

import argparse
import sys

from . import __version__
from .design import analyze, design_gains
from .examples import example1, example2

__all__ = ["main"]


def _demo(args: argparse.Namespace) -> int:
    ex = example1(rng=args.seed)
    print("dpdesign demo: the paper's Example 1 (A = diag(1.2, 0.5), B = I, C = [1 0]) on the Petersen graph\n")
    given = analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    print("1. The paper's own gains and noise, both accountants (the paper prints epsilon = 23.4):")
    print(given.report())
    print(f"\n2. design_gains(..., eps_star={args.eps_star:g}, c=1.2, m=0.5): gains and g_i designed by dpdesign:")
    design = design_gains(ex.A, ex.B, ex.C, ex.graph, args.eps_star, c=1.2, m=ex.m, alpha=ex.alpha)
    print(design.report())
    paper = design_gains(ex.A, ex.B, ex.C, ex.graph, args.eps_star, c=1.2, m=ex.m, alpha=ex.alpha, method="paper")
    print(f"\n3. The paper's recipe (method='paper') for the same budget reaches rate {paper.rate:.4f}; "
          f"dpdesign's default reaches {design.rate:.4f}.")
    if not args.no_verify:
        from .verify import verify

        report = verify(design, trials=args.trials, steps=60, rng=args.seed, progress=False)
        print("\n4. Verification by closed-loop Monte Carlo:")
        print(report.report())
        if args.figures:
            paths = report.save_figures(args.figures)
            print("\nfigures written:")
            for p in paths:
                print(f"  {p}")
    return 0


def _example2(args: argparse.Namespace) -> int:
    ex = example2(rng=args.seed)
    for acc in ("paper", "tight"):
        d = analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                    observer="reduced", T=ex.T, accountant=acc)
        print(d.report())
        print()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dpdesign", description="Observer-based differentially private consensus design.")
    parser.add_argument("--version", action="version", version=f"dpdesign {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="design, report and verify the paper's Example 1 on the Petersen graph")
    demo.add_argument("--eps-star", type=float, default=5.0, help="privacy budget epsilon* (default 5)")
    demo.add_argument("--seed", type=int, default=0, help="seed for the paper's random c_i, g_i and the simulation")
    demo.add_argument("--trials", type=int, default=500, help="Monte Carlo trials for the verification (default 500)")
    demo.add_argument("--no-verify", action="store_true", help="skip the simulation")
    demo.add_argument("--figures", metavar="DIR", default="dpdesign-output", help="folder for figures (default dpdesign-output)")
    demo.set_defaults(func=_demo)
    ex2 = sub.add_parser("example2", help="the paper's Example 2 (reduced order) under both accountants")
    ex2.add_argument("--seed", type=int, default=0)
    ex2.set_defaults(func=_example2)
    from .bench import add_bench_parser

    add_bench_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, RuntimeError) as exc:
        print(f"dpdesign: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
