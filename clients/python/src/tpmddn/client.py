"""The Arena client: start an evaluation and play it over the `Play` stream.

    client = tpmddn.ArenaClient("127.0.0.1:50058", token)
    result = client.evaluate(MyAgent(), split="val", episodes=5)
    print(result["sr"], result["isr"], result["ispl"], result["stl"])

Every call carries `authorization: Bearer TOKEN`.
"""

from __future__ import annotations

import copy
import inspect
import queue
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Optional, Sequence, Union

import grpc

from ._progress import Progress
from .observation import (
    LOOK_AROUND,
    Action,
    Begin,
    Observation,
    Sensors,
    decode_observation,
    decode_panorama,
    message_to_dict,
    metrics_to_percentages,
    record_to_dict,
)
from .v1 import arena_pb2, arena_pb2_grpc

#: Messages up to this size are accepted both ways (common.proto: 64 MiB).
MAX_MESSAGE_BYTES = 64 * 1024 * 1024

Episodes = Union[None, int, Sequence[str]]


def episode_ids(split: str, episodes: Episodes) -> list[str]:
    """The episode ids to ask for: a list as given, an int N as the first N episodes of a public
    split (the dataset names them `SPLIT-0000`, `SPLIT-0001`, ...), None as every episode
    (an empty list on the wire)."""
    if episodes is None:
        return []
    if isinstance(episodes, bool):
        raise TypeError("episodes: a list of ids, a count, or None")
    if isinstance(episodes, int):
        if episodes < 1:
            raise ValueError(f"episodes: at least 1, got {episodes}")
        return [f"{split}-{i:04d}" for i in range(episodes)]
    if isinstance(episodes, str):
        return [episodes]
    return [str(e) for e in episodes]


@dataclass
class Evaluation:
    """A started evaluation (`tpmddn.v1.Evaluation`)."""

    evaluation_id: str
    participant: str
    agent_name: str
    phase: str
    split: str
    state: str
    episodes_total: int
    episodes_done: int
    sensors: Sensors
    raw: arena_pb2.Evaluation

    @classmethod
    def from_proto(cls, ev: arena_pb2.Evaluation) -> "Evaluation":
        return cls(
            evaluation_id=ev.evaluation_id,
            participant=ev.participant,
            agent_name=ev.agent_name,
            phase=ev.phase,
            split=ev.split,
            state=arena_pb2.EvaluationState.Name(ev.state).removeprefix("EVALUATION_STATE_").lower(),
            episodes_total=ev.episodes_total,
            episodes_done=ev.episodes_done,
            sensors=Sensors.from_proto(ev.sensors),
            raw=ev,
        )

    def to_dict(self) -> dict[str, Any]:
        return message_to_dict(self.raw)


class ProtocolError(RuntimeError):
    """The server sent something the protocol does not allow here."""


def action_message(episode_id: str, step: int, answer: Any, sensors: Optional[Sensors] = None) -> arena_pb2.AgentMessage:
    """The AgentMessage answering Observation `step` of `episode_id` with an agent's `answer`:
    an Action (or its int value or name), a pair (action, subtask_index), or LOOK_AROUND."""
    if answer is LOOK_AROUND:
        if sensors is not None and sensors.panorama_views == 0:
            raise ValueError("LOOK_AROUND: this evaluation offers no panorama (SensorSpec.panorama_views is 0)")
        return arena_pb2.AgentMessage(look_around=arena_pb2.LookAround(episode_id=episode_id, step=step))
    subtask = None
    if isinstance(answer, tuple):
        if len(answer) != 2:
            raise ValueError(f"an action pair is (action, subtask_index), got {answer!r}")
        answer, subtask = answer
    action = Action.parse(answer)
    msg = arena_pb2.AgentAction(episode_id=episode_id, step=step, action=int(action))
    if subtask is not None:
        if action != Action.DONE:
            raise ValueError(f"a subtask index goes only with DONE, got {action.name}")
        msg.subtask_index = int(subtask)
    return arena_pb2.AgentMessage(action=msg)


class PlayStream:
    """One attached `Play` stream: `send` agent messages, iterate the server's messages.

    The request side is a queue drained by gRPC's thread; `close()` ends it (and cancels the
    call when the server has not closed it yet).
    """

    _END = object()

    def __init__(self, stub: arena_pb2_grpc.ArenaStub, evaluation_id: str, metadata: Sequence[tuple[str, str]]):
        self.evaluation_id = evaluation_id
        self._requests: "queue.Queue[Any]" = queue.Queue()
        self._requests.put(arena_pb2.AgentMessage(attach=arena_pb2.Attach(evaluation_id=evaluation_id)))
        self._call = stub.Play(self._request_iter(), metadata=list(metadata))
        self._closed = False

    def _request_iter(self) -> Iterator[arena_pb2.AgentMessage]:
        while True:
            item = self._requests.get()
            if item is self._END:
                return
            yield item

    def send(self, message: arena_pb2.AgentMessage) -> None:
        if self._closed:
            raise ProtocolError("the stream is closed")
        self._requests.put(message)

    def recv(self) -> Optional[arena_pb2.ArenaMessage]:
        """The next server message; None when the server closed the stream."""
        try:
            return next(self._call)
        except StopIteration:
            return None

    def __iter__(self) -> Iterator[arena_pb2.ArenaMessage]:
        return self._call

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._requests.put(self._END)
        try:
            if self._call.running():
                self._call.cancel()
        except Exception:  # noqa: BLE001 - closing is best effort
            pass


class _AgentSlots:
    """One agent instance per running episode."""

    def __init__(self, agent: Any, agent_factory: Optional[Callable[[], Any]], concurrency: int):
        self.factory = agent_factory
        self.prototype = None
        self.function: Optional[Callable[[Observation], Any]] = None
        if agent_factory is None:
            if inspect.isclass(agent):
                self.factory = agent
            elif hasattr(agent, "act"):
                self.prototype = agent
            elif callable(agent):
                self.function = agent  # a stateless act(obs) function
            else:
                raise TypeError("agent: an object with act(obs), a class, or a function act(obs)")
        self.concurrency = concurrency
        self.running: dict[str, Any] = {}

    def begin(self, begin: Begin) -> None:
        if begin.episode_id in self.running:  # a resumed stream sends EpisodeBegin again
            return
        if self.factory is not None:
            agent = self.factory()
        elif self.prototype is not None:
            # One episode at a time: the agent itself; several: a copy each.
            agent = self.prototype if self.concurrency <= 1 else copy.deepcopy(self.prototype)
        else:
            agent = None
        if agent is not None and hasattr(agent, "reset"):
            agent.reset(begin)
        self.running[begin.episode_id] = agent

    def act(self, obs: Observation) -> Any:
        if self.function is not None:
            return self.function(obs)
        agent = self.running.get(obs.episode_id)
        if agent is None:
            raise ProtocolError(f"an Observation of episode {obs.episode_id!r} before its EpisodeBegin")
        return agent.act(obs)

    def end(self, episode_id: str, record: dict[str, Any]) -> None:
        agent = self.running.pop(episode_id, None)
        hook = getattr(agent, "episode_end", None) if agent is not None else None
        if callable(hook):
            hook(record)


class ArenaClient:
    """A client of `tpmddn.v1.Arena` at `address` (`host:port`, `http://host:port`, or
    `https://host:port` for TLS) for the participant of `token`."""

    def __init__(
        self,
        address: str,
        token: str,
        *,
        timeout: float = 60.0,
        credentials: Optional[grpc.ChannelCredentials] = None,
        options: Sequence[tuple[str, Any]] = (),
    ):
        self.token = token
        self.timeout = timeout
        target, tls = address, False
        if target.startswith("http://"):
            target = target[len("http://"):]
        elif target.startswith("https://"):
            target, tls = target[len("https://"):], True
        target = target.rstrip("/")
        opts = [
            ("grpc.max_receive_message_length", MAX_MESSAGE_BYTES),
            ("grpc.max_send_message_length", MAX_MESSAGE_BYTES),
            *options,
        ]
        if credentials is not None or tls:
            self.channel = grpc.secure_channel(target, credentials or grpc.ssl_channel_credentials(), options=opts)
        else:
            self.channel = grpc.insecure_channel(target, options=opts)
        self.address = target
        self.stub = arena_pb2_grpc.ArenaStub(self.channel)

    # -- plumbing -------------------------------------------------------------------------

    @property
    def metadata(self) -> list[tuple[str, str]]:
        return [("authorization", f"Bearer {self.token}")]

    def close(self) -> None:
        self.channel.close()

    def __enter__(self) -> "ArenaClient":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- unary calls ----------------------------------------------------------------------

    def start(
        self,
        split: str = "val",
        episodes: Episodes = None,
        agent_name: str = "python-agent",
        concurrency: int = 1,
        phase: str = "",
    ) -> Evaluation:
        """Starts an evaluation (StartEvaluation): `episodes` a list of ids, a count N (the first
        N episodes of the public split) or None (all). Returns it RUNNING, before any episode
        began."""
        req = arena_pb2.StartEvaluationRequest(
            phase=phase,
            split="" if phase else split,
            episode_ids=episode_ids(split, episodes),
            agent_name=agent_name,
            concurrency=int(concurrency),
        )
        ev = self.stub.StartEvaluation(req, metadata=self.metadata, timeout=self.timeout)
        return Evaluation.from_proto(ev)

    def get_evaluation(self, evaluation_id: str) -> Evaluation:
        """An evaluation's state and, once DONE, its metrics (GetEvaluation)."""
        ev = self.stub.GetEvaluation(
            arena_pb2.GetEvaluationRequest(evaluation_id=evaluation_id), metadata=self.metadata, timeout=self.timeout
        )
        return Evaluation.from_proto(ev)

    def cancel(self, evaluation_id: str) -> Evaluation:
        """Ends a running evaluation now: the episode being played and those not played yet
        score as failures (timed out), and the evaluation is scored."""
        ev = self.stub.CancelEvaluation(
            arena_pb2.CancelEvaluationRequest(evaluation_id=evaluation_id),
            metadata=self.metadata,
            timeout=self.timeout,
        )
        return Evaluation.from_proto(ev)

    def open_stream(self, evaluation_id: str) -> PlayStream:
        """Opens `Play` and attaches it to `evaluation_id` (the first message)."""
        return PlayStream(self.stub, evaluation_id, self.metadata)

    # -- playing ----------------------------------------------------------------------------

    def evaluate(
        self,
        agent: Any,
        split: str = "val",
        episodes: Episodes = None,
        concurrency: int = 1,
        *,
        agent_name: Optional[str] = None,
        phase: str = "",
        progress: bool = True,
        agent_factory: Optional[Callable[[], Any]] = None,
        resume_attempts: int = 3,
    ) -> dict[str, Any]:
        """Starts an evaluation and plays it with `agent`; returns the result dict
        (`sr`, `isr`, `ispl` percentages, `stl` steps or None, `episodes` records, ...).

        `agent`: an object with `act(obs) -> action` and optionally `reset(begin)` (called when
        each episode begins) and `episode_end(record)`; with `concurrency` > 1 each running
        episode gets its own `copy.deepcopy` of it (or pass a class / `agent_factory`). A plain
        function `act(obs)` works too. `act` returns an Action (int, name), a pair
        (Action.DONE, subtask_index), or LOOK_AROUND to get `obs.panorama` first.
        """
        name = agent_name or getattr(agent, "name", None) or type(agent).__name__
        if not isinstance(name, str) or not name or name in ("function", "type"):
            name = "python-agent"
        ev = self.start(split=split, episodes=episodes, agent_name=name[:64], concurrency=concurrency, phase=phase)
        return self.play(
            ev,
            agent,
            progress=progress,
            agent_factory=agent_factory,
            concurrency=concurrency,
            resume_attempts=resume_attempts,
        )

    def play(
        self,
        evaluation: Union[Evaluation, str],
        agent: Any,
        *,
        progress: bool = True,
        agent_factory: Optional[Callable[[], Any]] = None,
        concurrency: int = 1,
        resume_attempts: int = 3,
    ) -> dict[str, Any]:
        """Plays a started evaluation to its end (see `evaluate`). A stream dropped with
        UNAVAILABLE is resumed up to `resume_attempts` times (the server sends each running
        episode's EpisodeBegin and last Observation again)."""
        if isinstance(evaluation, str):
            evaluation = self.get_evaluation(evaluation)
        sensors = evaluation.sensors
        slots = _AgentSlots(agent, agent_factory, max(concurrency, 1))
        begins: dict[str, Begin] = {}
        answered: dict[str, tuple[int, arena_pb2.AgentMessage]] = {}
        pending: dict[str, Observation] = {}
        records: list[dict[str, Any]] = []
        bar = Progress(evaluation.episodes_total, f"arena {evaluation.split or evaluation.phase}", enabled=progress)
        final: Optional[arena_pb2.Evaluation] = None
        attempts = 0
        try:
            while final is None:
                stream = self.open_stream(evaluation.evaluation_id)
                try:
                    for msg in stream:
                        kind = msg.WhichOneof("message")
                        if kind == "begin":
                            b = msg.begin
                            begin = Begin(b.episode_id, b.index, b.instruction, b.max_steps, sensors)
                            begins[b.episode_id] = begin
                            slots.begin(begin)
                        elif kind == "observation":
                            o = msg.observation
                            begin = begins.get(o.episode_id)
                            if begin is None:
                                raise ProtocolError(f"an Observation of episode {o.episode_id!r} before its EpisodeBegin")
                            prev = answered.get(o.episode_id)
                            if prev is not None and prev[0] == o.step:
                                stream.send(prev[1])  # resumed: the same answer again
                                continue
                            obs = decode_observation(o, begin)
                            self._answer(stream, slots, obs, sensors, pending, answered)
                            bar.step()
                        elif kind == "panorama":
                            p = msg.panorama
                            obs = pending.get(p.episode_id)
                            if obs is None or obs.step != p.step:
                                raise ProtocolError(f"a Panorama of episode {p.episode_id!r} step {p.step} nobody asked for")
                            obs.panorama = decode_panorama(p, sensors)
                            self._answer(stream, slots, obs, sensors, pending, answered)
                        elif kind == "end":
                            rec = record_to_dict(msg.end.record)
                            records.append(rec)
                            begins.pop(msg.end.episode_id, None)
                            answered.pop(msg.end.episode_id, None)
                            pending.pop(msg.end.episode_id, None)
                            slots.end(msg.end.episode_id, rec)
                            bar.episode(bool(rec.get("success")))
                        elif kind == "evaluation_end":
                            final = msg.evaluation_end.evaluation
                            break
                        else:
                            raise ProtocolError(f"an ArenaMessage with nothing set ({kind!r})")
                except grpc.RpcError as e:
                    if e.code() == grpc.StatusCode.UNAVAILABLE and attempts < resume_attempts:
                        attempts += 1
                        time.sleep(min(0.5 * 2**attempts, 5.0))
                        continue
                    raise
                finally:
                    stream.close()
                if final is None:
                    # The server closed the stream without EvaluationEnd: ask for the evaluation.
                    ev = self.get_evaluation(evaluation.evaluation_id)
                    if ev.state == "done":
                        final = ev.raw
                    elif attempts < resume_attempts:
                        attempts += 1
                        continue
                    else:
                        raise ProtocolError(
                            f"the server closed the stream of {evaluation.evaluation_id} before it ended ({ev.state})"
                        )
        finally:
            bar.close()
        return self._result(final, records)

    @staticmethod
    def _answer(
        stream: PlayStream,
        slots: _AgentSlots,
        obs: Observation,
        sensors: Sensors,
        pending: dict[str, Observation],
        answered: dict[str, tuple[int, arena_pb2.AgentMessage]],
    ) -> None:
        answer = slots.act(obs)
        msg = action_message(obs.episode_id, obs.step, answer, sensors)
        if msg.WhichOneof("message") == "look_around":
            pending[obs.episode_id] = obs
        else:
            pending.pop(obs.episode_id, None)
            answered[obs.episode_id] = (obs.step, msg)
        stream.send(msg)

    @staticmethod
    def _result(final: arena_pb2.Evaluation, records: list[dict[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = metrics_to_percentages(final.metrics)
        out.update(
            evaluation_id=final.evaluation_id,
            participant=final.participant,
            agent_name=final.agent_name,
            phase=final.phase,
            split=final.split,
            episodes=records,
        )
        return out


__all__ = [
    "ArenaClient",
    "Evaluation",
    "PlayStream",
    "ProtocolError",
    "action_message",
    "episode_ids",
]
