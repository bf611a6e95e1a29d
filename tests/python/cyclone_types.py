"""The ROS 2 messages compliant_pivot talks, as plain Cyclone DDS types (no ROS).

Written by hand from the .msg/.srv/.action sources: msg/compliant_pivot_msgs/
for ContactState and Manipulate, the ROS 2 Kilted interface packages for the
rest (builtin_interfaces, std_msgs, geometry_msgs, unique_identifier_msgs,
action_msgs).  Each struct carries the DDS type name the ROS 2 middlewares
use (`<pkg>::msg::dds_::<Type>_`, actions' parts under `::action::dds_::`,
service parts `<Srv>_Request_` / `<Srv>_Response_`): Cyclone matches a remote
endpoint that sends no XTypes type information (RustDDS sends none) by that
name alone, so it must be exact.  Fields are in the .msg order with the .msg
types (float64 -> float64, uint8 -> uint8, bool, string, float64[N] ->
array[float64, N], T[] -> sequence[T]); on the wire (XCDR1, final, no keys,
as every ROS 2 RMW writes) only order and types count, not field names.
Constants of the .msg files are module constants here.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int8, int32, sequence, uint8, uint32

# --- builtin_interfaces, std_msgs, unique_identifier_msgs ----------------------------------


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class UUID(IdlStruct, typename="unique_identifier_msgs::msg::dds_::UUID_"):
    uuid: array[uint8, 16] = field(default_factory=lambda: [0] * 16)


# --- geometry_msgs -------------------------------------------------------------------------


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


# --- compliant_pivot_msgs/msg/ContactState (msg/compliant_pivot_msgs/msg/ContactState.msg) ---

MODE_IDLE = 0
MODE_APPROACH = 1
MODE_REGULATE = 2
MODE_PIVOT = 3
MODE_HOLD = 4
MODE_FAULT = 5


@dataclass
class ContactState(IdlStruct, typename="compliant_pivot_msgs::msg::dds_::ContactState_"):
    header: Header = field(default_factory=Header)
    mode: uint8 = 0
    # EKF estimates
    x_c: float64 = 0.0
    theta_c: float64 = 0.0
    f_c: float64 = 0.0
    k_s: float64 = 0.0
    covariance: array[float64, 16] = field(default_factory=lambda: [0.0] * 16)
    # Measurements, planar
    x_e: float64 = 0.0
    y_e: float64 = 0.0
    theta_e: float64 = 0.0
    f_e: float64 = 0.0
    tau_e: float64 = 0.0
    innovation: array[float64, 3] = field(default_factory=lambda: [0.0] * 3)
    nis: float64 = 0.0
    # Targets and task error
    x_d: float64 = 0.0
    theta_d: float64 = 0.0
    f_d: float64 = 0.0
    error: array[float64, 3] = field(default_factory=lambda: [0.0] * 3)
    command: array[float64, 3] = field(default_factory=lambda: [0.0] * 3)
    in_contact: bool = False
    saturated: bool = False
    force_guard: bool = False
    adapting: bool = False
    initialised: bool = False
    health: uint8 = 0
    update: str = ""
    fault: str = ""


# --- compliant_pivot_msgs/action/Manipulate (msg/compliant_pivot_msgs/action/Manipulate.action) ---

GOAL_MODE_REGULATE = 0
GOAL_MODE_PIVOT = 1


@dataclass
class ManipulateGoal(IdlStruct, typename="compliant_pivot_msgs::action::dds_::Manipulate_Goal_"):
    mode: uint8 = 0
    approach: bool = False
    x_d: float64 = 0.0
    theta_d: float64 = 0.0
    f_d: float64 = 0.0
    duration: float64 = 0.0


@dataclass
class ManipulateResult(IdlStruct, typename="compliant_pivot_msgs::action::dds_::Manipulate_Result_"):
    success: bool = False
    message: str = ""
    final_state: ContactState = field(default_factory=ContactState)


@dataclass
class ManipulateFeedback(IdlStruct, typename="compliant_pivot_msgs::action::dds_::Manipulate_Feedback_"):
    state: ContactState = field(default_factory=ContactState)


# The action's DDS topics and services (rosidl's action expansion).

@dataclass
class ManipulateFeedbackMessage(IdlStruct,
                                typename="compliant_pivot_msgs::action::dds_::Manipulate_FeedbackMessage_"):
    goal_id: UUID = field(default_factory=UUID)
    feedback: ManipulateFeedback = field(default_factory=ManipulateFeedback)


@dataclass
class ManipulateSendGoalRequest(IdlStruct,
                                typename="compliant_pivot_msgs::action::dds_::Manipulate_SendGoal_Request_"):
    goal_id: UUID = field(default_factory=UUID)
    goal: ManipulateGoal = field(default_factory=ManipulateGoal)


@dataclass
class ManipulateSendGoalResponse(IdlStruct,
                                 typename="compliant_pivot_msgs::action::dds_::Manipulate_SendGoal_Response_"):
    accepted: bool = False
    stamp: Time = field(default_factory=Time)


@dataclass
class ManipulateGetResultRequest(IdlStruct,
                                 typename="compliant_pivot_msgs::action::dds_::Manipulate_GetResult_Request_"):
    goal_id: UUID = field(default_factory=UUID)


@dataclass
class ManipulateGetResultResponse(IdlStruct,
                                  typename="compliant_pivot_msgs::action::dds_::Manipulate_GetResult_Response_"):
    status: int8 = 0
    result: ManipulateResult = field(default_factory=ManipulateResult)


# --- action_msgs ---------------------------------------------------------------------------

STATUS_UNKNOWN = 0
STATUS_ACCEPTED = 1
STATUS_EXECUTING = 2
STATUS_CANCELING = 3
STATUS_SUCCEEDED = 4
STATUS_CANCELED = 5
STATUS_ABORTED = 6


@dataclass
class GoalInfo(IdlStruct, typename="action_msgs::msg::dds_::GoalInfo_"):
    goal_id: UUID = field(default_factory=UUID)
    stamp: Time = field(default_factory=Time)


@dataclass
class GoalStatus(IdlStruct, typename="action_msgs::msg::dds_::GoalStatus_"):
    goal_info: GoalInfo = field(default_factory=GoalInfo)
    status: int8 = 0


@dataclass
class GoalStatusArray(IdlStruct, typename="action_msgs::msg::dds_::GoalStatusArray_"):
    status_list: sequence[GoalStatus] = field(default_factory=list)


@dataclass
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    goal_info: GoalInfo = field(default_factory=GoalInfo)


@dataclass
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    return_code: int8 = 0
    goals_canceling: sequence[GoalInfo] = field(default_factory=list)
