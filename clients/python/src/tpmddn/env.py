"""`ArenaEnv`: the Arena as a `gymnasium.Env`, one episode at a time.

    env = tpmddn.ArenaEnv("127.0.0.1:50058", token, split="val", episodes=5)
    obs, info = env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            print(info["record"]["isr"]); break

Each `reset()` starts a fresh one-episode evaluation of the next episode in the list (wrapping
round at its end), so an episode's clock starts only when you reset, and a seeded reset replays
the sequence from its first episode: the simulator is deterministic, so the same seed and
actions give the same frames. Actions are `Discrete(6)`: 0 MoveAhead, 1 RotateLeft,
2 RotateRight, 3 LookUp, 4 LookDown, 5 Done (every open subtask checked).

The reward is 0 during an episode and the record's ISR (a fraction) at its end; `terminated`
when the episode ended (every subtask found, the agent's own end, a timeout), `truncated` when
the step budget ran out; `info["record"]` is the scored record at the end.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, SupportsFloat, Union

import grpc
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .client import ArenaClient, Evaluation, PlayStream, ProtocolError, action_message, episode_ids
from .observation import Action, Begin, Observation, Sensors, decode_observation, record_to_dict

#: The action of each index of the action space.
ACTIONS: tuple[Action, ...] = (
    Action.MOVE_AHEAD,
    Action.ROTATE_LEFT,
    Action.ROTATE_RIGHT,
    Action.LOOK_UP,
    Action.LOOK_DOWN,
    Action.DONE,
)

#: Longest instruction (episodes.proto: 8 KiB).
MAX_INSTRUCTION_CHARS = 8192


class InstructionText(spaces.Text):
    """A `Text` space holding any string of at most `max_length` characters (instructions are
    free text); samples are drawn from the printable ASCII characters."""

    def __init__(self, max_length: int = MAX_INSTRUCTION_CHARS, **kwargs: Any):
        import string

        charset = "".join(c for c in string.printable if c not in "\x0b\x0c")
        super().__init__(max_length=max_length, min_length=0, charset=charset, **kwargs)

    def contains(self, x: Any) -> bool:
        return isinstance(x, str) and self.min_length <= len(x) <= self.max_length


def observation_space(sensors: Sensors, depth_max_m: float = 100.0) -> spaces.Dict:
    """The observation space of an evaluation with `sensors`."""
    h, w = sensors.height, sensors.width
    parts: dict[str, spaces.Space] = {
        "rgb": spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8),
        "depth": spaces.Box(0.0, depth_max_m, shape=(h, w), dtype=np.float32),
        "instruction": InstructionText(),
        "pose": spaces.Box(
            low=np.array([-1e4, -1e4, 0.0, -90.0]),
            high=np.array([1e4, 1e4, 360.0, 90.0]),
            dtype=np.float64,
        ),
    }
    if sensors.semantic:
        parts["segmentation"] = spaces.Box(0, np.iinfo(np.uint32).max, shape=(h, w), dtype=np.uint32)
    return spaces.Dict(parts)


class ArenaEnv(gym.Env):
    """An Arena evaluation's episodes as a Gymnasium environment (see the module's docs).

    `client`: an ArenaClient, or an address with `token`. `episodes`: a list of ids, a count N
    (the first N of the public split), or None (every episode of the split, in order).
    `shuffle`: a seeded reset draws the order of the episodes from the seed.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        client: Union[ArenaClient, str],
        token: Optional[str] = None,
        *,
        split: str = "val",
        episodes: Union[None, int, Sequence[str]] = None,
        phase: str = "",
        agent_name: str = "gymnasium",
        shuffle: bool = False,
        render_mode: Optional[str] = None,
        depth_max_m: float = 100.0,
    ):
        super().__init__()
        if isinstance(client, str):
            if token is None:
                raise TypeError("ArenaEnv(address, token): the token is missing")
            client = ArenaClient(client, token)
            self._owns_client = True
        else:
            self._owns_client = False
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.client = client
        self.split = split
        self.phase = phase
        self.agent_name = agent_name
        self.shuffle = shuffle
        self.render_mode = render_mode
        self.depth_max_m = float(depth_max_m)
        self._ids: list[str] = episode_ids(split, episodes)
        self._whole_split = episodes is None  # ids made as they are needed; wrap at the first unknown
        self._order: list[int] = list(range(len(self._ids)))
        self._cursor = 0
        self._stream: Optional[PlayStream] = None
        self._begin: Optional[Begin] = None
        self._obs: Optional[Observation] = None
        self._done = True
        # The first evaluation is started now, for the sensors (the spaces), and played by the
        # first reset that asks for its episode.
        self._prepared: Optional[tuple[str, Evaluation]] = None
        first = self._episode_at(0)
        ev = self._start(first)
        self._prepared = (first, ev)
        self.sensors = ev.sensors
        self.observation_space = observation_space(self.sensors, self.depth_max_m)
        self.action_space = spaces.Discrete(len(ACTIONS))

    # -- episodes ---------------------------------------------------------------------------

    def _episode_at(self, position: int) -> str:
        if self._whole_split:
            return f"{self.split}-{position:04d}"
        return self._ids[self._order[position % len(self._ids)]]

    def _start(self, episode_id: str) -> Evaluation:
        return self.client.start(
            split=self.split, episodes=[episode_id], agent_name=self.agent_name, concurrency=1, phase=self.phase
        )

    def _start_next(self) -> Evaluation:
        episode = self._episode_at(self._cursor)
        if self._prepared is not None:
            prepared_episode, ev = self._prepared
            self._prepared = None
            if prepared_episode == episode:
                self._cursor += 1
                return ev
        try:
            ev = self._start(episode)
        except grpc.RpcError as e:
            # Past the last episode of the split: round again from its first.
            if self._whole_split and self._cursor > 0 and e.code() == grpc.StatusCode.INVALID_ARGUMENT:
                self._cursor = 0
                episode = self._episode_at(0)
                ev = self._start(episode)
            else:
                raise
        self._cursor += 1
        if not self._whole_split and self._cursor >= len(self._ids):
            self._cursor = 0
        return ev

    def _close_stream(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._stream = None
            # An episode left unfinished: end its evaluation rather than leave it waiting.
            ev = getattr(self, "_evaluation", None)
            if ev is not None and not self._done:
                try:
                    self.client.cancel(ev.evaluation_id)
                except grpc.RpcError:
                    pass  # it ended on its own meanwhile

    def _recv(self) -> Any:
        assert self._stream is not None
        msg = self._stream.recv()
        if msg is None:
            raise ProtocolError("the server closed the stream in the middle of an episode")
        return msg

    # -- gymnasium --------------------------------------------------------------------------

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None):
        super().reset(seed=seed)
        if seed is not None:
            self._cursor = 0
            if self.shuffle and self._ids:
                self._order = [int(i) for i in self.np_random.permutation(len(self._ids))]
        self._close_stream()
        ev = self._start_next()
        self._stream = self.client.open_stream(ev.evaluation_id)
        self._begin = None
        while True:
            msg = self._recv()
            kind = msg.WhichOneof("message")
            if kind == "begin":
                b = msg.begin
                self._begin = Begin(b.episode_id, b.index, b.instruction, b.max_steps, ev.sensors)
            elif kind == "observation":
                if self._begin is None:
                    raise ProtocolError("an Observation before EpisodeBegin")
                self._obs = decode_observation(msg.observation, self._begin)
                break
            else:
                raise ProtocolError(f"expected EpisodeBegin and an Observation, got {kind}")
        self._done = False
        self._evaluation = ev
        return self._observation(self._obs), self._info(self._obs)

    def step(self, action: Any) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._done or self._stream is None or self._obs is None:
            raise RuntimeError("the episode has ended: call reset()")
        if isinstance(action, (Action, str)):
            chosen = Action.parse(action)
        else:
            index = int(action)
            if not 0 <= index < len(ACTIONS):
                raise ValueError(f"action: an index 0 to {len(ACTIONS) - 1}, got {action!r}")
            chosen = ACTIONS[index]
        obs = self._obs
        self._stream.send(action_message(obs.episode_id, obs.step, chosen))
        while True:
            msg = self._recv()
            kind = msg.WhichOneof("message")
            if kind == "observation" and msg.observation.episode_id == obs.episode_id:
                assert self._begin is not None
                self._obs = decode_observation(msg.observation, self._begin)
                return self._observation(self._obs), 0.0, False, False, self._info(self._obs)
            if kind == "end":
                record = record_to_dict(msg.end.record)
                self._done = True
                self._close_stream()
                truncated = record.get("stop_reason") == "max_steps"
                info = self._info(obs)
                info["record"] = record
                return (
                    self._observation(obs),
                    float(msg.end.record.isr),
                    not truncated,
                    bool(truncated),
                    info,
                )
            if kind == "evaluation_end":
                raise ProtocolError("EvaluationEnd before the episode's EpisodeEnd")
            raise ProtocolError(f"unexpected {kind} while waiting for the answer to an action")

    def _observation(self, obs: Observation) -> dict[str, Any]:
        out: dict[str, Any] = {
            "rgb": obs.rgb.copy(),
            "depth": np.minimum(obs.depth, np.float32(self.depth_max_m)),
            "instruction": obs.instruction,
            "pose": obs.pose.as_array(),
        }
        if self.sensors.semantic:
            seg = obs.segmentation
            if seg is None:
                seg = np.zeros((self.sensors.height, self.sensors.width), dtype=np.uint32)
            out["segmentation"] = seg.copy()
        return out

    def _info(self, obs: Observation) -> dict[str, Any]:
        return {
            "episode_id": obs.episode_id,
            "step": obs.step,
            "max_steps": obs.max_steps,
            "last_action": obs.last_action.name if obs.last_action is not None else None,
            "last_feedback": obs.last_feedback.name if obs.last_feedback is not None else None,
            "instance_types": dict(obs.instance_types),
        }

    def render(self) -> Optional[np.ndarray]:
        if self.render_mode == "rgb_array" and self._obs is not None:
            return self._obs.rgb.copy()
        return None

    def close(self) -> None:
        self._close_stream()
        if self._owns_client:
            self.client.close()
            self._owns_client = False
        super().close()

    @property
    def evaluation_id(self) -> Optional[str]:
        """The evaluation of the current episode."""
        ev = getattr(self, "_evaluation", None)
        return ev.evaluation_id if ev is not None else None

    def __deepcopy__(self, memo: Any) -> "ArenaEnv":
        raise TypeError("an ArenaEnv holds a live stream and cannot be copied")

