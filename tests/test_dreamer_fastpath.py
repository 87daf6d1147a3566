"""The learner's fast path computes what the reference path does.

Each rewrite made for speed is checked against the plain formulation it replaces (in float64,
so only the algebra can differ), and one update of every variant on the fast path (bf16
autocast, channels-last) against the reference path (eager fp32, every speed option off).
"""

import contextlib
import copy
import ctypes
import os
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

import dreamer.compute as compute_module
from dreamer.agent import Agent
from dreamer.behavior import Behavior, lambda_returns
from dreamer.compute import on_backward_thread, resolve_precision
from dreamer.config import AGENTS, PRESETS, Config
from dreamer.networks import Actor, ConvDecoder, camera_decoder, half_squared_error
from dreamer.prefetch import prefetched
from dreamer.rssm import RSSM

torch.set_num_threads(1)

REFERENCE = {"precision": "fp32", "channels_last": False, "overlap": False}
"""Every speed option off."""
FAST = {"precision": "bf16", "channels_last": True}
"""The fast path as on a CPU with AVX512-BF16 (what `precision auto` picks there)."""


def _batch(cfg: Config, seed: int = 0) -> dict[str, np.ndarray]:
    """A random replay-shaped batch: every observation key, first steps marking episode starts."""
    rng = np.random.default_rng(seed)
    b, t = cfg.batch_size, cfg.batch_length
    first = np.zeros((b, t), bool)
    first[:, 0] = True
    first[0, t // 2] = True  # one episode boundary inside a sequence
    terminal = np.zeros((b, t), bool)
    terminal[1, -1] = True
    return {
        "lidar": rng.uniform(0.0, 15.0, (b, t, 1080)).astype(np.float32),  # (B, T, 1080)
        "camera": rng.integers(0, 256, (b, t, 64, 64, 3), dtype=np.uint8),  # (B, T, 64, 64, 3)
        "occupancy": rng.integers(0, 2, (b, t, 64, 64), dtype=np.uint8),  # (B, T, 64, 64)
        "action": rng.uniform(-1.0, 1.0, (b, t, 2)).astype(np.float32),  # (B, T, 2)
        "reward": rng.normal(0.0, 0.1, (b, t)).astype(np.float32),  # (B, T)
        "is_first": first,
        "is_terminal": terminal,
    }


def _cfg(agent: str, **kw) -> Config:
    """The cpu preset's networks on a small batch (the shapes that run, at test speed)."""
    values = {**PRESETS["cpu"], "agent": agent, "preset": "cpu", "batch_size": 3}
    return Config(**{**values, "batch_length": 8, "horizon": 5, **kw})


# -- the exact rewrites against the formulations they replace (float64) --------------------------


def _observe_step_by_step(rssm: RSSM, embed, action, is_first):
    """The filter as T calls of obs_step, resetting the state and action at episode starts."""
    state = rssm.initial(embed.shape[0], embed.device)
    state = {k: v.to(embed.dtype) for k, v in state.items()}
    posts, priors = [], []
    for i in range(embed.shape[1]):
        keep = (1.0 - is_first[:, i].to(embed.dtype)).unsqueeze(-1)  # (B, 1)
        state = {k: v * keep for k, v in state.items()}
        state["std"] = state["std"] + (1.0 - keep)
        post, prior = rssm.obs_step(state, action[:, i] * keep, embed[:, i])
        posts.append(post)
        priors.append(prior)
        state = post
    stack = lambda xs: {k: torch.stack([x[k] for x in xs], 1) for k in xs[0]}  # noqa: E731
    return stack(posts), stack(priors)


def test_observe_equals_obs_step_loop_with_the_same_random_draws():
    torch.manual_seed(0)
    rssm = RSSM(stoch=5, deter=7, hidden=6, act_dim=2, embed=4, act="elu").double()
    embed = torch.randn(3, 9, 4, dtype=torch.float64)
    action = torch.randn(3, 9, 2, dtype=torch.float64)
    is_first = torch.zeros(3, 9, dtype=torch.bool)
    is_first[:, 0] = True
    is_first[1, 4] = True
    torch.manual_seed(1)
    post, prior = rssm.observe(embed, action, is_first)
    torch.manual_seed(1)
    ref_post, ref_prior = _observe_step_by_step(rssm, embed, action, is_first)
    for got, ref in ((post, ref_post), (prior, ref_prior)):
        for key in ("mean", "std", "stoch", "deter"):
            torch.testing.assert_close(got[key], ref[key], rtol=1e-12, atol=1e-12)


def test_decoder_first_layer_as_matmul_equals_the_transposed_conv():
    torch.manual_seed(0)
    for channels_last in (False, True):
        dec = camera_decoder(10, 2, "elu", channels_last=channels_last).double()
        feat = torch.randn(2, 3, 10, dtype=torch.float64)  # (B, T, F)
        x = dec.linear(feat.reshape(-1, 10)).reshape(-1, dec.c0, 1, 1)  # (N, C0, 1, 1)
        ref = dec.net(x).reshape(2, 3, 3, 64, 64)  # the ConvTranspose2d stack as declared
        torch.testing.assert_close(dec(feat), ref, rtol=1e-12, atol=1e-12)
    # the module layout (and so checkpoints) is that of the plain stack
    assert isinstance(dec, ConvDecoder) and isinstance(dec.net[0], nn.ConvTranspose2d)


def test_actor_rsample_is_the_distributions_sample_and_log_prob():
    torch.manual_seed(0)
    actor = Actor(6, 2, 8, 2, "elu", init_std=1.0).double()
    feat = torch.randn(5, 6, dtype=torch.float64)
    torch.manual_seed(3)
    dist = actor(feat)
    expected = dist.rsample()
    expected_logp = dist.log_prob(expected)
    torch.manual_seed(3)
    action, logp = actor.rsample(feat, log_prob=True)
    torch.testing.assert_close(action, expected, rtol=0, atol=0)
    torch.testing.assert_close(logp, expected_logp, rtol=1e-12, atol=1e-12)


def test_half_squared_error_value_and_gradient():
    gen = torch.Generator().manual_seed(0)
    pred = torch.randn(4, 3, 5, 5, dtype=torch.float64, generator=gen).requires_grad_(True)
    target = torch.randn(4, 3, 5, 5, dtype=torch.float64, generator=gen)
    torch.testing.assert_close(half_squared_error(pred, target), 0.5 * ((pred - target) ** 2).sum())
    assert torch.autograd.gradcheck(lambda p: half_squared_error(p, target), (pred,))
    # a bf16 prediction: the error is taken in fp32, the gradient comes back in bf16
    low = pred.detach().to(torch.bfloat16).requires_grad_(True)
    loss = half_squared_error(low, target.float())
    assert loss.dtype == torch.float32
    loss.backward()
    assert low.grad.dtype == torch.bfloat16


@contextlib.contextmanager
def _no_param_grads(*modules: nn.Module):
    """The modules' parameters frozen (requires_grad off) inside the block."""
    params = [p for m in modules for p in m.parameters()]
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, f in zip(params, flags, strict=True):
            p.requires_grad_(f)


def _two_pass_update(beh: Behavior, start, dyn, cfg: Config):
    """The update as first written: actor loss with the value frozen, its backward, then a
    second value forward on detached states for the value loss. Returns the gradients."""
    with _no_param_grads(dyn, beh.value):
        feats, _ = beh.imagine(start, dyn, cfg.horizon)  # (H + 1, N, F)
        reward, discount = dyn.reward(feats), cfg.gamma * dyn.cont(feats)
        value = beh.value(feats)
        returns = lambda_returns(reward, value, discount, cfg.lambda_)  # (H, N)
        ones = torch.ones_like(discount[:1])
        weights = torch.cumprod(torch.cat([ones, discount[1:-1]], 0), 0).detach()
        actor_loss = -(weights * returns).mean()
    actor_grads = torch.autograd.grad(actor_loss, list(beh.actor.parameters()))
    pred = beh.value(feats[:-1].detach())
    value_loss = (weights * 0.5 * (pred - returns.detach()).pow(2)).mean()
    value_grads = torch.autograd.grad(value_loss, list(beh.value.parameters()))
    return actor_loss, value_loss, actor_grads, value_grads


def test_behavior_update_equals_the_two_pass_update():
    torch.manual_seed(0)
    cfg = _cfg("lidar", precision="fp32")
    agent = Agent(cfg).double()
    wm, beh = agent.wm, agent.behavior
    start = wm.rssm.initial(6, "cpu")
    start = {k: torch.randn_like(v.double()) for k, v in start.items()}
    start["std"] = start["std"].abs() + 0.1
    torch.manual_seed(5)
    ref_actor, ref_value, ref_actor_grads, ref_value_grads = _two_pass_update(beh, start, wm, cfg)
    opt = torch.optim.SGD(beh.parameters(), lr=0.0)  # keeps the parameters for the comparison
    torch.manual_seed(5)
    metrics = beh.update(start, wm, opt, opt)
    torch.testing.assert_close(metrics["actor_loss"], ref_actor.detach())
    torch.testing.assert_close(metrics["value_loss"], ref_value.detach())
    for p, g in zip(beh.actor.parameters(), ref_actor_grads, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-10, atol=1e-12)
    for p, g in zip(beh.value.parameters(), ref_value_grads, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-10, atol=1e-12)


# -- the fast path against the reference path, one update of each variant ------------------------

WORLD_MODEL_TERMS = (
    "kl",
    "lidar_loss",
    "camera_loss",
    "occupancy_loss",
    "reward_loss",
    "cont_loss",
    "model_loss",
    "model_grad_norm",
    "actor_grad_norm",
    "value_grad_norm",
)
"""Means over many steps and rays / pixels (and the gradient norms built from them)."""
NEAR_ZERO_TERMS = ("actor_loss", "value_loss", "imag_return", "imag_reward")
"""Means of imagined rewards, values and returns, which nearly cancel in an untrained model."""
BF16_RTOL = 2e-2
"""bf16 keeps 8 significant bits: a rounding errs by at most 2^-9 = 0.2% relative, and a
prediction passes through ~5 of them (each layer's input and activation). Means over many
steps partly cancel those errors: measured over the six variants, the world-model losses and
the gradient norms differ from the reference by <= 0.45% (lidar-map's reward loss, the actor
gradient norm 0.8%). 2% leaves a margin and still fails a changed formula (a factor, a term)."""
BF16_ATOL_SCALE = 0.05
"""The near-zero terms are compared to 5% of their own scale (mean |imagined reward| + mean
|return|), the size of the numbers whose bf16 errors they sum (measured: <= 1.2e-4 absolute,
2.5% of a 0.005 mean reward)."""


def _one_update(agent_name: str, options: dict, threads: int = 1) -> dict[str, float]:
    torch.set_num_threads(threads)
    try:
        cfg = _cfg(agent_name, **options)
        torch.manual_seed(0)
        agent = Agent(cfg)
        return agent.train_step(_batch(cfg))
    finally:
        torch.set_num_threads(1)


@pytest.mark.parametrize("agent_name", AGENTS)
def test_fast_path_update_gives_the_reference_losses(agent_name):
    ref = _one_update(agent_name, REFERENCE)
    fast = _one_update(agent_name, FAST)
    assert set(fast) == set(ref)
    for key in WORLD_MODEL_TERMS:
        if key in ref:
            assert fast[key] == pytest.approx(ref[key], rel=BF16_RTOL), key
    scale = abs(ref["imag_reward"]) + abs(ref["imag_return"])
    for key in NEAR_ZERO_TERMS:
        expected = pytest.approx(ref[key], rel=BF16_RTOL, abs=BF16_ATOL_SCALE * scale)
        assert fast[key] == expected, key


@pytest.mark.parametrize("agent_name", ["multimodal", "multimodal-map"])
def test_channels_last_layout_gives_the_reference_losses_in_fp32(agent_name):
    # A memory layout only: the same sums in another order, so fp32 rounding (1e-5 relative
    # covers the ~1e-7 per-op differences accumulated over one update).
    ref = _one_update(agent_name, REFERENCE)
    layout = _one_update(agent_name, {"precision": "fp32", "channels_last": True})
    for key in ref:
        assert layout[key] == pytest.approx(ref[key], rel=1e-5, abs=1e-7), key


@pytest.mark.determinism
def test_fast_path_is_deterministic_and_thread_count_stays_within_tolerance():
    first = _one_update("multimodal", FAST)
    again = _one_update("multimodal", FAST)
    assert first == again  # same seeds, same threads: bit for bit
    two = _one_update("multimodal", FAST, threads=2)
    for key in WORLD_MODEL_TERMS:
        if key in first:
            assert two[key] == pytest.approx(first[key], rel=BF16_RTOL), key


def _updates(agent_name: str, overlap: bool, n: int = 2, **kw):
    """n updates of a fresh agent on the fast path: their metrics and the final parameters."""
    cfg = _cfg(agent_name, **{**FAST, **kw}, overlap=overlap)
    torch.manual_seed(0)
    agent = Agent(cfg)
    metrics = [agent.train_step(_batch(cfg, seed)) for seed in range(n)]
    return metrics, [p.detach().clone() for p in agent.parameters()]


@pytest.fixture
def fresh_backward_thread(monkeypatch):
    """A new backward thread for the test (the failure of issue 28 showed on a fresh one)."""
    monkeypatch.setattr(compute_module, "_BACKWARD_THREAD", None)
    yield
    if compute_module._BACKWARD_THREAD is not None:
        compute_module._BACKWARD_THREAD.shutdown()


def _thread_counts() -> tuple[int, int]:
    """(OpenMP, MKL) thread counts of the calling thread, read from torch's own libraries
    without running a torch op (an op would apply torch's count to the thread)."""
    lib = ctypes.CDLL(str(Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"))
    try:
        return lib.omp_get_max_threads(), lib.mkl_get_max_threads()
    except AttributeError:
        pytest.skip("this torch build has no OpenMP/MKL symbols to read")


@pytest.mark.determinism
def test_backward_thread_runs_with_the_callers_thread_count(fresh_backward_thread):
    # OpenMP's and MKL's counts are per thread: a fresh worker starts at the hardware default,
    # which on this machine differs from `first` (the cause of issue 28). It must run its job
    # with the caller's count, also after the caller changes it.
    first = 1 if (os.cpu_count() or 1) > 1 else 2
    try:
        for threads in (first, first + 1):
            torch.set_num_threads(threads)
            assert _thread_counts() == (threads, threads)
            assert on_backward_thread(_thread_counts).result() == (threads, threads)
    finally:
        torch.set_num_threads(1)


@pytest.mark.determinism
@pytest.mark.parametrize("precision", ["fp32", "bf16"])
@pytest.mark.parametrize("agent_name", ["lidar", "multimodal"])
def test_overlapped_backward_gives_the_sequential_update_bit_for_bit(
    agent_name, precision, fresh_backward_thread
):
    # The world model's backward on the second thread reads the parameters the actor-critic
    # reads and writes gradients it never touches: no number may change. fp32 runs its
    # matmuls in MKL, bf16 in oneDNN: each on a fresh backward thread.
    metrics, params = _updates(agent_name, overlap=True, precision=precision)
    sequential_metrics, sequential_params = _updates(agent_name, overlap=False, precision=precision)
    assert metrics == sequential_metrics
    for a, b in zip(params, sequential_params, strict=True):
        assert torch.equal(a, b)


@pytest.mark.parametrize(
    "var, value", [("ONEDNN_MAX_CPU_ISA", "AVX2"), ("ONEDNN_MAX_CPU_ISA", "avx512_core"),
                   ("ATEN_CPU_CAPABILITY", "avx2")]
)  # fmt: skip
def test_auto_precision_is_fp32_under_an_isa_cap_without_bf16(monkeypatch, var, value):
    # The portable test pass caps the ISA as a CPU without AVX512-BF16/AMX would have it; the
    # project's own switch must follow, or that pass would still take the bf16 path on an AMX CPU.
    monkeypatch.setenv(var, value)
    assert resolve_precision("auto", torch.device("cpu")) == "fp32"
    assert resolve_precision("bf16", torch.device("cpu")) == "bf16"  # explicit stays explicit


@pytest.mark.determinism
def test_the_actor_imagines_through_the_world_model_before_its_step():
    # Dreamer's order: the three losses from the same parameters, then the three steps. The
    # reference: the actor-critic's loss from a copy of the agent taken before the update, with
    # the same random draws (the world model's filter draws first, then the imagination).
    cfg = _cfg("lidar", **REFERENCE)
    torch.manual_seed(0)
    agent = Agent(cfg)
    before = copy.deepcopy(agent)
    batch = agent.to_tensors(_batch(cfg))
    torch.manual_seed(7)
    metrics = agent.update(batch)
    torch.manual_seed(7)
    _, post, _ = before.world_model_loss(batch)
    start = Behavior.starts(post)
    expected = before.behavior.gradients(start, before.wm)
    assert metrics["actor_loss"] == expected["actor_loss"]
    assert metrics["value_loss"] == expected["value_loss"]
    assert all(p.grad is not None for p in agent.wm.parameters())  # and it learned too


def test_an_error_in_the_actor_critic_waits_for_the_backward_and_changes_nothing(monkeypatch):
    cfg = _cfg("lidar", **FAST, overlap=True)
    torch.manual_seed(0)
    agent = Agent(cfg)
    params = [p.detach().clone() for p in agent.parameters()]

    def broken(*args, **kwargs):
        raise RuntimeError("broken imagination")

    monkeypatch.setattr(agent.behavior, "gradients", broken)
    with pytest.raises(RuntimeError, match="broken imagination"):
        agent.train_step(_batch(cfg))
    # the backward had finished (every world-model gradient is there) and nothing stepped
    assert all(p.grad is not None for p in agent.wm.parameters())
    for p, q in zip(agent.parameters(), params, strict=True):
        assert torch.equal(p.detach(), q)


def test_precision_choice_is_validated():
    with pytest.raises(
        ValueError, match=r"precision .* must be one of \('auto', 'fp32', 'bf16'\), got 'fp16'"
    ):
        Config(precision="fp16").validate()


def test_reference_path_is_plain_fp32():
    agent = Agent(_cfg("multimodal", **REFERENCE))
    assert agent.precision == "fp32" and not agent.wm.amp and not agent.behavior.amp
    conv = agent.wm.encoders["camera"].net[0].weight
    assert conv.is_contiguous()  # not channels-last


# -- the background sampler ----------------------------------------------------------------------


def test_prefetched_draws_the_same_sequence_as_sequential_sampling():
    def draws(enabled: bool) -> list[float]:
        rng = np.random.default_rng(7)
        return [float(x) for x in prefetched(lambda: rng.normal(), 6, enabled)]

    assert draws(True) == draws(False)
    assert len(draws(True)) == 6


def test_prefetched_raises_the_samplers_error_in_order():
    calls = []

    def sample() -> int:
        calls.append(len(calls))
        if len(calls) == 3:
            raise RuntimeError("replay is empty")
        return calls[-1]

    got = []
    with pytest.raises(RuntimeError, match="replay is empty"):
        for item in prefetched(sample, 5):
            got.append(item)
    assert got == [0, 1]  # the items before the failing one, then its error
