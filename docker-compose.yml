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
