"""Messages between services: pydantic headers, numpy arrays as raw bytes.

On the wire a message is a Zenoh payload holding the arrays' little-endian bytes back to back,
and an attachment holding the JSON header (schema name, version, fields, array layout).
"""

from zgrasp.common.messages.codec import (
    ArrayRule,
    ErrorReply,
    Message,
    MessageError,
    decode,
    decode_error,
    encode,
    wire_array,
    wire_copy,
)
from zgrasp.common.messages.episode import EpisodeEvent, EpisodeRequest, EpisodeResult
from zgrasp.common.messages.motion import (
    ExecutionResult,
    GripperCommand,
    GripperDrive,
    GripperResult,
    GripperState,
    JointState,
    JointTrajectory,
    MoveRequest,
    MoveResult,
    StateRequest,
)
from zgrasp.common.messages.planning import GraspPlan, NextView, NoGrasp, PlanReply, RankedGrasp, ViewCandidate, plan_reply_types
from zgrasp.common.messages.sensing import DepthFrame, FrameRequest, PointCloud
from zgrasp.common.messages.sim import GroundTruth, GroundTruthRequest, SceneInfo, SceneReset, Verdict, VerdictRequest

__all__ = [
    "ArrayRule", "DepthFrame", "EpisodeEvent", "EpisodeRequest", "EpisodeResult", "ErrorReply",
    "ExecutionResult", "FrameRequest", "GraspPlan", "GripperCommand", "GripperDrive", "GripperResult",
    "GripperState", "GroundTruth", "GroundTruthRequest", "JointState", "JointTrajectory", "Message",
    "MessageError", "MoveRequest", "MoveResult", "NextView", "NoGrasp", "PlanReply", "PointCloud", "RankedGrasp",
    "SceneInfo", "SceneReset", "StateRequest", "Verdict", "VerdictRequest", "ViewCandidate", "decode", "decode_error", "encode",
    "plan_reply_types", "wire_array", "wire_copy",
]
