"""LCM channel names (SPEC section 2), plus the channels this stack adds; nodes use these, never literals."""

LIDAR = "LIDAR"
ODOMETRY = "ODOMETRY"
MBOT_ENCODERS = "MBOT_ENCODERS"
MBOT_IMU = "MBOT_IMU"
MBOT_MOTOR_COMMAND = "MBOT_MOTOR_COMMAND"
RESET_ODOMETRY = "RESET_ODOMETRY"
MBOT_TIMESYNC = "MBOT_TIMESYNC"
TRUE_POSE = "TRUE_POSE"
SLAM_POSE = "SLAM_POSE"
SLAM_MAP = "SLAM_MAP"
SLAM_PARTICLES = "SLAM_PARTICLES"
CONTROLLER_PATH = "CONTROLLER_PATH"
MSG_CONFIRM = "MSG_CONFIRM"
EXPLORATION_STATUS = "EXPLORATION_STATUS"

# Added by this stack (not in the original course):
PLANNER_GOAL = "PLANNER_GOAL"  # planner_goal_t: ask the planner for a path to a point (BotGUI click)
