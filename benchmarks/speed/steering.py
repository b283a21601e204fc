"""Inference time of ResidualSteering against the plain policy and a naive two-call version, per
head type at batch 1 and 64 on CPU, and the MCSI training step (K = 8) against a plain BC step.

    python benchmarks/speed/steering.py [--repeats 300] [--threads 1,2]

All timings in one run, interleaved in rounds; each ratio is the median over rounds of the
ratio within a round (the machine is noisy). Columns beside the steered call:

- naive 2-call: the policy called with the instruction, then with the null, and combined;
- plain at 2B: the policy alone on the stacked batch the steered call builds (no wrapper);
- floor: plain at 2B plus one ``lerp`` of its cond and null halves, the least any steering of
  the policy can cost; the gap between it and "steered" is the wrapper's own Python work.
  (The flow head's steered call is ten guided velocity calls, so it has no one-call floor.)
- inlined (Gaussian head only): the whole steered call written out for this one policy, with
  no instruction search and no generality: what a wrapper specialised to it would cost.

Run once per torch thread count: rss-gym's evaluation runs each worker's policy on one thread.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from rss_gym.language import GrammarTeacher
from rss_gym.policies import PolicyConfig, build_policy
from rss_gym.tasks import tasks
from rss_gym.wrappers import ResidualSteering
from rss_gym.wrappers.steering_combine import _rebuilt, first_tensor

STATE_DIM = 84


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def interleaved(fns: dict, repeats: int, rounds: int = 10) -> dict[str, tuple[float, float]]:
    """{name: (median seconds, median ratio to the first fn)} over interleaved rounds."""
    times = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            times[name].append(median_time(fn, max(repeats // rounds, 5)))
    base = times[next(iter(fns))]
    return {
        name: (statistics.median(t), statistics.median([a / p for a, p in zip(t, base, strict=True)]))
        for name, t in times.items()
    }


def inference(repeats: int, threads: int) -> None:
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    instructions = [t.instruction for t in tasks("goal")]
    print(f"\ntorch threads: {threads}")
    print(
        f"{'head':9s} {'batch':>5s} {'plain ms':>9s} {'steered':>8s} {'naive 2-call':>13s} {'plain at 2B':>12s} {'floor':>6s} {'inlined':>8s}"
    )
    for head in ("gaussian", "tokens", "flow"):
        policy = build_policy(PolicyConfig(head=head, state_dim=STATE_DIM, horizon=8 if head == "flow" else 1)).eval()
        steered = ResidualSteering(policy, gamma=1.5)
        naive = ResidualSteering(policy, gamma=1.5, batched=False)
        for b in (1, 64):
            obs = {"state": torch.randn(b, STATE_DIM), "instruction": [instructions[i % 10] for i in range(b)]}
            # the forward the steered call makes (cond and null stacked), without the wrapper around it
            doubled = {"state": torch.cat([obs["state"]] * 2), "instruction": obs["instruction"] + [""] * b}

            def floor(b=b, doubled=doubled):
                x = first_tensor(policy(doubled))
                return torch.lerp(x[b:], x[:b], 1.5)

            def inlined(obs=obs, b=b):
                s = obs["state"]
                out = policy({"state": torch.cat([s, s]), "instruction": obs["instruction"] + [""] * b})
                base = out.base_dist
                loc = torch.lerp(base.loc[b:], base.loc[:b], 1.5)
                normal = _rebuilt(base, loc.shape, loc=loc, scale=base.scale[:b])
                return _rebuilt(out, loc.shape[:-1], base_dist=normal)

            fns = {
                "plain": lambda obs=obs: policy(obs),
                "steered": lambda obs=obs: steered(obs),
                "naive": lambda obs=obs: naive(obs),
                "plain2b": lambda doubled=doubled: policy(doubled),
            }
            if head != "flow":
                fns["floor"] = floor
            if head == "gaussian":
                fns["inlined"] = inlined
            with torch.no_grad():
                for fn in fns.values():  # warm the caches
                    for _ in range(20):
                        fn()
                r = interleaved(fns, repeats)
            floor_col = f"{r['floor'][1]:5.2f}x" if "floor" in r else f"{'n/a':>6s}"
            inlined_col = f"{r['inlined'][1]:7.2f}x" if "inlined" in r else f"{'n/a':>8s}"
            print(
                f"{head:9s} {b:5d} {1000 * r['plain'][0]:9.3f} {r['steered'][1]:7.2f}x "
                f"{r['naive'][1]:12.2f}x {r['plain2b'][1]:11.2f}x {floor_col} {inlined_col}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=300, help="calls per timing, spread over 10 rounds")
    parser.add_argument("--threads", default="1,2", help="comma-separated torch thread counts")
    args = parser.parse_args()
    default_threads = torch.get_num_threads()
    for threads in (int(t) for t in args.threads.split(",")):
        inference(args.repeats, threads)
    torch.set_num_threads(default_threads)
    torch.manual_seed(0)
    instructions = [t.instruction for t in tasks("goal")]
    print()

    # MCSI (K = 8) against plain BC: one optimizer step each, same number of samples per step.
    teacher = GrammarTeacher("train")
    hoods = {i: teacher.paraphrases(i, 8, seed=0) for i in instructions}
    for head in ("gaussian", "tokens", "flow"):
        policy = build_policy(PolicyConfig(head=head, state_dim=STATE_DIM, horizon=8 if head == "flow" else 1))
        opt = torch.optim.AdamW(policy.parameters(), 1e-3)
        b = 64
        state = torch.randn(b, STATE_DIM)
        actions = torch.rand(b, policy.config.horizon, 4) * 2 - 1
        instr = [instructions[i % 10] for i in range(b)]

        def step(k: int):
            if k == 1:
                obs = {"state": state, "instruction": instr}
                loss = policy.loss(obs, actions).mean()
            else:
                rows = torch.arange(b).repeat_interleave(k)
                obs = {"state": state[rows], "instruction": [p for i in instr for p in hoods[i]]}
                loss = policy.loss(obs, actions[rows]).view(-1, k).mean(1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()

        step(1), step(8)
        plain = statistics.median([median_time(lambda: step(1), 20) for _ in range(3)])
        mcsi = statistics.median([median_time(lambda: step(8), 20) for _ in range(3)])
        print(f"MCSI K=8 step / plain BC step ({head}, {b} samples): {mcsi / plain:.2f}x ({1000 * plain:.1f} ms plain)")


if __name__ == "__main__":
    main()
