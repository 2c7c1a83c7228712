import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from tpmddn.v1 import common_pb2 as _common_pb2
from tpmddn.v1 import episodes_pb2 as _episodes_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class SubmissionState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SUBMISSION_STATE_UNSPECIFIED: _ClassVar[SubmissionState]
    SUBMISSION_STATE_PENDING: _ClassVar[SubmissionState]
    SUBMISSION_STATE_SCORING: _ClassVar[SubmissionState]
    SUBMISSION_STATE_SCORED: _ClassVar[SubmissionState]
    SUBMISSION_STATE_REJECTED: _ClassVar[SubmissionState]

class RankBy(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    RANK_BY_UNSPECIFIED: _ClassVar[RankBy]
    RANK_BY_SR: _ClassVar[RankBy]
    RANK_BY_ISR: _ClassVar[RankBy]
    RANK_BY_ISPL: _ClassVar[RankBy]
SUBMISSION_STATE_UNSPECIFIED: SubmissionState
SUBMISSION_STATE_PENDING: SubmissionState
SUBMISSION_STATE_SCORING: SubmissionState
SUBMISSION_STATE_SCORED: SubmissionState
SUBMISSION_STATE_REJECTED: SubmissionState
RANK_BY_UNSPECIFIED: RankBy
RANK_BY_SR: RankBy
RANK_BY_ISR: RankBy
RANK_BY_ISPL: RankBy

class ReplayStep(_message.Message):
    __slots__ = ("action", "subtask_index")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    SUBTASK_INDEX_FIELD_NUMBER: _ClassVar[int]
    action: _common_pb2.Action
    subtask_index: int
    def __init__(self, action: _Optional[_Union[_common_pb2.Action, str]] = ..., subtask_index: _Optional[int] = ...) -> None: ...

class EpisodeActions(_message.Message):
    __slots__ = ("episode_id", "steps")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    steps: _containers.RepeatedCompositeFieldContainer[ReplayStep]
    def __init__(self, episode_id: _Optional[str] = ..., steps: _Optional[_Iterable[_Union[ReplayStep, _Mapping]]] = ...) -> None: ...

class SubmitRequest(_message.Message):
    __slots__ = ("participant", "method", "description", "split", "episodes", "zero_shot", "large_model_inference", "explicit_history")
    PARTICIPANT_FIELD_NUMBER: _ClassVar[int]
    METHOD_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTION_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    ZERO_SHOT_FIELD_NUMBER: _ClassVar[int]
    LARGE_MODEL_INFERENCE_FIELD_NUMBER: _ClassVar[int]
    EXPLICIT_HISTORY_FIELD_NUMBER: _ClassVar[int]
    participant: str
    method: str
    description: str
    split: str
    episodes: _containers.RepeatedCompositeFieldContainer[EpisodeActions]
    zero_shot: bool
    large_model_inference: bool
    explicit_history: bool
    def __init__(self, participant: _Optional[str] = ..., method: _Optional[str] = ..., description: _Optional[str] = ..., split: _Optional[str] = ..., episodes: _Optional[_Iterable[_Union[EpisodeActions, _Mapping]]] = ..., zero_shot: _Optional[bool] = ..., large_model_inference: _Optional[bool] = ..., explicit_history: _Optional[bool] = ...) -> None: ...

class Submission(_message.Message):
    __slots__ = ("submission_id", "state", "participant", "method", "description", "split", "metrics", "episodes", "submitted_at", "scored_at", "error", "zero_shot", "large_model_inference", "explicit_history")
    SUBMISSION_ID_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    PARTICIPANT_FIELD_NUMBER: _ClassVar[int]
    METHOD_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTION_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    SUBMITTED_AT_FIELD_NUMBER: _ClassVar[int]
    SCORED_AT_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    ZERO_SHOT_FIELD_NUMBER: _ClassVar[int]
    LARGE_MODEL_INFERENCE_FIELD_NUMBER: _ClassVar[int]
    EXPLICIT_HISTORY_FIELD_NUMBER: _ClassVar[int]
    submission_id: str
    state: SubmissionState
    participant: str
    method: str
    description: str
    split: str
    metrics: _episodes_pb2.Metrics
    episodes: _containers.RepeatedCompositeFieldContainer[_episodes_pb2.EpisodeRecord]
    submitted_at: _timestamp_pb2.Timestamp
    scored_at: _timestamp_pb2.Timestamp
    error: _common_pb2.ErrorDetail
    zero_shot: bool
    large_model_inference: bool
    explicit_history: bool
    def __init__(self, submission_id: _Optional[str] = ..., state: _Optional[_Union[SubmissionState, str]] = ..., participant: _Optional[str] = ..., method: _Optional[str] = ..., description: _Optional[str] = ..., split: _Optional[str] = ..., metrics: _Optional[_Union[_episodes_pb2.Metrics, _Mapping]] = ..., episodes: _Optional[_Iterable[_Union[_episodes_pb2.EpisodeRecord, _Mapping]]] = ..., submitted_at: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., scored_at: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., error: _Optional[_Union[_common_pb2.ErrorDetail, _Mapping]] = ..., zero_shot: _Optional[bool] = ..., large_model_inference: _Optional[bool] = ..., explicit_history: _Optional[bool] = ...) -> None: ...

class GetSubmissionRequest(_message.Message):
    __slots__ = ("submission_id", "include_episodes")
    SUBMISSION_ID_FIELD_NUMBER: _ClassVar[int]
    INCLUDE_EPISODES_FIELD_NUMBER: _ClassVar[int]
    submission_id: str
    include_episodes: bool
    def __init__(self, submission_id: _Optional[str] = ..., include_episodes: _Optional[bool] = ...) -> None: ...

class ListEntriesRequest(_message.Message):
    __slots__ = ("split", "rank_by", "page_size", "page_token")
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    RANK_BY_FIELD_NUMBER: _ClassVar[int]
    PAGE_SIZE_FIELD_NUMBER: _ClassVar[int]
    PAGE_TOKEN_FIELD_NUMBER: _ClassVar[int]
    split: str
    rank_by: RankBy
    page_size: int
    page_token: str
    def __init__(self, split: _Optional[str] = ..., rank_by: _Optional[_Union[RankBy, str]] = ..., page_size: _Optional[int] = ..., page_token: _Optional[str] = ...) -> None: ...

class LeaderboardEntry(_message.Message):
    __slots__ = ("rank", "submission")
    RANK_FIELD_NUMBER: _ClassVar[int]
    SUBMISSION_FIELD_NUMBER: _ClassVar[int]
    rank: int
    submission: Submission
    def __init__(self, rank: _Optional[int] = ..., submission: _Optional[_Union[Submission, _Mapping]] = ...) -> None: ...

class ListEntriesResponse(_message.Message):
    __slots__ = ("entries", "next_page_token")
    ENTRIES_FIELD_NUMBER: _ClassVar[int]
    NEXT_PAGE_TOKEN_FIELD_NUMBER: _ClassVar[int]
    entries: _containers.RepeatedCompositeFieldContainer[LeaderboardEntry]
    next_page_token: str
    def __init__(self, entries: _Optional[_Iterable[_Union[LeaderboardEntry, _Mapping]]] = ..., next_page_token: _Optional[str] = ...) -> None: ...
