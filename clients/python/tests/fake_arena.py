"""A small in-process Arena (Python gRPC) for tests that need no `tpmddn` binary: it follows
arena.proto's message order (attach; EpisodeBegin and an Observation per running episode; an
Observation after every action; EpisodeEnd; EvaluationEnd) with tiny synthetic frames."""

from __future__ import annotations

import threading
import uuid
from concurrent import futures

import grpc
import numpy as np

from tpmddn.v1 import arena_pb2, arena_pb2_grpc, common_pb2, episodes_pb2

TOKEN = "tp-good"
WIDTH, HEIGHT = 8, 6
MAX_STEPS = 6
EPISODES = {f"val-{i:04d}": f"find a sofa to sit on ({i})" for i in range(10)}


def _auth(context) -> str:
    md = dict(context.invocation_metadata())
    if md.get("authorization") != f"Bearer {TOKEN}":
        context.abort(grpc.StatusCode.UNAUTHENTICATED, "authorization: unknown token")
    return "tester"


def sensors() -> arena_pb2.SensorSpec:
    return arena_pb2.SensorSpec(
        width=WIDTH,
        height=HEIGHT,
        intrinsics=common_pb2.Intrinsics(fx=4, fy=4, cx=4, cy=3, width=WIDTH, height=HEIGHT),
        camera_height_m=1.5,
        radius_m=0.2,
        move_step_m=0.25,
        rotate_step_deg=30,
        look_step_deg=30,
        min_horizon_deg=-30,
        max_horizon_deg=60,
        panorama_views=4,
        semantic=True,
        step_deadline_ms=10_000,
        resume_grace_ms=300_000,
        success_distance_m=1.5,
        max_message_bytes=1 << 20,
    )


def view(x: float, z: float, yaw: float, horizon: float, seed: int) -> arena_pb2.View:
    h, w = HEIGHT, WIDTH
    rgb = np.zeros((h, w, 3), dtype=np.uint8)
    rgb[..., 0] = np.arange(w, dtype=np.uint8)[None, :] * 10
    rgb[..., 1] = int(yaw) % 256
    rgb[..., 2] = seed % 256
    depth = np.full((h, w), 2.0 - x, dtype="<f4")
    depth[0, 0] = 0.0
    inst = np.ones((h, w), dtype="<u4")
    inst[h // 2:, :] = 2
    return arena_pb2.View(
        rgb=rgb.tobytes(),
        depth_m=depth.tobytes(),
        instance=inst.tobytes(),
        instance_types={1: "Wall", 2: "Sofa"},
        start_from_camera=[1, 0, 0, x, 0, 1, 0, 1.5, 0, 0, 1, z, 0, 0, 0, 1],
        pose=arena_pb2.ArenaPose(x=x, z=z, yaw_deg=yaw, horizon_deg=horizon),
    )


class _Episode:
    def __init__(self, episode_id: str, index: int):
        self.id, self.index = episode_id, index
        self.x = self.z = self.yaw = self.horizon = 0.0
        self.step = 0
        self.found = False
        self.path = 0.0
        self.last_action = 0
        self.last_feedback = 0

    def observation(self) -> arena_pb2.ArenaMessage:
        return arena_pb2.ArenaMessage(
            observation=arena_pb2.Observation(
                episode_id=self.id,
                step=self.step,
                view=view(self.x, self.z, self.yaw, self.horizon, self.index),
                last_action=self.last_action,
                last_feedback=self.last_feedback,
            )
        )

    def act(self, action: int) -> bool:
        """Applies `action`; True when the episode ended."""
        self.step += 1
        self.last_action, self.last_feedback = action, common_pb2.ACTION_FEEDBACK_SUCCESS
        if action == common_pb2.ACTION_MOVE_AHEAD:
            if self.x >= 1.0:
                self.last_feedback = common_pb2.ACTION_FEEDBACK_OBSTRUCTED
            else:
                self.x += 0.25
                self.path += 0.25
        elif action == common_pb2.ACTION_ROTATE_LEFT:
            self.yaw = (self.yaw - 30) % 360
        elif action == common_pb2.ACTION_ROTATE_RIGHT:
            self.yaw = (self.yaw + 30) % 360
        elif action == common_pb2.ACTION_LOOK_UP:
            self.horizon -= 30
        elif action == common_pb2.ACTION_LOOK_DOWN:
            self.horizon += 30
        elif action == common_pb2.ACTION_DONE:
            if self.x >= 0.5:
                self.found = True
                return True
        return self.step >= MAX_STEPS

    def record(self) -> episodes_pb2.EpisodeRecord:
        reason = episodes_pb2.STOP_REASON_ALL_DONE if self.found else episodes_pb2.STOP_REASON_MAX_STEPS
        spl = 0.5 / max(0.5, self.path) if self.found else 0.0
        return episodes_pb2.EpisodeRecord(
            episode_id=self.id,
            house_id="fake-house",
            instruction=EPISODES[self.id],
            stop_reason=reason,
            success=self.found,
            steps=self.step,
            path_length_m=self.path,
            subtasks=[episodes_pb2.SubtaskResult(index=0, text="sit", found=self.found, spl=spl)],
            isr=1.0 if self.found else 0.0,
            ispl=spl,
        )


class FakeArena(arena_pb2_grpc.ArenaServicer):
    def __init__(self):
        self.evaluations: dict[str, arena_pb2.Evaluation] = {}
        self.ids: dict[str, list[str]] = {}
        self.lock = threading.Lock()
        self.seen_metadata: list[dict] = []

    def StartEvaluation(self, request, context):
        participant = _auth(context)
        self.seen_metadata.append(dict(context.invocation_metadata()))
        if (request.phase or request.split) != "val":
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, f"split: unknown split {request.split!r}")
        ids = list(request.episode_ids) or sorted(EPISODES)
        for i, e in enumerate(ids):
            if e not in EPISODES:
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, f"episode_ids[{i}]: unknown episode {e!r}")
        ev = arena_pb2.Evaluation(
            evaluation_id="ev-" + uuid.uuid4().hex,
            participant=participant,
            agent_name=request.agent_name,
            phase="val",
            split="val",
            state=arena_pb2.EVALUATION_STATE_RUNNING,
            episodes_total=len(ids),
            sensors=sensors(),
        )
        ev.sensors.panorama_views = 4
        with self.lock:
            self.evaluations[ev.evaluation_id] = ev
            self.ids[ev.evaluation_id] = ids
        self._concurrency = max(1, request.concurrency)
        ev_copy = arena_pb2.Evaluation()
        ev_copy.CopyFrom(ev)
        ev_copy.ClearField("metrics")
        return ev_copy

    def GetEvaluation(self, request, context):
        _auth(context)
        ev = self.evaluations.get(request.evaluation_id)
        if ev is None:
            context.abort(grpc.StatusCode.NOT_FOUND, "evaluation_id: no such evaluation")
        return ev

    def Play(self, request_iterator, context):
        _auth(context)
        self.seen_metadata.append(dict(context.invocation_metadata()))
        first = next(request_iterator)
        if first.WhichOneof("message") != "attach":
            context.abort(grpc.StatusCode.FAILED_PRECONDITION, "the first message must be attach")
        ev = self.evaluations.get(first.attach.evaluation_id)
        if ev is None:
            context.abort(grpc.StatusCode.NOT_FOUND, "attach.evaluation_id: no such evaluation")
        queue_ids = list(self.ids[ev.evaluation_id])
        running: dict[str, _Episode] = {}
        records = []
        next_index = 0

        def begin_next():
            nonlocal next_index
            e = queue_ids.pop(0)
            ep = _Episode(e, next_index)
            next_index += 1
            running[e] = ep
            yield arena_pb2.ArenaMessage(
                begin=arena_pb2.EpisodeBegin(episode_id=e, index=ep.index, instruction=EPISODES[e], max_steps=MAX_STEPS)
            )
            yield ep.observation()

        for _ in range(min(self._concurrency, len(queue_ids))):
            yield from begin_next()
        for req in request_iterator:
            kind = req.WhichOneof("message")
            if kind == "look_around":
                ep = running.get(req.look_around.episode_id)
                if ep is None or ep.step != req.look_around.step:
                    context.abort(grpc.StatusCode.FAILED_PRECONDITION, "look_around.step: not the current step")
                yield arena_pb2.ArenaMessage(
                    panorama=arena_pb2.Panorama(
                        episode_id=ep.id,
                        step=ep.step,
                        views=[view(ep.x, ep.z, (ep.yaw + 90 * k) % 360, ep.horizon, ep.index) for k in range(4)],
                    )
                )
                continue
            if kind != "action":
                context.abort(grpc.StatusCode.FAILED_PRECONDITION, f"{kind}: only once, first")
            a = req.action
            ep = running.get(a.episode_id)
            if ep is None:
                context.abort(grpc.StatusCode.FAILED_PRECONDITION, f"action.episode_id: {a.episode_id!r} is not running")
            if a.step != ep.step:
                context.abort(grpc.StatusCode.FAILED_PRECONDITION, f"action.step: {a.step}, expected {ep.step}")
            if not 1 <= a.action <= 6:
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, "action.action: out of range")
            if ep.act(a.action):
                del running[ep.id]
                rec = ep.record()
                records.append(rec)
                yield arena_pb2.ArenaMessage(end=arena_pb2.EpisodeEnd(episode_id=ep.id, record=rec))
                if queue_ids:
                    yield from begin_next()
                elif not running:
                    break
            else:
                yield ep.observation()
        n = max(1, len(records))
        successes = [r for r in records if r.success]
        m = episodes_pb2.Metrics(
            episodes=len(records),
            sr=len(successes) / n,
            isr=sum(r.isr for r in records) / n,
            ispl=sum(r.ispl for r in records) / n,
            subtasks=len(records),
            subtasks_found=len(successes),
        )
        if successes:
            m.stl = sum(r.steps for r in successes) / len(successes)
        with self.lock:
            ev.state = arena_pb2.EVALUATION_STATE_DONE
            ev.episodes_done = len(records)
            ev.metrics.CopyFrom(m)
        yield arena_pb2.ArenaMessage(evaluation_end=arena_pb2.EvaluationEnd(evaluation=ev))


def serve() -> tuple[grpc.Server, str, FakeArena]:
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=8))
    servicer = FakeArena()
    arena_pb2_grpc.add_ArenaServicer_to_server(servicer, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    return server, f"127.0.0.1:{port}", servicer
