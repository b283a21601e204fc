"""LeRobotPolicy: a LeRobot pretrained policy (SmolVLA, ACT, ...) that follows rss-gym's policy
protocol (:mod:`rss_gym.policies.protocol`), loaded from a local folder.

**Loading.** A LeRobot policy folder holds ``config.json`` and ``model.safetensors`` (what
``policy.save_pretrained`` writes) and, when saved with them, its ``policy_preprocessor.json`` /
``policy_postprocessor.json`` pipelines (tokenizer, normalization, device) and their state files.
The policy is loaded with LeRobot's own loaders: ``PreTrainedConfig.from_pretrained``, the
config type's ``PreTrainedPolicy.from_pretrained(folder)`` and
``PolicyProcessorPipeline.from_pretrained`` for the pipelines (fresh ones from the config when
the folder has none). Nothing is fetched when everything the folder names is local; a config that
names a Hugging Face Hub id (SmolVLA's ``vlm_model_name``) resolves it through huggingface_hub
(``HF_HUB_OFFLINE=1``: from its cache only). Needs ``lerobot`` (see the ``lerobot-policy`` extra).

**Keys.** Each input feature the policy's config declares (``config.input_features``: cameras,
state) is fed from one rss-gym observation key, found by :data:`OBS_FEATURES` (rss-gym key ->
the LeRobot feature names it may feed, the first one the config declares wins): ``image`` ->
``observation.images.image`` (LeRobot's LIBERO name for the agent-view camera, and
``observation.image``), ``wrist_image`` -> ``observation.images.wrist_image`` (or LIBERO's
``observation.images.image2``), ``state`` -> ``observation.state``. ``keys=`` replaces the table
with an exact map (rss-gym key -> feature), e.g. ``{"image": "observation.images.top"}``. A
declared feature that no key feeds is refused when loading, naming both sides. Images come as
uint8 (N, H, W, 3) and go in as float (N, 3, H, W) in [0, 1], as LeRobot's env processing hands
them over; the instruction goes in as the ``"task"``; the state as float32. The Tabletop env
gives ``wrist_image`` with ``wrist_camera=True``.

**Chunks and episodes.** Each call returns, for its N rows, the first ``n_action_steps`` actions
of the policy's chunk, unnormalized by its postprocessor: a (N, n_action_steps, A) torch tensor
on the CPU. LeRobot's ``select_action`` does the same with an action queue: it fills the queue
with those ``n_action_steps`` actions, pops one per env step and asks the model again when the
queue is empty. rss-gym's runner executes the returned chunk open loop, one action per step, and
asks again for a slot when its chunk is spent: the same actions at the same cadence, per env
slot rather than one queue for the whole batch. ``reset(slot)`` calls the policy's ``reset()``
(it clears the policy's queues; the chunk path here keeps nothing between calls). Policies that
stack several past observations (``n_obs_steps`` > 1) are refused: their history would mix the
rows of different slots, as rss-gym asks only the slots whose chunk is spent.

**Steering.** ``ResidualSteering(LeRobotPolicy(folder), gamma=g)`` works as for any policy. A
policy that answers whole chunks is steered on its chunks; a flow-matching one whose sampler this
module can step (SmolVLA: :data:`SAMPLERS`) is a :class:`LeRobotFlowPolicy`, a
:class:`~rss_gym.policies.protocol.SamplerPolicy`, steered at every denoising step: the prompt
enters SmolVLA's velocity only through the prefix (images, language, state) whose key/value cache
is filled once per call, so :meth:`LeRobotFlowPolicy.context` is that cache; the steering builds
it for the instruction and for the null (one forward of the doubled batch, or two with
``batched=False``) and each Euler step runs ``denoise_step`` on the shared x_t with both and
combines ``v_null + g * (v_cond - v_null)``. With two prefixes each branch is computed as the
policy alone computes it (gamma 0 gives the null prompt's chunk bit for bit); in one doubled
forward the null's tokens are padded to the instruction's length, equal up to float rounding. The sampler's time is given to the steering in
rss-gym's convention, 0 at the noise and 1 at the actions (progress), while LeRobot's runs from
1 to 0: ``velocity(x_t, t)`` runs LeRobot's step at time ``1 - t``, so a steering schedule
(``start`` / ``stop``, ``schedule``) reads the progress of the run.

>>> policy = LeRobotPolicy("runs/smolvla_tabletop")  # doctest: +SKIP
>>> policy.obs_keys  # doctest: +SKIP
('image', 'wrist_image', 'state')
>>> ResidualSteering(policy, gamma=1.5)(batch).shape  # doctest: +SKIP
torch.Size([8, 5, 4])
"""

from __future__ import annotations

import glob
import importlib.util
import json
import logging
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from rss_gym.policies.protocol import resolve_device

__all__ = ["OBS_FEATURES", "SAMPLERS", "LeRobotFlowPolicy", "LeRobotPolicy", "Prefix", "ensure_torchvision_ops"]

log = logging.getLogger(__name__)

#: rss-gym observation key -> the LeRobot input features it may feed, in order of preference:
#: a key feeds the first of its features that the policy's config declares.
OBS_FEATURES: dict[str, tuple[str, ...]] = {
    "image": ("observation.images.image", "observation.image"),
    "wrist_image": ("observation.images.wrist_image", "observation.images.image2"),
    "state": ("observation.state",),
}

#: LeRobot policy types (``config.type``) whose sampler :class:`LeRobotFlowPolicy` steps itself,
#: so that steering reaches every denoising step.
SAMPLERS = ("smolvla",)

INSTALL = (
    "lerobot 0.4.4 installed with --no-deps beside rss-gym's torch, then pip install 'rss-gym[lerobot-policy]' "
    "(the README's LeRobot section)"
)
PREPROCESSOR = "policy_preprocessor.json"
POSTPROCESSOR = "policy_postprocessor.json"


def ensure_torchvision_ops() -> None:
    """Let ``import torchvision`` succeed where its compiled operators cannot load.

    PyPI's torchvision build for a torch release may be a CUDA build whose ``_C`` library does
    not load beside a CPU torch; torchvision then fails at import on registering its fake
    ``nms`` kernel (``operator torchvision::nms does not exist``), and LeRobot imports
    ``torchvision.transforms`` with its configs. This loads the library as torchvision itself
    would and, only if that fails, defines the schemas of ``torchvision::nms`` and
    ``torchvision::qnms`` so that the import goes through (the compiled operators stay
    unavailable; LeRobot's policies do not call them). Does nothing once torchvision is imported.
    """
    if "torchvision" in sys.modules:
        return
    spec = importlib.util.find_spec("torchvision")
    if spec is None or not spec.submodule_search_locations:
        return
    for library in glob.glob(os.path.join(spec.submodule_search_locations[0], "_C.*")):
        try:
            torch.ops.load_library(library)
        except OSError:
            continue
        break
    if _has_op("nms"):
        return
    log.info("torchvision's compiled operators do not load here: defining the nms / qnms schemas only")
    for op in ("nms", "qnms"):
        if not _has_op(op):
            torch.library.define(f"torchvision::{op}", "(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")


def _has_op(name: str) -> bool:
    try:
        getattr(torch.ops.torchvision, name)
    except (AttributeError, RuntimeError):
        return False
    return True


def _lerobot() -> Any:
    """LeRobot's modules this adapter uses, imported when a policy is loaded."""
    ensure_torchvision_ops()
    try:
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.configs.types import FeatureType
        from lerobot.policies import factory
        from lerobot.processor import PolicyProcessorPipeline
        from lerobot.processor.converters import (
            batch_to_transition,
            policy_action_to_transition,
            transition_to_batch,
            transition_to_policy_action,
        )
    except ImportError as e:
        raise ImportError(f"LeRobotPolicy needs lerobot ({e}); install it with {INSTALL}") from e
    return _Modules(
        PreTrainedConfig,
        FeatureType,
        factory,
        PolicyProcessorPipeline,
        (batch_to_transition, transition_to_batch),
        (policy_action_to_transition, transition_to_policy_action),
    )


class _Modules(NamedTuple):
    PreTrainedConfig: Any
    FeatureType: Any
    factory: Any
    Pipeline: Any
    batch_converters: tuple[Callable, Callable]
    action_converters: tuple[Callable, Callable]


def _config_type(folder: Path) -> str:
    """The policy type a LeRobot policy folder's ``config.json`` names (its ``"type"``)."""
    config = folder / "config.json"
    if not folder.is_dir():
        raise FileNotFoundError(f"no LeRobot policy folder {folder}")
    if not config.is_file():
        raise FileNotFoundError(f"{folder} is no LeRobot policy folder: it has no config.json")
    kind = json.loads(config.read_text()).get("type")
    if not isinstance(kind, str):
        raise ValueError(f"{config} names no policy type (its 'type' is {kind!r})")
    return kind


class LeRobotPolicy:
    """A LeRobot pretrained policy as an rss-gym policy: ``policy(batch) -> (N, k, A)`` chunks.

    ``path`` is a LeRobot policy folder (see the module docstring); ``device`` where the policy
    runs (``"auto"``: CUDA when torch sees one, else the CPU); ``keys`` an exact map of rss-gym
    observation key -> LeRobot input feature replacing :data:`OBS_FEATURES`; ``n_action_steps``
    how many actions of each chunk are executed before the policy is asked again (default: the
    config's). A policy type in :data:`SAMPLERS` is made a :class:`LeRobotFlowPolicy`.
    """

    inputs = "torch"
    null_instruction = ""

    def __new__(cls, path: str | os.PathLike | None = None, *args: Any, **kwargs: Any) -> LeRobotPolicy:
        if cls is LeRobotPolicy and path is not None and _config_type(Path(path)) in SAMPLERS:
            cls = LeRobotFlowPolicy
        return super().__new__(cls)

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        device: str | torch.device = "auto",
        keys: Mapping[str, str] | None = None,
        n_action_steps: int | None = None,
    ):
        self.path = Path(path)
        kind = _config_type(self.path)
        if not (self.path / "model.safetensors").is_file():
            raise FileNotFoundError(f"{self.path} is no LeRobot policy folder: it has no model.safetensors")
        lr = self._lr = _lerobot()
        self.device = resolve_device(device) if isinstance(device, str) else torch.device(device)
        config = lr.PreTrainedConfig.from_pretrained(self.path)
        config.device = str(self.device)
        if n_action_steps is not None:
            chunk = getattr(config, "chunk_size", None)
            if not 1 <= n_action_steps <= (chunk or n_action_steps):
                raise ValueError(f"n_action_steps={n_action_steps}; valid: 1 .. {chunk} (the policy's chunk_size)")
            config.n_action_steps = int(n_action_steps)
        if getattr(config, "n_obs_steps", 1) != 1:
            raise ValueError(
                f"{self.path}: n_obs_steps={config.n_obs_steps}; LeRobotPolicy takes policies that see one "
                "observation per call (n_obs_steps=1): a history kept across calls would mix env slots"
            )
        rtc = getattr(config, "rtc_config", None)
        if rtc is not None and getattr(rtc, "enabled", False):
            raise ValueError(
                f"{self.path}: real-time chunking (rtc_config.enabled) needs the previous chunk's leftover; "
                "rss-gym executes each chunk open loop: disable it in config.json"
            )
        try:
            policy_cls = lr.factory.get_policy_class(kind)
        except (ValueError, NotImplementedError, ImportError) as e:
            raise ValueError(f"{self.path}: lerobot cannot make a policy of type {kind!r}: {e}") from e
        self.config, self.type = config, kind
        self.features = self._match_features(keys)  # before the weights load: a refusal costs nothing
        self.obs_keys = tuple(self.features)
        #: the (H, W) the env renders for it: its first camera feature's, as the config declares it
        self.image_size = next(
            (tuple(f.shape[1:]) for f in config.input_features.values() if str(f.type).endswith("VISUAL")), None
        )
        action = config.output_features.get("action")
        if action is None:
            raise ValueError(f"{self.path}: the config declares no 'action' output feature")
        self.action_dim = int(action.shape[0])
        self.policy = policy_cls.from_pretrained(self.path, config=config)
        self.policy.to(self.device).eval()
        self.preprocessor, self.postprocessor = self._processors()
        self.n_action_steps = int(self.config.n_action_steps)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, type={self.type!r}, device={str(self.device)!r})"

    # ---- loading ----------------------------------------------------------------------------

    def _processors(self) -> tuple[Any, Any]:
        """The folder's pre/post processor pipelines (the preprocessor's device step set to
        :attr:`device`), or fresh ones from the config when the folder has none."""
        lr, folder = self._lr, self.path
        if not (folder / PREPROCESSOR).is_file() or not (folder / POSTPROCESSOR).is_file():
            log.warning(
                "%s has no saved %s / %s: using fresh pipelines from the config (no normalization statistics)",
                folder,
                PREPROCESSOR,
                POSTPROCESSOR,
            )
            return lr.factory.make_pre_post_processors(self.config)  # on the config's device, set to ours
        saved = json.loads((folder / PREPROCESSOR).read_text())
        names = {s.get("registry_name") for s in saved.get("steps", [])}
        overrides = {"device_processor": {"device": str(self.device)}} if "device_processor" in names else {}
        pre = lr.Pipeline.from_pretrained(
            folder,
            config_filename=PREPROCESSOR,
            overrides=overrides,
            to_transition=lr.batch_converters[0],
            to_output=lr.batch_converters[1],
        )
        post = lr.Pipeline.from_pretrained(
            folder,
            config_filename=POSTPROCESSOR,
            to_transition=lr.action_converters[0],
            to_output=lr.action_converters[1],
        )
        return pre, post

    def _match_features(self, keys: Mapping[str, str] | None) -> dict[str, str]:
        """rss-gym observation key -> the LeRobot input feature it feeds, for every camera and
        state feature the config declares (LeRobot's own empty cameras aside)."""
        feature_type = self._lr.FeatureType
        empty = {f"observation.images.empty_camera_{i}" for i in range(getattr(self.config, "empty_cameras", 0))}
        declared = {
            name: ft
            for name, ft in self.config.input_features.items()
            if ft.type in (feature_type.VISUAL, feature_type.STATE, feature_type.ENV) and name not in empty
        }
        if keys is not None:
            unknown = {k: f for k, f in keys.items() if f not in declared}
            if unknown:
                raise ValueError(
                    f"keys maps {unknown}, but the policy {self.path} does not declare those features; "
                    f"it declares {sorted(declared)}"
                )
            matched = dict(keys)
        else:
            matched = {}
            for key, candidates in OBS_FEATURES.items():
                feature = next((f for f in candidates if f in declared), None)
                if feature is not None:
                    matched[key] = feature
        fed = set(matched.values())
        missing = [f for f in declared if f not in fed]
        if missing:
            table = dict(keys) if keys is not None else {k: list(v) for k, v in OBS_FEATURES.items()}
            raise ValueError(
                f"the policy {self.path} declares the input features {missing}, which no rss-gym observation key "
                f"feeds (key table: {table}); pass keys={{rss-gym key: feature}} naming a source for each of "
                f"{sorted(declared)}"
            )
        return matched

    # ---- a call -----------------------------------------------------------------------------

    def reset(self, slot: int) -> None:
        """Env slot ``slot`` starts an episode: the LeRobot policy's ``reset()`` (it clears its queues)."""
        self.policy.reset()

    @torch.no_grad()
    def __call__(self, batch: Mapping[str, Any], **kwargs: Any) -> torch.Tensor:
        """The first ``n_action_steps`` actions of each row's chunk, unnormalized: (N, k, A)."""
        if kwargs:
            raise TypeError(f"{type(self).__name__}({self.type!r}) takes no call options; got {sorted(kwargs)}")
        chunk = self.policy.predict_action_chunk(self.lerobot_batch(batch))
        return self.postprocess(chunk)

    def lerobot_batch(self, batch: Mapping[str, Any]) -> dict[str, Any]:
        """An rss-gym batch as the LeRobot policy takes it: each matched key under its feature
        (images as float (N, 3, H, W) in [0, 1]), the instruction as ``"task"``, through the
        preprocessor (tokens, normalization, device)."""
        if "instruction" not in batch:
            raise ValueError(f"the batch has no 'instruction' (keys: {sorted(batch)})")
        tasks = [str(t) for t in batch["instruction"]]
        out: dict[str, Any] = {"task": tasks}
        for key, feature in self.features.items():
            if key not in batch:
                raise ValueError(
                    f"the policy reads {key!r} (for {feature}), which the batch lacks (it has {sorted(batch)}); "
                    "make the env give it (a Tabletop env: obs_mode='state+pixels', wrist_camera=True for "
                    "'wrist_image') or map another key with keys="
                )
            out[feature] = self._feature(key, feature, batch[key], len(tasks))
        return self.preprocessor(out)

    def _feature(self, key: str, feature: str, value: Any, n: int) -> torch.Tensor:
        x = torch.as_tensor(np.asarray(value) if not isinstance(value, torch.Tensor) else value).to(self.device)
        shape = tuple(self.config.input_features[feature].shape)
        if x.shape[:1] != (n,):
            raise ValueError(f"{key!r} has shape {tuple(x.shape)}; expected a batch of {n} rows")
        if self.config.input_features[feature].type is self._lr.FeatureType.VISUAL:
            if x.dtype != torch.uint8 or x.dim() != 4 or x.shape[-1] != 3:
                raise ValueError(
                    f"{key!r} (for {feature}) is {x.dtype} of shape {tuple(x.shape)}; expected uint8 (N, H, W, 3) images"
                )
            return x.permute(0, 3, 1, 2).to(torch.float32).contiguous() / 255
        if x.dim() != 2 or tuple(x.shape[1:]) != shape:
            raise ValueError(f"{key!r} (for {feature}) has shape {tuple(x.shape)}; the policy declares {shape} per row")
        return x.to(torch.float32)

    def postprocess(self, chunk: torch.Tensor) -> torch.Tensor:
        """A model's (N, chunk, A) normalized actions -> the first ``n_action_steps``, unnormalized
        by the postprocessor (on the CPU)."""
        return self.postprocessor(chunk[:, : self.n_action_steps])


class Prefix(NamedTuple):
    """SmolVLA's prompt prefix for one batch (images, language, state): what every denoising step
    of a call attends to. ``past_key_values`` is the key/value cache of the VLM layers
    (``{layer: {"key_states": (N, L, heads, dim), ...}}``), ``pad_masks`` (N, L) its valid tokens."""

    pad_masks: torch.Tensor
    past_key_values: Any


class LeRobotFlowPolicy(LeRobotPolicy):
    """A LeRobot flow-matching policy (SmolVLA) whose sampler rss-gym steps: a
    :class:`~rss_gym.policies.protocol.SamplerPolicy`, steered at every denoising step.

    :meth:`sample` is LeRobot's ``VLAFlowMatching.sample_actions`` written out (the same noise,
    the same Euler steps ``x += dt * v`` with ``dt = -1 / num_steps``, the same calls): with its
    own velocity it gives LeRobot's chunk bit for bit. Times given to ``velocity_fn`` are
    rss-gym's progress ``t`` = 1 - LeRobot's time (0-dim float64 tensors): see the module docstring.
    """

    @property
    def model(self) -> Any:
        """The LeRobot flow model (``VLAFlowMatching``): ``embed_prefix``, ``denoise_step``."""
        return self.policy.model

    @torch.no_grad()
    def __call__(self, batch: Mapping[str, Any], **kwargs: Any) -> torch.Tensor:
        """:meth:`sample` (``noise=``, ``steps=`` as there)."""
        return self.sample(batch, **kwargs)

    @torch.no_grad()
    def context(self, obs: Mapping[str, Any]) -> Prefix:
        """The prompt prefix of a batch: preprocessed, embedded and run once through the VLM,
        filling the key/value cache that each denoising step reads (and does not change)."""
        policy, model = self.policy, self.model
        batch = policy._prepare_batch(self.lerobot_batch(obs))  # the pi-aloha state decoding, when configured
        images, img_masks = policy.prepare_images(batch)
        state = policy.prepare_state(batch)
        tokens, masks = batch["observation.language.tokens"], batch["observation.language.attention_mask"]
        embs, pad_masks, att_masks = model.embed_prefix(images, img_masks, tokens, masks, state=state)
        att_2d = _att_2d_masks(pad_masks, att_masks)
        position_ids = torch.cumsum(pad_masks, dim=1) - 1
        _, past_key_values = model.vlm_with_expert.forward(
            attention_mask=att_2d,
            position_ids=position_ids,
            past_key_values=None,
            inputs_embeds=[embs, None],
            use_cache=self.config.use_cache,
            fill_kv_cache=True,
        )
        return Prefix(pad_masks, past_key_values)

    @torch.no_grad()
    def velocity(
        self, x_t: torch.Tensor, t: Any, obs: Mapping[str, Any] | None = None, context: Prefix | None = None
    ) -> torch.Tensor:
        """The velocity of x_t (N, chunk, max_action_dim) at progress ``t`` (LeRobot's time 1 - t),
        given the batch's prefix ``context`` (computed from ``obs`` when not given)."""
        if context is None:
            if obs is None:
                raise ValueError("velocity() needs the batch (obs) or its prefix (context)")
            context = self.context(obs)
        n = x_t.shape[0]
        t = torch.as_tensor(t)
        if t.dim() == 0:  # as sample_actions makes it: a float32 tensor of the step's time, over the batch
            time = torch.tensor(1.0 - float(t), dtype=torch.float32, device=x_t.device).expand(n)
        else:
            time = (1.0 - t.to(device=x_t.device, dtype=torch.float64)).to(torch.float32).expand(n)
        return self.model.denoise_step(
            prefix_pad_masks=context.pad_masks, past_key_values=context.past_key_values, x_t=x_t, timestep=time
        )

    @torch.no_grad()
    def sample(
        self,
        obs: Mapping[str, Any],
        velocity_fn: Callable[..., torch.Tensor] | None = None,
        noise: torch.Tensor | None = None,
        steps: int | None = None,
    ) -> torch.Tensor:
        """The batch's chunks (N, n_action_steps, A), unnormalized, from ``steps`` Euler steps
        (default: the config's ``num_steps``) of ``velocity_fn(x_t, t, obs)`` (default: the
        policy's own velocity, its prefix computed once) from ``noise`` (N, chunk_size,
        max_action_dim) (default: drawn as LeRobot draws it)."""
        n = len(obs["instruction"])
        model, config = self.model, self.config
        if noise is None:
            noise = model.sample_noise((n, config.chunk_size, config.max_action_dim), self.device)
        expected = (n, config.chunk_size, config.max_action_dim)
        if tuple(noise.shape) != expected:
            raise ValueError(
                f"noise of shape {tuple(noise.shape)}; expected {expected} (N, chunk_size, max_action_dim)"
            )
        steps = config.num_steps if steps is None else int(steps)
        if steps < 1:
            raise ValueError(f"steps={steps}; valid: a positive number of Euler steps")
        if velocity_fn is None:
            prefix = self.context(obs)

            def velocity_fn(x_t: torch.Tensor, t: torch.Tensor, _obs: Any) -> torch.Tensor:
                return self.velocity(x_t, t, context=prefix)

        dt = -1.0 / steps
        x_t = noise.to(self.device)
        for step in range(steps):
            time = 1.0 + step * dt  # LeRobot's time, as sample_actions computes it
            x_t = x_t + dt * velocity_fn(x_t, torch.tensor(1.0 - time, dtype=torch.float64), obs)
        actions = x_t[:, :, : self.action_dim]
        if config.adapt_to_pi_aloha:
            actions = self.policy._pi_aloha_encode_actions(actions)
        return self.postprocess(actions)


def _att_2d_masks(pad_masks: torch.Tensor, att_masks: torch.Tensor) -> torch.Tensor:
    """SmolVLA's 2-D attention mask (``modeling_smolvla.make_att_2d_masks``)."""
    from lerobot.policies.smolvla.modeling_smolvla import make_att_2d_masks

    return make_att_2d_masks(pad_masks, att_masks)
