"""The LEBT over the wire: per-step latency and a short ES run through the soft IOC against the same run in
process (same seed, same actions), beside the do-nothing controller (the initial setting held).

The IOC (``esdrl-ioc``) runs as a separate process on a free localhost port with the robustness study's time
variation inside; the client is ``plant=epics``. ES is the study's (conf/controller/lebt.yaml: parameter form,
k = 15, from and following the setting in force). Prints the latency per control step (the client's write,
measurement and read, and the whole step) against the in-process step, and the largest difference between the
two runs' objectives and settings, three ways in the same run: one PV per magnet (20 setpoint puts, a trigger, 22
readback and 10 reading gets per step), the array PVs (one setpoint put, a trigger, one batch of 12 gets), and the
step exchange of the shipped map (one put of the setpoints that measures, the readings waveform delivered by a
monitor); each way's overhead over the in-process step (median wire step minus median in-process step) against
the target of at most 3 ms per control step (issue #34), and its ratio to the array PVs' overhead. Timings are
wall-clock: on a machine shared with other work they vary from run to run.

    python scripts/bench_epics.py --steps 150 --seed 0
"""

from __future__ import annotations

import argparse
import os
import platform
import socket
import subprocess
import sys
import time

import torch
from hydra.utils import instantiate
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import Compose, TensorDictPrimer, TransformedEnv, step_mdp

from esdrl import keys
from esdrl.control.es import BoundedES
from esdrl.hparams import ESConfig
from esdrl.plants.epics.conf import IOCConf
from esdrl.plants.epics.env import EPICSEnv
from esdrl.plants.epics.ioc import DEFAULT_CONFIG
from esdrl.plants.epics.pvmap import load_pv_map
from esdrl.plants.lebt.env import LEBTEnv

TARGET_MS = 3.0  # overhead per control step over Channel Access on localhost (issue #34)
APPLIED = ("plant", "applied_action")
SETTING = ("plant", "setting")


def es_policy():
    config = ESConfig(
        n_params=22, alpha=0.0025, omega=1.0, k=15.0, dt=1.0, form="parameter", maximize=True, low=-1.0, high=1.0
    )
    es = BoundedES(config, init_key=APPLIED, track_key=APPLIED)
    copy = TensorDictModule(lambda a: a.clone(), in_keys=[keys.ACTION_ES], out_keys=[keys.ACTION])
    return TensorDictSequential(es, copy), TensorDictPrimer(es.primer_specs(), expand_specs=True)


def hold_policy():
    return TensorDictModule(lambda s: torch.zeros_like(s), in_keys=[SETTING], out_keys=[keys.ACTION]), None


def run(env, make_policy, steps):
    policy, primer = make_policy()
    env = TransformedEnv(env, primer) if primer is not None else TransformedEnv(env)
    td, rec, times = env.reset(), {"objective": [], "setting": []}, []
    for _ in range(steps):
        start = time.perf_counter()
        out = env.step(policy(td))
        times.append(time.perf_counter() - start)
        rec["objective"].append(out["next", keys.OBJECTIVE].clone())
        rec["setting"].append(out["next", SETTING].clone())
        td = step_mdp(out, keep_other=True)
    return {k: torch.cat(v) for k, v in rec.items()}, torch.tensor(times)


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=150)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    conf = IOCConf.load(DEFAULT_CONFIG)
    port = free_port()
    env_vars = {**os.environ, "EPICS_CA_AUTO_ADDR_LIST": "NO", "EPICS_CA_ADDR_LIST": "127.0.0.1"}
    cmd = [sys.executable, "-m", "esdrl.plants.epics.ioc", "--port", str(port), "--seed", str(args.seed)]
    ioc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env_vars, text=True)
    try:
        print(ioc.stdout.readline().strip())
        print(f"CPU: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; torch threads 1")
        results, overhead = {}, {}
        raw = load_pv_map(conf.pvs).raw()
        arrays = {**raw, "step_array": None, "readings": None}
        scalars = {**arrays, "setpoint_array": None, "readback_array": None}
        ways = (("scalars", scalars), ("arrays", arrays), ("step", conf.pvs))
        for name, make in (("es", es_policy), ("hold", hold_policy)):
            local = LEBTEnv(batch_size=1, seed=args.seed, initial_condition="random", max_steps=None)
            local = TransformedEnv(local, Compose(*[instantiate(t) for t in conf.machine.transforms.values()]))
            loc, lt = run(local, make, args.steps)
            for pvs, pv_map in ways:
                wire = EPICSEnv(pv_map, address_list=[f"127.0.0.1:{port}"], server_port=port, seed=args.seed)
                w, wt = run(wire, make, args.steps)
                io = torch.tensor(wire.latencies[-args.steps :])
                wire.close()
                overhead[name, pvs] = float(wt.median() - lt.median())
                if pvs == "step":
                    results[name] = (w, loc)
                print(
                    f"{name:5s} {pvs:7s} step median: wire {1e3 * wt.median():.2f} ms (of which I/O incl. the "
                    f"machine's solve {1e3 * io.median():.2f} ms), in process {1e3 * lt.median():.2f} ms; overhead "
                    f"{1e3 * overhead[name, pvs]:.2f} ms/step (p95 wire {1e3 * wt.quantile(0.95):.2f} ms)"
                )
                print(
                    f"      agreement over {args.steps} steps: max |Δ objective| "
                    f"{(w['objective'] - loc['objective']).abs().max():.3g}, max |Δ setting| "
                    f"{(w['setting'] - loc['setting']).abs().max():.3g} T/m; bit-identical: "
                    f"{torch.equal(w['objective'], loc['objective']) and torch.equal(w['setting'], loc['setting'])}"
                )
            print(
                f"{name:5s} overhead ratio to the array PVs' (same run): scalars "
                f"{overhead[name, 'scalars'] / overhead[name, 'arrays']:.2f}, step exchange "
                f"{overhead[name, 'step'] / overhead[name, 'arrays']:.2f}"
            )
        for name in ("es", "hold"):
            figures = []
            for pvs, _ in ways:
                ms = 1e3 * overhead[name, pvs]
                figures.append(f"{pvs} {ms:.2f} ms ({'met' if ms <= TARGET_MS else 'missed'})")
            print(f"{name:5s} overhead per step against the target (≤ {TARGET_MS:g} ms): {', '.join(figures)}")
        for where, i in (("wire", 0), ("in process", 1)):
            es, hold = results["es"][i]["objective"].mean(), results["hold"][i]["objective"].mean()
            print(f"mean objective ({where}): ES {es:.4f}, do-nothing {hold:.4f}, ES - do-nothing {es - hold:+.4f}")
    finally:
        ioc.kill()
        ioc.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
