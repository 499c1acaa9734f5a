#!/usr/bin/env python3
"""Write hydro_nav_policy/algorithms/<name>.py: upstream train() verbatim + marked blocks.

Each regularized algorithm's ``train()`` is the installed (pinned) upstream source with the
``# >>> hydro-reg`` blocks inserted after exact anchor lines. Run this after upgrading
stable-baselines3 / sb3-contrib (the pinned-hash test in test_algorithms.py tells you when),
review the diff, and update the pins. ``--check`` only reports whether the files are current.
(HydroDDPG is hand-written: upstream DDPG reuses TD3.train, so it reuses HydroTD3's.)
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "hydro_nav_policy" / "hydro_nav_policy" / "algorithms"

def block(lines: list[str]) -> list[str]:
    """Lines wrapped in the hydro-reg markers."""
    return ["# >>> hydro-reg", *lines, "# <<< hydro-reg"]


SPECS: dict[str, dict] = {}


def spec(name, mod, cls, pkg, imports, hook, spaces, inserts, doc):
    """Register one algorithm: upstream module/class, imports train() needs, hook path,
    supported action spaces, (anchor line, block) insertions and where the term enters."""
    SPECS[name] = dict(mod=mod, cls=cls, pkg=pkg, imports=imports, hook=hook, spaces=spaces,
                       inserts=inserts, doc=doc)

def actor_box(tensor: str) -> list[str]:
    """Actor-critic: add the term to the actor loss, on the actor's action ``tensor``."""
    return block([
        "if self.hydro_reg.enabled:  # Eq. 11: L_actor + L_speed + L_posture",
        f"    actor_loss = actor_loss + self._hydro.from_box_action({tensor}, "
        "replay_data.observations)",
    ])


ppo_line = "loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss"


def ppo_block(args: str) -> list[str]:
    """PPO-family / A2C: add the term to the loss, on the captured action_net output."""
    return block([
        "if self.hydro_reg.enabled:  # Eq. 11 on the action_net output of evaluate_actions()",
        f"    loss = loss + self._hydro_policy_loss(rollout_data.observations{args})",
    ])


def dqn_first(expr: str) -> list[str]:
    """DQN-family: the term on softmax(Q / tau) of the all-action Q-values ``expr``."""
    return block([
        "# the softmax(Q / tau) policy over the Q-values just computed",
        f"hydro_loss = self._hydro.from_q_values({expr}, replay_data.observations) "
        "if self.hydro_reg.enabled else None",
    ])


dqn_second = block(["if hydro_loss is not None:  # Eq. 11", "    loss = loss + hydro_loss"])

spec("sac", "stable_baselines3.sac.sac", "SAC", "stable_baselines3",
     ["import numpy as np", "import torch as th", "from torch.nn import functional as F",
      "from stable_baselines3.common.utils import polyak_update"],
     None, "(spaces.Box,)",
     [("actor_losses.append(actor_loss.item())", actor_box("actions_pi"))],
     "the actor loss, on ``actions_pi`` (the reparameterized action train() samples)")
spec("tqc", "sb3_contrib.tqc.tqc", "TQC", "sb3_contrib",
     ["import numpy as np", "import torch as th",
      "from sb3_contrib.common.utils import quantile_huber_loss",
      "from stable_baselines3.common.utils import polyak_update"],
     None, "(spaces.Box,)",
     [("actor_losses.append(actor_loss.item())", actor_box("actions_pi"))],
     "the actor loss, on ``actions_pi`` (the reparameterized action train() samples)")
spec("td3", "stable_baselines3.td3.td3", "TD3", "stable_baselines3",
     ["import numpy as np", "import torch as th", "from torch.nn import functional as F",
      "from stable_baselines3.common.utils import polyak_update"],
     "actor", "(spaces.Box,)",
     [("actor_losses.append(actor_loss.item())", actor_box("self._hydro_output"))],
     "the (delayed) actor loss, on ``self.actor(obs)`` of the actor-loss line (forward hook)")
spec("dqn", "stable_baselines3.dqn.dqn", "DQN", "stable_baselines3",
     ["import numpy as np", "import torch as th", "from torch.nn import functional as F"],
     None, "(spaces.Discrete,)",
     [("current_q_values = self.q_net(replay_data.observations)", dqn_first("current_q_values")),
      ("losses.append(loss.item())", dqn_second)],
     "the TD loss, as a term on softmax(Q / tau) over the Q-values of ``q_net(obs)``")
spec("qrdqn", "sb3_contrib.qrdqn.qrdqn", "QRDQN", "sb3_contrib",
     ["import numpy as np", "import torch as th",
      "from sb3_contrib.common.utils import quantile_huber_loss"],
     None, "(spaces.Discrete,)",
     [("current_quantiles = self.quantile_net(replay_data.observations)",
       dqn_first("current_quantiles.mean(dim=1)")),
      ("losses.append(loss.item())", dqn_second)],
     "the quantile loss, as a term on softmax(Q / tau), Q the mean of ``quantile_net(obs)``")
spec("ppo", "stable_baselines3.ppo.ppo", "PPO", "stable_baselines3",
     ["import numpy as np", "import torch as th",       "from torch.nn import functional as F",
      "from stable_baselines3.common.utils import explained_variance"],
     "policy.action_net", "(spaces.Box, spaces.Discrete)",
     [(ppo_line, ppo_block(""))],
     "the PPO loss, on the ``action_net`` output (Gaussian mean or logits) of evaluate_actions()")
spec("a2c", "stable_baselines3.a2c.a2c", "A2C", "stable_baselines3",
     ["import torch as th",       "from torch.nn import functional as F",
      "from stable_baselines3.common.utils import explained_variance"],
     "policy.action_net", "(spaces.Box, spaces.Discrete)",
     [(ppo_line, ppo_block(""))],
     "the A2C loss, on the ``action_net`` output (Gaussian mean or logits) of evaluate_actions()")
spec("recurrent_ppo", "sb3_contrib.ppo_recurrent.ppo_recurrent", "RecurrentPPO", "sb3_contrib",
     ["import numpy as np", "import torch as th",
      "from stable_baselines3.common.utils import explained_variance"],
     "policy.action_net", "(spaces.Box, spaces.Discrete)",
     [(ppo_line, ppo_block(", valid=mask"))],
     "the PPO loss over the unpadded samples (``mask``), on the ``action_net`` output")
spec("maskable_ppo", "sb3_contrib.ppo_mask.ppo_mask", "MaskablePPO", "sb3_contrib",
     ["import numpy as np", "import torch as th", "from torch.nn import functional as F",
      "from stable_baselines3.common.utils import explained_variance"],
     "policy.action_net", "(spaces.Discrete,)",
     [(ppo_line, ppo_block(", action_masks=rollout_data.action_masks"))],
     "the PPO loss, on the masked logits of the ``action_net`` output")
spec("trpo", "sb3_contrib.trpo.trpo", "TRPO", "sb3_contrib",
     ["import copy", "from functools import partial", "", "import numpy as np",
      "import torch as th",
      "from stable_baselines3.common.distributions import kl_divergence",
      "from torch.nn import functional as F",
      "from stable_baselines3.common.type_aliases import RolloutBufferSamples",
      "from stable_baselines3.common.utils import explained_variance",
      "from sb3_contrib.common.utils import conjugate_gradient_solver"],
     "policy.action_net", "(spaces.Box, spaces.Discrete)",
     [("policy_objective = (advantages * ratio).mean()", block([
         "if self.hydro_reg.enabled:  # Eq. 11: the surrogate (maximized) minus the regularizer",
         "    policy_objective = policy_objective - self._hydro_policy_loss("
         "rollout_data.observations)"])),
      ("new_policy_objective = (advantages * ratio).mean()", block([
         "if self.hydro_reg.enabled:  # the line search compares the same regularized objective",
         "    new_policy_objective = new_policy_objective - self._hydro_policy_loss(",
         "        rollout_data.observations, log=False",
         "    )"]))],
     "the surrogate objective (gradient and line search), on the ``action_net`` output")



def render(name: str, s: dict) -> str:
    """Source of one module (before ruff's import sorting)."""
    up = getattr(importlib.import_module(s["mod"]), s["cls"])
    out, done = [], set()
    for line in inspect.getsource(up.train).rstrip("\n").split("\n"):
        out.append(line)
        for anchor, blk in s["inserts"]:
            if line.strip() == anchor:
                indent = line[: len(line) - len(line.lstrip())]
                out.extend(indent + b for b in blk)
                done.add(anchor)
    missing = {a for a, _ in s["inserts"]} - done
    if missing:
        raise SystemExit(f"{name}: anchor lines not found in upstream train(): {missing}")
    out.extend("        " + b for b in block(["self._hydro.flush(self.logger)"]))
    cls = "Hydro" + s["cls"]
    imports = "\n".join(s["imports"])
    package = ".".join(s["mod"].split(".")[:-1])
    return f'''"""{cls}: upstream ``{s["pkg"]}`` {s["cls"]} with Hydrodynamics Regularization.

``train()`` is {s["cls"]}.train copied verbatim (the installed, pinned version) by
scripts/generate_hydro_algorithms.py; the only additions are the blocks marked
``# >>> hydro-reg`` (Eq. 11). The term enters {s["doc"]}.
"""

from __future__ import annotations

from typing import ClassVar

{imports}
from gymnasium import spaces
from {package} import {s["cls"]}

from hydro_nav_policy.algorithms.mixin import HydroRegMixin


class {cls}(HydroRegMixin, {s["cls"]}):
    """{s["cls"]} + L_speed + L_posture; ``hydro_reg`` / ``action_map`` kwargs (saved)."""

    hydro_output_module: ClassVar[str | None] = {json.dumps(s["hook"]).replace("null", "None")}
    hydro_action_spaces: ClassVar[tuple[type[spaces.Space], ...]] = {s["spaces"]}

{chr(10).join(out)}
'''


def write(path: Path, text: str) -> None:
    """Write, sort imports with ruff, and add the file-level noqa the verbatim code needs."""
    path.write_text(text)
    config = ["--config", str(ROOT / "pyproject.toml")]
    subprocess.run(["ruff", "check", "-q", "--fix", "--select", "I,F401", *config, str(path)],
                   check=False)
    res = subprocess.run(["ruff", "check", "--output-format", "json", *config, str(path)],
                         capture_output=True, text=True, check=False)
    codes = sorted({e["code"] for e in json.loads(res.stdout or "[]")})
    if codes:
        path.write_text(f"# ruff: noqa: {', '.join(codes)}\n" + path.read_text())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="only compare, exit 1 if out of date")
    args = p.parse_args()
    stale = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, s in SPECS.items():
            target = OUT / f"{name}.py"
            path = Path(tmp) / target.name if args.check else target
            write(path, render(name, s))
            if args.check and (not target.exists() or target.read_text() != path.read_text()):
                stale.append(target.name)
    if args.check:
        print("out of date: " + ", ".join(stale) if stale else "all up to date")
        sys.exit(1 if stale else 0)
    print(f"wrote {len(SPECS)} modules to {OUT}")


if __name__ == "__main__":
    main()
