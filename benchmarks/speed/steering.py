"""Inference time of ResidualSteering against its floor, the plain policy and a naive two-call
version, per head type at batch 1 and 64 on CPU (and a CNN image policy at batch 1), and the MCSI
training step (K = 8) against a plain BC step.

    python benchmarks/speed/steering.py [--repeats 1000] [--threads 1,2]

All timings in one run, interleaved in rounds of one call of each function; each ratio is the
median over rounds of the ratio within a round (the machine is noisy). Columns:

- plain ms: the policy's own call on the batch, the unit of the next four columns;
- steered: ``ResidualSteering(policy, gamma=1.5)`` on the batch;
- naive 2-call: the policy called with the instruction, then with the null, and combined;
- plain at 2B: the policy alone on the stacked batch the steered call builds (no wrapper);
- floor: plain at 2B plus the ``lerp`` of its cond and null halves (at each denoising step for
  the flow head: its velocity at 2B, the context computed once), the least any steering of the
  policy can cost; the gap between it and "steered" is the wrapper's own work;
- steered / floor: that gap as a ratio, the number the targets are stated in;
- inlined (Gaussian head only): the whole steered call written out for this one policy, with
  no instruction search and no generality: what a wrapper specialised to it would cost.

The last lines give steered / floor for the targets: the Gaussian MLP at batch 1 (<= 1.15x), a
policy whose forward takes 1 ms or more, the CNN image policy (<= 1.03x), and the 10-step flow
head at batch 1 (<= 1.05x). Run once per torch thread count: rss-gym's evaluation runs each
worker's policy on one thread.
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
from rss_gym.wrappers.output_tree import first_floating, rebuilt

STATE_DIM = 84
IMAGE_SIZE = (128, 128)
TARGETS = {"gaussian": 1.15, "image": 1.03, "flow": 1.05}  # steered / floor at batch 1


def interleaved(fns: dict, calls: int) -> dict[str, list[float]]:
    """{name: [seconds of its call in each round]}: ``calls`` rounds of one call of each function,
    in an order that turns from round to round, so that the load of the machine at a moment
    falls on all of them alike."""
    times = {name: [] for name in fns}
    names = list(fns)
    for i in range(calls):
        for name in names[i % len(names) :] + names[: i % len(names)]:
            start = time.perf_counter()
            fns[name]()
            times[name].append(time.perf_counter() - start)
    return times


def ratio(times: dict[str, list[float]], name: str, base: str) -> float:
    """The median over rounds of ``name``'s time over ``base``'s in the same round."""
    return statistics.median([a / p for a, p in zip(times[name], times[base], strict=True)])


def build(head: str) -> torch.nn.Module:
    if head == "image":  # the Gaussian head over a small CNN: a forward of over 1 ms at batch 1
        config = PolicyConfig(head="gaussian", state_dim=STATE_DIM, image_size=IMAGE_SIZE)
    else:
        config = PolicyConfig(head=head, state_dim=STATE_DIM, horizon=8 if head == "flow" else 1)
    return build_policy(config).eval()


def inference(repeats: int, threads: int) -> dict[str, float]:
    """Prints the table for ``threads`` torch threads; returns steered / floor at batch 1 per head."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    instructions = [t.instruction for t in tasks("goal")]
    print(f"\ntorch threads: {threads}")
    print(
        f"{'head':9s} {'batch':>5s} {'plain ms':>9s} {'steered':>8s} {'naive 2-call':>13s} {'plain at 2B':>12s} "
        f"{'floor':>6s} {'steered/floor':>14s} {'inlined':>8s}"
    )
    at_batch_1, plain_ms = {}, {}
    for head in ("gaussian", "tokens", "flow", "image"):
        policy = build(head)
        steered = ResidualSteering(policy, gamma=1.5)
        naive = ResidualSteering(policy, gamma=1.5, batched=False)
        for b in (1,) if head == "image" else (1, 64):
            obs = {"state": torch.randn(b, STATE_DIM), "instruction": [instructions[i % 10] for i in range(b)]}
            if head == "image":
                obs["image"] = torch.randint(0, 256, (b, *IMAGE_SIZE, 3), dtype=torch.uint8)
            # the forward the steered call makes (cond and null stacked), without the wrapper around it
            doubled = {k: torch.cat([v, v]) for k, v in obs.items() if k != "instruction"}
            doubled["instruction"] = obs["instruction"] + [policy.null_instruction] * b

            def floor(b=b, doubled=doubled):
                x = first_floating(policy(doubled))
                return torch.lerp(x[b:], x[:b], 1.5)

            def flow_floor(b=b, doubled=doubled):
                context = policy.context(doubled)

                def velocity(x_t, t, obs):
                    v = policy.velocity(x_t, t, obs, context=context)
                    torch.lerp(v[b:], v[:b], 1.5)  # the combination's cost (x_t stays 2B: its result is left)
                    return v

                return policy.sample(doubled, velocity_fn=velocity)

            def inlined(obs=obs, b=b):
                s = obs["state"]
                out = policy(
                    {"state": torch.cat([s, s]), "instruction": obs["instruction"] + [policy.null_instruction] * b}
                )
                base = out.base_dist
                loc = torch.lerp(base.loc[b:], base.loc[:b], 1.5)
                normal = rebuilt(base, loc.shape, loc=loc, scale=base.scale[:b])
                return rebuilt(out, loc.shape[:-1], base_dist=normal)

            fns = {
                "plain": lambda obs=obs: policy(obs),
                "steered": lambda obs=obs: steered(obs),
                "naive": lambda obs=obs: naive(obs),
                "plain2b": lambda doubled=doubled: policy(doubled),
                "floor": flow_floor if head == "flow" else floor,
            }
            if head == "gaussian":
                fns["inlined"] = inlined
            with torch.no_grad():
                start = time.perf_counter()
                for fn in fns.values():  # warm the caches
                    for _ in range(20):
                        fn()
                per_call = (time.perf_counter() - start) / (20 * len(fns))
                # at most about 3 s per function for the slow policies, at least 50 calls
                r = interleaved(fns, max(50, min(repeats, int(3.0 / per_call))))
            over_floor = ratio(r, "steered", "floor")
            if b == 1:
                at_batch_1[head], plain_ms[head] = over_floor, 1000 * statistics.median(r["plain"])
            inlined_col = f"{ratio(r, 'inlined', 'plain'):7.2f}x" if "inlined" in r else f"{'n/a':>8s}"
            print(
                f"{head:9s} {b:5d} {1000 * statistics.median(r['plain']):9.3f} {ratio(r, 'steered', 'plain'):7.2f}x "
                f"{ratio(r, 'naive', 'plain'):12.2f}x {ratio(r, 'plain2b', 'plain'):11.2f}x "
                f"{ratio(r, 'floor', 'plain'):5.2f}x {over_floor:13.3f}x {inlined_col}"
            )
    names = {
        "gaussian": "Gaussian MLP",
        "image": "CNN image policy",
        "flow": f"flow head, {build('flow').config.flow_steps} steps",
    }
    for head, target in TARGETS.items():
        verdict = "met" if at_batch_1[head] <= target else "NOT met"
        if head == "image" and plain_ms[head] < 1.0:  # the target is for a forward of 1 ms or more
            verdict += f"; but its forward took {plain_ms[head]:.2f} ms here, under the 1 ms the target is for"
        print(
            f"steered / floor, {names[head]} ({plain_ms[head]:.2f} ms plain), batch 1: {at_batch_1[head]:.3f}x "
            f"(target <= {target:.2f}x: {verdict})"
        )
    return at_batch_1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=1000, help="rounds (calls of each function) per row")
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
        r = interleaved({"plain": lambda: step(1), "mcsi": lambda: step(8)}, 40)
        plain_ms = 1000 * statistics.median(r["plain"])
        print(
            f"MCSI K=8 step / plain BC step ({head}, {b} samples): {ratio(r, 'mcsi', 'plain'):.2f}x "
            f"({plain_ms:.1f} ms plain)"
        )


if __name__ == "__main__":
    main()
