"""Controllers (a trained agent or a rule-based driver) and the batched evaluation episodes
that `dreamer.evaluate` and `dreamer.analyze` share.

One evaluation run plays `episodes` episodes side by side in one `racesim.RaceVectorEnv` (one
env per episode, each seeded from the run's seed): every env plays exactly one episode and is
left alone once it ends. The first env can be traced step by step (poses, observations, the
agent's posterior latent and its decoded reconstructions) for videos and the analysis figures.

An episode ends on a collision, at the time limit, or, with `race_laps` > 0 (head-to-head), when
the ego completes that many laps.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import racesim
from dreamer.config import ENV_DEFAULTS, EVAL_EPISODE_STEPS, Config
from racesim import DRIVER_SENSORS, DRIVERS

__all__ = ["DRIVERS", "DRIVER_SENSORS"]  # re-exported: the rule-based drivers, from racesim
MAX_PARALLEL_ENVS = 32
"""Episodes played side by side in one env batch (more are played in further batches)."""


class DriverController:
    """A rule-based driver steering the ego car through `env.driver_actions`.

    The drivers themselves live in the env: one per environment, each keeping its PID state
    from one decision to the next and clearing it at its environment's episode start.
    """

    def __init__(self, driver: str, action_repeat: int = 4) -> None:
        if driver not in DRIVERS:
            raise ValueError(f"unknown driver {driver!r}; allowed: {', '.join(DRIVERS)}")
        if action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {action_repeat}")
        self.name = driver
        self.sensors: tuple[str, ...] = tuple(DRIVER_SENSORS[driver])
        self.action_repeat = action_repeat
        self.decoded: tuple[str, ...] = ()

    def reset(self, n: int) -> None:
        """Nothing to reset here: the env clears each driver's state at its episode start."""

    def act(self, env, obs: dict[str, np.ndarray], is_first: np.ndarray) -> np.ndarray:
        """(N, 2) actions in the env's box (the env's drivers advance their PID state)."""
        return env.driver_actions(self.name)


class AgentController:
    """A trained Dreamer agent acting deterministically (the actor's mode) from its posterior.

    `drop` blanks sensors (the PoE agents drop their experts, the others zero the embedding).
    With `plan_samples` K > 0 the agent plans instead: from the posterior it imagines K action
    sequences of `horizon` steps sampled from the actor (the first one its mode), scores each by
    the predicted discounted rewards plus the bootstrapped value, and takes the best first action.
    """

    def __init__(
        self,
        agent,
        cfg: Config,
        name: str = "agent",
        drop: tuple[str, ...] = (),
        plan_samples: int = 0,
    ) -> None:
        unknown = [s for s in drop if s not in agent.wm.sensors]
        if unknown:
            raise ValueError(
                f"cannot drop {unknown}: agent {cfg.agent!r} encodes only {agent.wm.sensors}"
            )
        if len(drop) >= len(agent.wm.sensors):
            raise ValueError(f"dropping {drop} leaves agent {cfg.agent!r} without any sensor")
        if plan_samples < 0:
            raise ValueError(f"plan_samples must be >= 0, got {plan_samples}")
        self.agent, self.cfg, self.name = agent, cfg, name
        self.drop = tuple(drop)
        self.plan_samples = plan_samples
        self.sensors: tuple[str, ...] = tuple(agent.wm.sensors)
        self.decoded: tuple[str, ...] = tuple(agent.wm.decoders.keys())
        self.action_repeat = cfg.resolved_action_repeat()
        self.state = None

    def reset(self, n: int) -> None:
        """Forget the latent state (the first call of an episode starts from zero)."""
        self.state = None

    def act(self, env, obs: dict[str, np.ndarray], is_first: np.ndarray) -> np.ndarray:
        """(N, 2) actions in the env's box; updates the posterior state."""
        obs = {k: obs[k] for k in self.sensors}
        if self.drop:  # blank the missing sensor so nothing of it can leak
            obs = {k: (np.zeros_like(v) if k in self.drop else v) for k, v in obs.items()}
        action, self.state = self.agent.policy(
            obs, self.state, is_first, explore=False, drop=self.drop
        )
        if self.plan_samples > 0:
            action = self._plan()
            self.state = (self.state[0], self._tensor(action))
        low, high = env.single_action_space.low, env.single_action_space.high
        return racesim.unit_to_box(action, low, high)  # (N, 2)

    def _tensor(self, x: np.ndarray):
        import torch

        return torch.as_tensor(x, device=self.agent.device)

    def _plan(self) -> np.ndarray:
        """Shooting in imagination from the current posterior: (N, 2) best first actions."""
        import torch

        from dreamer.rssm import RSSM

        wm, behavior, cfg = self.agent.wm, self.agent.behavior, self.cfg
        k = self.plan_samples
        latent = self.state[0]
        with torch.no_grad():
            n = next(iter(latent.values())).shape[0]
            state = {key: v.repeat_interleave(k, 0) for key, v in latent.items()}  # (N K, .)
            feat = RSSM.feat(state)  # (N K, F)
            score = torch.zeros(n * k, device=feat.device)
            weight = torch.ones(n * k, device=feat.device)
            first = None
            for t in range(cfg.horizon):
                action = behavior.actor(feat).sample()  # (N K, 2)
                if t == 0:
                    action.view(n, k, -1)[:, 0] = behavior.actor.mode(feat.view(n, k, -1)[:, 0])
                    first = action
                state = wm.img_step(state, action)
                feat = RSSM.feat(state)
                score = score + weight * wm.reward(feat)
                weight = weight * cfg.gamma * wm.cont(feat)
            score = score + weight * behavior.value(feat)
            best = score.view(n, k).argmax(1)  # (N,)
            chosen = first.view(n, k, -1)[torch.arange(n), best]  # (N, 2)
        return chosen.cpu().numpy()

    def features(self) -> np.ndarray:
        """(N, S + D) model state of the current posterior."""
        from dreamer.rssm import RSSM

        return RSSM.feat(self.state[0]).cpu().numpy()

    def reconstruct(self) -> dict[str, np.ndarray]:
        """Decoded observations of the current posterior, in observation units.

        lidar (N, R) meters in [0, 15]; camera (N, 64, 64, 3) uint8; occupancy (N, 64, 64)
        probability of drivable.
        """
        import torch

        from dreamer.networks import LIDAR_MAX_M
        from dreamer.rssm import RSSM

        out: dict[str, np.ndarray] = {}
        with torch.no_grad():
            feat = RSSM.feat(self.state[0])  # (N, F)
            for name, dec in self.agent.wm.decoders.items():
                pred = dec(feat)
                if name == "lidar":  # (N, R), scaled r / 15 - 0.5
                    pred = ((pred + 0.5) * LIDAR_MAX_M).clamp(0.0, LIDAR_MAX_M)
                elif name == "camera":  # (N, 3, 64, 64) in [-0.5, 0.5]
                    pred = ((pred + 0.5) * 255.0).clamp(0, 255).round().to(torch.uint8)
                    pred = pred.movedim(-3, -1)  # (N, 64, 64, 3)
                else:  # occupancy logits (N, 1, 64, 64)
                    pred = torch.sigmoid(pred.squeeze(-3))
                out[name] = pred.cpu().numpy()
        return out


CONTACTS = ("wall", "car", "obstacle")
"""What a collision can touch: the env's `collision_<contact>` info keys."""


@dataclass
class Episode:
    """Outcome of one evaluation episode (the ego car's)."""

    progress_laps: float
    """Progress at the end, laps (negative when driven backwards)."""
    lap_times_s: list[float]
    """Times of the laps completed, in order, seconds."""
    collided: bool
    """The episode ended on a collision of the ego."""
    reward: float
    """Sum of the rewards."""
    race_result: int | None
    """Head-to-head: 1 won, -1 lost, 0 undecided; None without opponents."""
    physics_steps: int
    """Physics steps played."""
    collided_with: list[str] = field(default_factory=list)
    """What that collision touched, of `CONTACTS` (several when it touched several in one
    agent step; empty without a collision)."""
    start: dict[str, Any] | None = None
    """Head-to-head: how the race started (`start_records`): the ego's lap fraction, each car's
    gap to the car ahead of it in the line, lateral and yaw offsets, each opponent's cruise
    speed and the opponents' decision phase."""
    min_gap_m: float | None = None
    """Head-to-head: the smallest bumper-to-bumper distance along the track between the ego
    and the first opponent, meters (negative: side by side; `duel_stats`)."""
    follow_time_s: float | None = None
    """Head-to-head: time spent within `FOLLOW_GAP_M` behind the first opponent, seconds."""
    passes: int | None = None
    """Head-to-head: how often the ego got ahead of the first opponent."""
    passed: int | None = None
    """Head-to-head: how often the first opponent got back ahead of the ego."""
    solo_lap_time_s: float | None = None
    """Head-to-head: the ego's lap alone from the same start (None: it did not finish one)."""


FOLLOW_GAP_M = 1.0
"""A car within this bumper-to-bumper distance behind another follows it (`duel_stats`)."""
PASS_HYSTERESIS_M = 0.3
"""A pass counts once the rear axles are this far apart the other way round (so side-by-side
jitter is not counted as many passes)."""


def duel_stats(ahead_m: np.ndarray, dt_s: float, car_length_m: float) -> dict[str, float | int]:
    """What a duel did, from the opponent's lead over the ego along the track at every agent
    step (rear axle to rear axle, meters; positive: the opponent ahead): the smallest bumper
    gap (|lead| - car length, negative when side by side), the time the ego spent within
    FOLLOW_GAP_M behind (bumper gap in [0, FOLLOW_GAP_M] with the opponent ahead), and the
    passes: the ego gets ahead (lead below -PASS_HYSTERESIS_M) or the opponent back ahead
    (above +PASS_HYSTERESIS_M), each counted once per change of order."""
    lead = np.asarray(ahead_m, float)
    if lead.size == 0:
        return {"min_gap_m": float("nan"), "follow_time_s": 0.0, "passes": 0, "passed": 0}
    bumper = np.abs(lead) - car_length_m
    following = (lead > 0) & (bumper >= 0) & (bumper <= FOLLOW_GAP_M)
    passes = passed = 0
    order = 1 if lead[0] >= 0 else -1  # +1: the opponent ahead
    for x in lead:
        if order > 0 and x < -PASS_HYSTERESIS_M:
            order, passes = -1, passes + 1
        elif order < 0 and x > PASS_HYSTERESIS_M:
            order, passed = 1, passed + 1
    return {
        "min_gap_m": float(bumper.min()),
        "follow_time_s": float(following.sum() * dt_s),
        "passes": passes,
        "passed": passed,
    }


def start_records(env) -> list[dict[str, Any]]:
    """How each env's episode started (right after a reset): the ego's position as a lap
    fraction, and per car its gap to the car ahead of it in the starting line (meters along
    the centerline, none for the ego), its lateral offset from the centerline (meters, left
    positive) and yaw offset from the centerline's heading (degrees); each opponent's cruise
    speed (m/s) and the opponents' decision phase (physics steps), as the env drew them."""
    track = env.track
    length = track.length_m
    draws = env.race_draws()
    records = []
    for i, cars in enumerate(env.car_states()):  # (num_cars, 5) each
        s = [track.progress(float(c[0]), float(c[1])) * length for c in cars]
        lateral, yaw = [], []
        for c, sk in zip(cars, s, strict=True):
            x0, y0, heading = track.pose_at(sk)
            lateral.append(float(-(c[0] - x0) * np.sin(heading) + (c[1] - y0) * np.cos(heading)))
            yaw.append(float(np.degrees((c[2] - heading + np.pi) % (2 * np.pi) - np.pi)))
        records.append(
            {
                "ego_lap_fraction": s[0] / length,
                "gaps_m": [float((s[k] - s[k - 1]) % length) for k in range(1, len(s))],
                "lateral_m": lateral,
                "yaw_deg": yaw,
                "opponent_speed_mps": [float(v) for v in draws["opponent_speed_mps"][i]],
                "decision_phase_steps": int(draws["decision_phase_steps"][i]),
            }
        )
    return records


@dataclass
class Trace:
    """Step-by-step record of the first env's episode (index t = after agent step t)."""

    poses: list[np.ndarray] = field(default_factory=list)  # (num_cars, 5) x, y, yaw, v, steer
    track_fraction: list[float] = field(default_factory=list)
    progress: list[float] = field(default_factory=list)
    obs: list[dict[str, np.ndarray]] = field(default_factory=list)
    features: list[np.ndarray] = field(default_factory=list)  # (S + D,) posterior (agents)
    recon: list[dict[str, np.ndarray]] = field(default_factory=list)  # decoded (agents)
    frames: list[np.ndarray] = field(default_factory=list)  # top-down RGB (H, W, 3)
    lidar_angles: np.ndarray | None = None  # (R,) ray angles from the heading, radians

    def stacked(self, name: str) -> np.ndarray:
        """One field as an array: poses, track_fraction, progress, features."""
        return np.stack([np.asarray(x) for x in getattr(self, name)])


@dataclass
class EvalSpec:
    """Where and how the episodes are played."""

    track: Any = "training"
    """A shipped track name, a track file, or a racesim.Track."""
    scenario: str = ENV_DEFAULTS["scenario"]
    """single | obstacles | head_to_head (racesim.SCENARIOS)."""
    episodes: int = 30
    max_episode_steps: int = EVAL_EPISODE_STEPS
    """Physics steps per episode (the paper's 40 s)."""
    start: str | None = None
    """grid | random | drawn (None: the scenario's evaluation start, `racesim.EVALUATION_STARTS`:
    grid alone and among obstacles, drawn head-to-head)."""
    race_laps: int = 0
    """End an episode when the ego completes this many laps (0: play to the time limit)."""
    opponent: str | None = None
    """The opponent's driver in head_to_head (None: the scenario's, `racesim.PRESETS`)."""
    opponent_gap_m: float | None = None
    """How far ahead of the ego the opponent starts, along the centerline, meters (a gap of
    the lap length minus d puts it d meters behind; None: the scenario's, 3 m)."""
    opponent_speed_mps: float | None = None
    """Every opponent's cruise speed, m/s (None: its driver's, 3.4 for the waypoint follower)."""
    draws: dict[str, float] | None = None
    """What a drawn start draws (`racesim.DRAW_OPTIONS`; None: the simulator's defaults)."""
    poses: np.ndarray | None = None
    """(episodes, num_cars, 3) start poses (x, y, yaw) in place of the scenario's starts."""
    num_obstacles: int | None = None
    lidar_noise_std_m: float = 0.0
    vehicle_model: str = ENV_DEFAULTS["vehicle_model"]
    """racesim.VEHICLE_MODELS."""
    seed: int = 0


def play(
    controller,
    spec: EvalSpec,
    trace: bool = False,
    frames: bool = False,
    extra_sensors: tuple[str, ...] = (),
) -> tuple[list[Episode], Trace | None]:
    """Play `spec.episodes` episodes with `controller`; optionally trace the first env.

    An agent's random draws (its posterior samples) come from torch's generator seeded with
    `spec.seed` here, so an agent's episodes are the same whichever controllers were played
    before it in the same process."""
    if spec.episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {spec.episodes}")
    if spec.race_laps < 0:
        raise ValueError(f"race_laps must be >= 0, got {spec.race_laps}")
    sensors = tuple(dict.fromkeys((*controller.sensors, *extra_sensors))) or ("state",)
    track = racesim.vector.load_track(spec.track)
    episodes: list[Episode] = []
    record: Trace | None = Trace() if (trace or frames) else None
    lidar = {"noise_std_m": spec.lidar_noise_std_m} if spec.lidar_noise_std_m > 0 else None
    heads = spec.scenario == "head_to_head"
    start = spec.start or racesim.EVALUATION_STARTS[spec.scenario]
    if spec.poses is not None and np.shape(spec.poses)[0] != spec.episodes:
        raise ValueError(
            f"poses give {np.shape(spec.poses)[0]} episodes' starts, spec plays {spec.episodes}"
        )
    if isinstance(controller, AgentController):
        import torch

        torch.manual_seed(spec.seed)
    for chunk_start in range(0, spec.episodes, MAX_PARALLEL_ENVS):
        n = min(MAX_PARALLEL_ENVS, spec.episodes - chunk_start)
        env = racesim.RaceVectorEnv(
            n,
            track=track,
            scenario=spec.scenario,
            sensors=sensors,
            action_repeat=controller.action_repeat,
            max_episode_steps=spec.max_episode_steps,
            seed=spec.seed + chunk_start,
            start=start,
            opponents=[spec.opponent] if heads and spec.opponent is not None else None,
            opponent_gap_m=spec.opponent_gap_m if heads else None,
            opponent_speed_mps=spec.opponent_speed_mps if heads else None,
            draws=spec.draws if heads else None,
            num_obstacles=spec.num_obstacles,
            lidar=lidar,
            vehicle_model=spec.vehicle_model,
            render_mode="rgb_array" if frames else None,
        )
        try:
            seed = spec.seed + chunk_start
            record_here = record if chunk_start == 0 else None
            poses = None if spec.poses is None else spec.poses[chunk_start : chunk_start + n]
            episodes += _play_batch(controller, env, spec, seed, record_here, poses)
        finally:
            env.close()
    return episodes, record


def _play_batch(
    controller, env, spec: EvalSpec, seed: int, record: Trace | None, poses: np.ndarray | None
) -> list[Episode]:
    n = env.num_envs
    controller.reset(n)
    options = None if poses is None else {"poses": np.asarray(poses, np.float64)}
    obs, info = env.reset(seed=seed, options=options)
    live = np.ones(n, bool)
    is_first = np.ones(n, bool)
    reward_sum = np.zeros(n)
    laps_seen = np.zeros(n, np.int64)
    lap_times: list[list[float]] = [[] for _ in range(n)]
    results: list[Episode | None] = [None] * n
    steps = 0
    heads = spec.scenario == "head_to_head"
    if heads:  # the opponent's lead over the ego along the track, rear axle to rear axle
        starts = start_records(env)
        length, dt_s = env.track.length_m, env.action_repeat * racesim.DT_S
        lead0 = np.array([(r["gaps_m"][0] + length / 2) % length - length / 2 for r in starts])
        leads: list[list[float]] = [[] for _ in range(n)]
    tracing = record is not None
    want_frames = tracing and env.render_mode == "rgb_array"
    if tracing and "lidar" in env.sensors:
        record.lidar_angles = np.asarray(env.lidar_angles, np.float64)

    def snapshot() -> None:
        record.poses.append(env.car_states()[0].copy())
        record.track_fraction.append(float(info["track_fraction"][0]))
        record.progress.append(float(info["progress"][0]))
        record.obs.append({k: v[0].copy() for k, v in obs.items()})
        if isinstance(controller, AgentController) and controller.state is not None:
            record.features.append(controller.features()[0])
            record.recon.append({k: v[0] for k, v in controller.reconstruct().items()})
        if want_frames:
            record.frames.append(env.render_env(0))

    while live.any():
        action = controller.act(env, obs, is_first)
        if tracing and live[0]:
            snapshot()  # the observation the action was chosen from, and its posterior
        obs, reward, term, trunc, info = env.step(action)
        is_first = np.zeros(n, bool)
        steps += 1
        reward_sum += np.where(live, reward, 0.0)
        laps = info["laps"]
        for i in np.flatnonzero(live & (laps > laps_seen)):
            lap_times[i].append(float(info["last_lap_time"][i]))
        laps_seen = np.where(live, laps, laps_seen)
        if heads:
            progress = env.car_progress()[:, :2, 0]  # (N, 2) ego's and first opponent's laps
            lead = lead0 + (progress[:, 1] - progress[:, 0]) * length
            for i in np.flatnonzero(live):
                leads[i].append(float(lead[i]))
        finished = np.zeros(n, bool)
        if spec.race_laps > 0:  # a race is over for the ego once it is decided and it is home
            finished = live & (laps >= spec.race_laps)
            if heads:
                finished &= info["race_result"] != 0
        done = live & (term | trunc | finished)
        for i in np.flatnonzero(done):
            results[i] = Episode(
                progress_laps=float(info["progress"][i]),
                lap_times_s=lap_times[i],
                collided=bool(term[i] or info["collision"][i]),
                collided_with=[c for c in CONTACTS if info[f"collision_{c}"][i]],
                reward=float(reward_sum[i]),
                race_result=int(info["race_result"][i]) if heads else None,
                physics_steps=int(round(float(info["time"][i]) / racesim.DT_S)),
            )
            if heads:
                duel = duel_stats(np.array(leads[i]), dt_s, env.vehicle["length_m"])
                results[i] = dataclasses.replace(results[i], start=starts[i], **duel)
        if tracing and done[0]:
            tracing = False
        live &= ~done
    return [r for r in results if r is not None]
