# The zgrasp stack: a Zenoh router and one container per service, all from one image.
# `docker compose up` starts the same processes as `grasp up` (see zgrasp/stack.py).
x-service: &service
  build: .
  image: zgrasp:latest
  environment:
    ZGRASP_ROUTER: tcp/router:7447
  volumes:
    - ./runs:/opt/zgrasp/runs
  depends_on: [router]
  restart: "no"

services:
  router:
    build: .
    image: zgrasp:latest
    command: ["grasp", "serve", "router", "--listen", "tcp/0.0.0.0:7447"]
    # Reachable from this host only (loopback), on ZGRASP_ROUTER_PORT. Other machines: use the
    # mTLS + ACL profile instead of publishing this plain-TCP port (README "Secure multi-host").
    ports: ["127.0.0.1:${ZGRASP_ROUTER_PORT:-7447}:7447"]
  sim:
    <<: *service
    command: ["grasp", "serve", "sim", "--robot", "sim0", "--router", "tcp/router:7447"]
  arm:
    <<: *service
    command: ["grasp", "serve", "arm", "--robot", "sim0", "--router", "tcp/router:7447"]
  gripper:
    <<: *service
    command: ["grasp", "serve", "gripper", "--robot", "sim0", "--router", "tcp/router:7447"]
  camera:
    <<: *service
    command: ["grasp", "serve", "camera", "--robot", "sim0", "--router", "tcp/router:7447"]
  planner:
    <<: *service
    command: ["grasp", "serve", "planner", "--robot", "sim0", "--router", "tcp/router:7447"]
  executive:
    <<: *service
    command: ["grasp", "serve", "executive", "--robot", "sim0", "--router", "tcp/router:7447"]

  # --- real cell (profile "real-cell"): robot id cell0, real backends, no simulator --------------
  # docker compose --profile real-cell up router planner-cell executive-cell camera-cell arm-cell gripper-cell ros-bridge-cell
  # Set ZGRASP_UR_IP (the UR controller, also running the Robotiq URCap) and ZGRASP_CAMERA_SERIAL.
  # The image needs the drivers: the build argument EXTRAS (realsense,orbbec,ur) of the Dockerfile.
  camera-cell:
    <<: *service
    profiles: ["real-cell"]
    build: {context: ., args: {EXTRAS: "realsense,orbbec,ur"}}
    image: zgrasp:real-cell
    devices: ["/dev/bus/usb:/dev/bus/usb"]
    command: ["grasp", "serve", "camera", "--robot", "cell0", "--router", "tcp/router:7447",
              "--set", "backend=realsense", "--set", "backends.realsense.serial=${ZGRASP_CAMERA_SERIAL:-}"]
  arm-cell:
    <<: *service
    profiles: ["real-cell"]
    build: {context: ., args: {EXTRAS: "realsense,orbbec,ur"}}
    image: zgrasp:real-cell
    command: ["grasp", "serve", "arm", "--robot", "cell0", "--router", "tcp/router:7447",
              "--set", "backend=ur_rtde", "--set", "backends.ur_rtde.robot_ip=${ZGRASP_UR_IP:-}"]
  gripper-cell:
    <<: *service
    profiles: ["real-cell"]
    image: zgrasp:real-cell
    command: ["grasp", "serve", "gripper", "--robot", "cell0", "--router", "tcp/router:7447",
              "--set", "backend=robotiq_2f85", "--set", "backends.robotiq_2f85.host=${ZGRASP_UR_IP:-}"]
  planner-cell:
    <<: *service
    profiles: ["real-cell"]
    command: ["grasp", "serve", "planner", "--robot", "cell0", "--router", "tcp/router:7447"]
  executive-cell:
    <<: *service
    profiles: ["real-cell"]
    command: ["grasp", "serve", "executive", "--robot", "cell0", "--router", "tcp/router:7447",
              "--set", 'required_services=["camera","planner","arm","gripper"]']
  ros-bridge-cell:
    <<: *service
    profiles: ["real-cell"]
    command: ["grasp", "serve", "ros_bridge", "--robot", "cell0", "--router", "tcp/router:7447"]
