"""Does averaging the Q-values of several trained seeds beat each seed, and does it pay for its cost?

A diagnostic behind research/learner-log.md ("an ensemble of the recipe's seeds"). The ensemble steps
every member's network on the same observation (each with its own LSTM state) and decides on the
mean of their Q-values, through the revisit rule (policy_files.TorchPolicy, as a policy.pt plays). The rule of
the ensemble and of each member is chosen on the validation episodes, as `plumeseek
revisit-penalty` chooses a file's (plumeseek.revisit_rule.choose_revisit_rule); then all of them and
the reference baseline play the same seeded test episodes, and each is paired with the baseline
episode by episode. With --cost instead, the ensemble's step is exported to ONNX (the members'
input encoding shared, their convolutions, LSTMs and heads side by side, the mean Q masked) and
timed against one member's exported step, alternating calls, batch 1, one thread.

    python research/probes/probe_ensemble.py runs/crop6c8-ar/all_random/seed{0,1,2}/policy.pt --config all_random --test-episodes 10000
    python research/probes/probe_ensemble.py runs/crop6c8-ar/all_random/seed{0,1,2}/policy.pt --cost
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from plumeseek.evaluation import evaluate
from plumeseek.revisit_rule import ESCAPE_VISITS, REVISIT_PENALTIES, choose_revisit_rule
from plumeseek.export import OPSET
from plumeseek.policy_files import TorchPolicy, load_policy_file
from plumeseek.stats import paired_difference
from plumeseek.worlds import preset_world

RULES = [{"revisit_penalty": p, "escape_visits": e} for e in ESCAPE_VISITS for p in REVISIT_PENALTIES]


class EnsembleStep(torch.nn.Module):
    """One time step of the members side by side: h and c are (layers, batch, members * hidden),
    member i's state in the i-th block of the last axis; q is the mean of the members' Q-values.
    It steps as a DRQN does (config, initial_state, step), so policy_files.TorchPolicy plays it."""

    def __init__(self, members: list):
        super().__init__()
        self.members = torch.nn.ModuleList(members)
        self.config = members[0].config
        self.hidden = self.config.lstm_hidden

    def initial_state(self, batch: int, device=None):
        shape = (self.config.lstm_layers, batch, len(self.members) * self.hidden)
        return torch.zeros(shape, device=device), torch.zeros(shape, device=device)

    def step(self, obs, h, c):
        planes = self.members[0].encode(obs)  # the members share their config, so their encoding
        qs, hs, cs = [], [], []
        for i, member in enumerate(self.members):
            block = slice(i * self.hidden, (i + 1) * self.hidden)
            out, (h_i, c_i) = member.lstm(
                member.features(planes).unsqueeze(1), (h[:, :, block].contiguous(), c[:, :, block].contiguous())
            )
            qs.append(member.head(out.squeeze(1)))
            hs.append(h_i)
            cs.append(c_i)
        return self.members[0].mask(torch.stack(qs).mean(0), obs), torch.cat(hs, 2), torch.cat(cs, 2)

    forward = step  # what torch.onnx.export traces


def load_members(paths: list[str]) -> list:
    models, payloads = zip(*(load_policy_file(p) for p in paths))
    for path, model, payload in zip(paths, models, payloads):
        if model.config != models[0].config or payload["env_config"] != payloads[0]["env_config"]:
            raise ValueError(f"{path}: an ensemble's members need one network config and one world; it differs from {paths[0]}")
    return list(models)


def chosen_rule(play, config, episodes: int) -> tuple[dict, dict]:
    """The rule of RULES best on `episodes` validation episodes, and its validation result."""
    results = [evaluate(play(rule), config, episodes=episodes, stream="validation") for rule in RULES]
    rule, table = choose_revisit_rule(RULES, [[result] for result in results], [str(config)])
    return rule, next(row for row in table if all(row[k] == v for k, v in rule.items()))


def decision_cost(step: EnsembleStep, single, calls: int) -> dict:
    """p50 microseconds of ONNX Runtime per call, batch 1, one thread: the ensemble's graph and one member's."""
    import onnxruntime as ort

    from plumeseek.export import _StepGraph

    config = single.config
    obs = np.zeros((1, config.obs_channels, config.height, config.width), np.float32)
    obs[0, 0, config.height // 2, config.width // 2] = 1.0
    obs[0, 4] = 1.0 / (config.height * config.width)
    graphs = {}
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and LSTM batch notes
        for name, module, state in (
            ("ensemble", step, step.initial_state(1)),
            ("member", _StepGraph(single), single.initial_state(1)),
        ):
            path = Path(folder) / f"{name}.onnx"
            torch.onnx.export(
                module,
                (torch.from_numpy(obs), *state),
                path,
                dynamo=False,
                opset_version=OPSET,
                input_names=["obs", "h", "c"],
                output_names=["q", "h_out", "c_out"],
            )
            options = ort.SessionOptions()
            options.intra_op_num_threads = options.inter_op_num_threads = 1
            session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
            graphs[name] = (session, {"obs": obs, "h": state[0].numpy(), "c": state[1].numpy()})
    times = {name: [] for name in graphs}
    for _ in range(calls):
        for name, (session, feed) in graphs.items():
            started = time.perf_counter()
            session.run(None, feed)
            times[name].append(time.perf_counter() - started)
    return {name: float(np.median(t[calls // 10 :]) * 1e6) for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("policies", nargs="+", help="policy.pt files of one recipe (two or more seeds)")
    parser.add_argument("--config", default="all_random")
    parser.add_argument("--episodes", type=int, default=1000, help="validation episodes each rule is chosen on")
    parser.add_argument("--test-episodes", type=int, default=1000)
    parser.add_argument("--paired-with", default="space_aware_infotaxis", help="the baseline every policy is paired with on test")
    parser.add_argument(
        "--cost", action="store_true", help="instead of playing episodes, time the exported ensemble step against one member's"
    )
    parser.add_argument("--calls", type=int, default=3000)
    args = parser.parse_args()
    if len(args.policies) < 2:
        parser.error("give two or more policy.pt files")
    torch.set_num_threads(1)
    members = load_members(args.policies)
    step = EnsembleStep(members)
    if args.cost:
        cost = decision_cost(step, members[0], args.calls)
        print(
            f"ONNX Runtime p50 per call: ensemble of {len(members)} {cost['ensemble']:.1f} us, "
            f"one member {cost['member']:.1f} us ({cost['ensemble'] / cost['member']:.2f} x)"
        )
        return
    config = preset_world(args.config).env_config().replace(observation=members[0].config.observation)
    alone = {f"member {path}": EnsembleStep([member]) for path, member in zip(args.policies, members)}
    reference = evaluate(args.paired_with, args.config, episodes=args.test_episodes)
    print(f"{args.paired_with}: test {100 * reference.success_rate:.1f} % / {reference.steps_mean:.3f} steps")
    for name, graph in {"ensemble": step, **alone}.items():
        play = lambda rule, graph=graph: TorchPolicy(graph, **rule)  # noqa: E731
        rule, row = chosen_rule(play, config, args.episodes)
        test = evaluate(play(rule), config, episodes=args.test_episodes)
        paired = paired_difference(test.steps, reference.steps)
        print(
            f"{name}: rule {rule}; validation {100 * row['success_rate']:.1f} % / {row['steps_mean']:.3f}; "
            f"test {100 * test.success_rate:.1f} % / {test.steps_mean:.3f} steps; paired with {args.paired_with} "
            f"{paired['mean']:+.3f} (s.e. {paired['standard_error']:.3f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
