"""Topic, service, node and frame names. Relative names live under the `clover` namespace.

Every node is created in NAMESPACE and uses relative names, so one remap
(`--ros-args -r __ns:=/other`) moves the whole stack; /diagnostics stays absolute (ROS convention).
"""

NAMESPACE = 'clover'

# nodes
DRIVER_NODE = 'clover_driver'
ANALYSIS_NODE = 'clover_analysis'
SIM_NODE = 'clover_sim'

# frames (REP 103 / REP 145 / REP 105)
IMU_FRAME = 'imu_link'
BASE_FRAME = 'base_link'             # the upper body, the plate that carries the IMU (the paper's m5)
# base_link -> imu_link, as the URDF's fixed imu_joint states it (src/clover_bringup/urdf/clover.urdf;
# src/clover_bringup/test/test_urdf.py holds the two equal): the paper gives no IMU position on the plate
IMU_MOUNT_XYZ = (0.0, 0.0, 0.0)              # m
IMU_MOUNT_QUAT_XYZW = (0.0, 0.0, 0.0, 1.0)   # identity rotation

# topics published by the driver
IMU_DATA_RAW = 'imu/data_raw'        # sensor_msgs/Imu: accel + gyro, orientation_covariance[0] = -1
IMU_DATA = 'imu/data'                # sensor_msgs/Imu: with the fused orientation
IMU_MAG = 'imu/mag'                  # sensor_msgs/MagneticField, tesla
IMU_TEMPERATURE = 'imu/temperature'  # sensor_msgs/Temperature, degC
ROBOT_EVENTS = 'robot/events'        # sensor_msgs/TimeReference: events the MCU reports
DIAGNOSTICS = '/diagnostics'         # diagnostic_msgs/DiagnosticArray
TF_STATIC = '/tf_static'             # tf2_msgs/TFMessage, latched: base_link -> imu_link (absolute, as tf2)

# topics published by the analysis node
JUMP_EVENTS = 'jump/events'          # sensor_msgs/TimeReference: events detected in the IMU stream
JUMP_REPORT = 'jump/report'          # diagnostic_msgs/DiagnosticStatus: one per jump (report.py)
JUMP_EFFICIENCY = 'jump/efficiency'  # std_msgs/Float64: efficiency of each jump, fraction 0..1
JUMP_SESSION = 'jump/session'        # diagnostic_msgs/DiagnosticStatus: statistics over the session

# readiness (contract/readiness.py): every node publishes its own; `clover up` the stack's
READINESS = 'readiness'              # diagnostic_msgs/DiagnosticStatus per node, latched
READY = 'ready'                      # diagnostic_msgs/DiagnosticArray from `clover up`, latched
SRV_READY = 'ready'                  # std_srvs/Trigger from `clover up`: success = the stack is ready

# published by the virtual robot
SIM_TRUTH = 'sim/truth'              # diagnostic_msgs/DiagnosticStatus: true events and energies

# published by `clover replay --clock` (a ROS time source, as ros2 bag play --clock)
CLOCK = '/clock'                     # rosgraph_msgs/Clock

# driver services (std_srvs/Trigger unless noted)
SRV_PING = 'ping'
SRV_ARM = 'arm'
SRV_DISARM = 'disarm'
SRV_WIND = 'wind'
SRV_STOP = 'stop'
SRV_ESTOP = 'estop'
SRV_STREAM = 'stream'                # std_srvs/SetBool
# signed commands (clover_msgs_py.signing; the driver's auth / auth_keys parameters, docs/two-hosts.md)
SRV_COMMAND = 'command'              # rcl_interfaces/SetParameters: string fields in, results[0] = outcome
AUTH_SESSION = 'auth/session'        # std_msgs/String, latched: the driver run's session nonce
# virtual robot services
SRV_SIM_REDOCK = 'sim/redock'        # std_srvs/Trigger: the manual re-dock of the real robot

# what each node publishes from its start (the recorder of `clover up` waits to match all of them)
DRIVER_TOPICS = (IMU_DATA_RAW, IMU_DATA, IMU_MAG, IMU_TEMPERATURE, ROBOT_EVENTS, DIAGNOSTICS)
ANALYSIS_TOPICS = (JUMP_EVENTS, JUMP_REPORT, JUMP_EFFICIENCY, JUMP_SESSION)
SIM_TOPICS = (SIM_TRUTH,)


def event_source(kind_name: str) -> str:
    """TimeReference.source for an event kind: its name in lower case ('latch_release', ...)."""
    return kind_name.lower()


def status_name(role: str, namespace: str = NAMESPACE) -> str:
    """The DiagnosticStatus name a node publishes on the absolute /diagnostics ('clover/driver'):
    its namespace and role, so the stacks of two namespaces in one domain stay apart."""
    return '/'.join(part for part in (namespace.strip('/'), role) if part)


def task_name(node: str, task: str, namespace: str = NAMESPACE) -> str:
    """The name of one diagnostics task, diagnostic_updater's `<node>: <task>` with the node's
    namespace in front ('clover/clover_driver: imu'), so two stacks in one domain stay apart."""
    return '/'.join(part for part in (namespace.strip('/'), node) if part) + f': {task}'


def newest_status(arrays, name: str):
    """The newest DiagnosticStatus called `name` in DiagnosticArrays oldest first, or None."""
    for arr in reversed(arrays):
        for st in arr.status:
            if st.name == name:
                return st
    return None


def qualified(name: str, namespace: str = NAMESPACE) -> str:
    """The absolute name of a relative topic/service name in `namespace`."""
    if name.startswith('/'):
        return name
    return '/' + '/'.join(part for part in (namespace.strip('/'), name) if part)
