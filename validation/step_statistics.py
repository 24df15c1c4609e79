"""The integrator's work on a fixed set of scenes: steps, nfev, njev, nlu of CompiledBDF
(and ChainBDF, which takes the same steps), compared with numbers recorded from another
tree (issue 20: the one-assembly refactor must leave them identical).

    python validation/step_statistics.py --record validation/figures/step_statistics_6705753.json
    python validation/step_statistics.py            # compare with that record
    python validation/step_statistics.py --old /work/venvs/main/bin/python   # compare live

It uses the public API only (simulate, the scenes, Model and the terms), so the same
script runs in an environment installed from an older tree. Step counts depend on
round-off (another CPU or BLAS may land a step controller elsewhere): this is a check
of a refactor on one machine, not a unit test.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import warnings
from dataclasses import dataclass

HERE = os.path.dirname(os.path.abspath(__file__))
RECORD = os.path.join(HERE, "figures", "step_statistics_6705753.json")
KEYS = ("steps", "nfev", "njev", "nlu")


def _cases():
    from counterbend.nonlinear import (Actuation, BundleParameters, Probe, Relaxation,
                                       TransverseDrive)
    from counterbend.nonlinear.model import Model
    from counterbend.nonlinear.scenes import Swimmer
    from counterbend.nonlinear.terms import Bending, Clamped, RFTDrag, Sliding
    from counterbend.nonlinear.terms.body_force import BodyForce

    @dataclass(frozen=True)
    class Sedimenting(Relaxation):
        weight: float = 0.3

        def build_model(self, params, N, lengths=None):
            zp = self.zeta_perp(params)
            return Model(N, [Bending(N, lengths), Sliding(N, params.mu, params.gamma, lengths),
                             BodyForce(N, (0.0, -self.weight), lengths)],
                         RFTDrag(N, zp, params.drag_ratio * zp, lengths),
                         Clamped(self.clamp_angle))

    P = BundleParameters
    return {
        "actuation_mu100_g0.3": (P(mu=100.0, gamma=0.3, Sp=4.0),
                                 Actuation(amplitude=0.4362, periods=1.0), 40, {}),
        "actuation_mu0": (P(mu=0.0, gamma=0.0, Sp=6.0),
                          Actuation(amplitude=0.4362, periods=1.0, start="linear"), 32, {}),
        "actuation_graded_mu1000": (P(mu=1000.0, gamma=0.5, Sp=4.0),
                                    Actuation(amplitude=0.3, periods=0.5), 48, {"grid": "auto"}),
        "relaxation_clamped": (P(mu=50.0, gamma=0.5), Relaxation(initial=("arc", 1.0),
                                                                  duration=0.05), 40, {}),
        "relaxation_gamma1": (P(mu=200.0, gamma=1.0), Relaxation(initial=("mode", 2, 0.5),
                                                                  duration=0.02), 32, {}),
        "probe": (P(mu=100.0, gamma=0.2), Probe(force=(0.0, 2.0), position=0.7, duration=1.0),
                  32, {}),
        "transverse_clamped": (P(mu=100.0, gamma=0.5, Sp=4.0),
                               TransverseDrive(amplitude=0.05, periods=1.0), 32, {}),
        "transverse_hinged": (P(mu=100.0, gamma=0.5, Sp=4.0),
                              TransverseDrive(amplitude=0.05, base="hinged", periods=1.0),
                              32, {}),
        "transverse_hinged_mu0": (P(mu=0.0, gamma=0.0, Sp=4.0),
                                  TransverseDrive(amplitude=0.05, base="hinged", periods=1.0,
                                                  start="linear"), 24, {}),
        "body_force": (P(mu=30.0, gamma=0.4), Sedimenting(weight=3.0, duration=0.2,
                                                          initial=("arc", 0.5)), 32, {}),
        "swimmer_head": (P(mu=100.0, gamma=0.5, Sp=4.0),
                         Swimmer(amplitude=60.0, periods=0.5, head_radius=0.1,
                                 active_moment=20.0, start="rest"), 32, {}),
        "swimmer_head_linear": (P(mu=100.0, gamma=0.0, Sp=4.0),
                                Swimmer(amplitude=100.0, periods=0.5), 32, {}),
        "swimmer_no_head": (P(mu=100.0, gamma=1.0, Sp=4.0),
                            Swimmer(amplitude=60.0, periods=0.5, head_radius=0.0,
                                    start="rest"), 32, {}),
    }


def measure(methods=("CompiledBDF", "ChainBDF")):
    """{case: {method: {steps, nfev, njev, nlu}}} on this tree."""
    from counterbend.nonlinear import simulate
    out = {}
    for name, (params, scene, N, kw) in _cases().items():
        out[name] = {}
        for method in methods:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = simulate(params, scene, N=N, rtol=1e-7, atol=1e-9, method=method,
                             n_frames=5, observables=(), **kw)
            out[name][method] = {k: int(getattr(r.stats, k)) for k in KEYS}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", help="write this tree's numbers to PATH (JSON)")
    ap.add_argument("--against", default=RECORD, help="the record to compare with")
    ap.add_argument("--old", help="compare live with the tree of this Python instead")
    ap.add_argument("--json-out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.json_out:
        with open(args.json_out, "w") as fh:
            json.dump(measure(), fh)
        return 0
    mine = measure()
    if args.record:
        with open(args.record, "w") as fh:
            json.dump({"machine": f"{platform.node()} {platform.processor() or platform.machine()}",
                       "python": sys.version.split()[0], "cases": mine}, fh, indent=1,
                      sort_keys=True)
        print(f"recorded {len(mine)} cases in {args.record}")
        return 0
    if args.old:
        tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"step_stats_{os.getpid()}.json")
        subprocess.run([args.old, os.path.abspath(__file__), "--json-out", tmp], check=True,
                       cwd=os.path.dirname(tmp))
        with open(tmp) as fh:
            ref = json.load(fh)
        os.remove(tmp)
        source = args.old
    else:
        with open(args.against) as fh:
            ref = json.load(fh)["cases"]
        source = args.against
    bad = 0
    print(f"step statistics (steps, nfev, njev, nlu) against {source}")
    for name, per in mine.items():
        for method, got in per.items():
            want = ref.get(name, {}).get(method)
            same = want == got
            bad += not same
            w = "missing" if want is None else tuple(want[k] for k in KEYS)
            print(f"  {name:26s} {method:12s} {tuple(got[k] for k in KEYS)!s:28s} "
                  f"{'identical' if same else f'DIFFERENT (reference {w})'}")
    print("all identical" if not bad else f"{bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
