"""Inference time of ResidualSteering against the plain policy and a naive two-call version, per
head type at batch 1 and 64 on CPU, and the MCSI training step (K = 8) against a plain BC step.

    python benchmarks/steering_speed.py [--repeats 200]

All timings in one run, interleaved; medians; ratios to the plain policy.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from rss_gym.policies import PolicyConfig, build_policy
from rss_gym.wrappers import ResidualSteering

from rss_gym.language import GrammarTeacher
from rss_gym.tasks import tasks

STATE_DIM = 84


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    torch.manual_seed(0)
    instructions = [t.instruction for t in tasks("goal")]
    print(f"{'head':9s} {'batch':>5s} {'plain ms':>9s} {'steered':>8s} {'naive 2-call':>13s} {'plain at 2B':>12s}")
    for head in ("gaussian", "tokens", "flow"):
        policy = build_policy(PolicyConfig(head=head, state_dim=STATE_DIM, horizon=8 if head == "flow" else 1)).eval()
        steered = ResidualSteering(policy, gamma=1.5)
        naive = ResidualSteering(policy, gamma=1.5, batched=False)
        for b in (1, 64):
            obs = {"state": torch.randn(b, STATE_DIM), "instruction": [instructions[i % 10] for i in range(b)]}
            # the forward the steered call makes (cond and null stacked), without the wrapper around it
            doubled = {"state": torch.cat([obs["state"]] * 2), "instruction": obs["instruction"] + [""] * b}
            with torch.no_grad():
                for model in (policy, steered, naive):  # warm the caches
                    model(obs)
                policy(doubled)
                t = {name: [] for name in ("plain", "steered", "naive", "plain2b")}
                for _ in range(5):  # interleaved rounds
                    t["plain"].append(median_time(lambda: policy(obs), args.repeats // 5))
                    t["steered"].append(median_time(lambda: steered(obs), args.repeats // 5))
                    t["naive"].append(median_time(lambda: naive(obs), args.repeats // 5))
                    t["plain2b"].append(median_time(lambda: policy(doubled), args.repeats // 5))
            plain = statistics.median(t["plain"])
            print(
                f"{head:9s} {b:5d} {1000 * plain:9.3f} {statistics.median(t['steered']) / plain:7.2f}x "
                f"{statistics.median(t['naive']) / plain:12.2f}x {statistics.median(t['plain2b']) / plain:11.2f}x"
            )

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
