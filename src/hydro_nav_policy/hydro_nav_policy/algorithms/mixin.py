"""What every regularized algorithm shares: config, hidden "hydro" key, policy-output capture.

A regularized algorithm is ``class HydroX(HydroRegMixin, X)`` whose ``train()`` is upstream's,
copied verbatim, plus the lines marked ``# >>> hydro-reg``. Those lines call
``self._hydro`` (a ``HydroRegularizer``) on tensors ``train()`` already computes; for
algorithms whose actor output is computed inline (TD3/DDPG: ``self.actor(obs)``; PPO-family,
A2C and TRPO: the ``action_net`` output inside ``evaluate_actions``/``get_distribution``), a
forward hook keeps a reference to that output in ``self._hydro_output``, so no extra forward
pass runs.
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import torch as th
from gymnasium import spaces

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroCombinedExtractor
from hydro_nav_policy.regularization import HydroRegConfig, HydroRegularizer


class HydroRegMixin:
    """Adds ``hydro_reg`` and ``action_map`` kwargs (saved with the model) to an SB3 algorithm."""

    #: dotted attribute path of the module whose forward output is the actor's output, or None
    #: when ``train()`` already holds that tensor in a local variable
    hydro_output_module: ClassVar[str | None] = None
    #: action spaces the algorithm's regularized train() supports
    hydro_action_spaces: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box, spaces.Discrete)

    def __init__(
        self,
        *args: Any,
        hydro_reg: HydroRegConfig | None = None,
        action_map: ActionMap | None = None,
        **kwargs: Any,
    ) -> None:
        self.hydro_reg = hydro_reg if hydro_reg is not None else HydroRegConfig()
        self.action_map = action_map if action_map is not None else ActionMap()
        if not isinstance(self.hydro_reg, HydroRegConfig):
            raise TypeError("hydro_reg must be a HydroRegConfig")
        if not isinstance(self.action_map, ActionMap):
            raise TypeError("action_map must be an ActionMap")
        super().__init__(*args, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_hydro", "_hydro_output", "_hydro_hook"]

    def _setup_model(self) -> None:
        obs_space = self.observation_space
        if isinstance(obs_space, spaces.Dict) and HYDRO_KEY in obs_space.spaces:
            extractor = self.policy_kwargs.setdefault(
                "features_extractor_class", HydroCombinedExtractor
            )
            if not issubclass(extractor, HydroCombinedExtractor):
                warnings.warn(
                    f"{extractor.__name__} is not a HydroCombinedExtractor: make sure "
                    f'it ignores the "{HYDRO_KEY}" key (the regularizer targets)',
                    stacklevel=2,
                )
        super()._setup_model()
        self._hydro = HydroRegularizer(self.hydro_reg, self.action_map)
        self._hydro_output: th.Tensor | None = None
        self._hydro_hook = None
        if self.hydro_reg.enabled:
            self._check_hydro_spaces()
            if self.hydro_output_module is not None:
                module = self
                for name in self.hydro_output_module.split("."):
                    module = getattr(module, name)
                self._hydro_hook = module.register_forward_hook(self._keep_hydro_output)

    def _keep_hydro_output(self, _module: th.nn.Module, _inputs: Any, output: th.Tensor) -> None:
        self._hydro_output = output

    def _check_hydro_spaces(self) -> None:
        obs_space, act_space = self.observation_space, self.action_space
        size = self.hydro_reg.layout.size
        if not (isinstance(obs_space, spaces.Dict) and HYDRO_KEY in obs_space.spaces):
            raise ValueError(f'hydro_reg.enabled needs a Dict observation with a "{HYDRO_KEY}" key')
        if obs_space.spaces[HYDRO_KEY].shape != (size,):
            raise ValueError(
                f'observation "{HYDRO_KEY}" must have shape ({size},) for '
                f"k_pedestrians={self.hydro_reg.k_pedestrians}, got "
                f"{obs_space.spaces[HYDRO_KEY].shape}"
            )
        if not isinstance(act_space, self.hydro_action_spaces):
            raise ValueError(
                f"{type(self).__name__} regularizes only "
                f"{[s.__name__ for s in self.hydro_action_spaces]} action spaces"
            )
        if isinstance(act_space, spaces.Box) and not (
            act_space.shape == (3,) and (act_space.low == -1).all() and (act_space.high == 1).all()
        ):
            raise ValueError("a continuous action space must be Box([-1, 1]^3) (ActionMap)")
        if isinstance(act_space, spaces.Discrete) and act_space.n != self.action_map.n_discrete:
            raise ValueError(
                f"a discrete action space must have action_map.n_discrete="
                f"{self.action_map.n_discrete} actions, got {act_space.n}"
            )

    def _hydro_policy_loss(
        self,
        obs: dict[str, th.Tensor],
        valid: th.Tensor | None = None,
        action_masks: th.Tensor | None = None,
        log: bool = True,
    ) -> th.Tensor:
        """Regularizer on the captured ``action_net`` output: Gaussian mean or logits."""
        out = self._hydro_output
        if isinstance(self.action_space, spaces.Box):
            return self._hydro.from_box_action(out, obs, valid, log)
        return self._hydro.from_logits(out, obs, valid, log, action_masks)
