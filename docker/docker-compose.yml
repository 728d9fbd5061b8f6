# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
#
# The flexarm graph, one container per node, talking DDS over the compose network.
#   docker compose -f docker/docker-compose.yml up --build --abort-on-container-exit --exit-code-from plant
# The plant runs the paper's collision scenario (section 6.2) in lockstep and exits 0
# after `duration`; the recorder writes the bag to docker/out/run (see docker/README.md).
#
# DDS across containers: each container has its own network namespace, so
# discovery must reach the other containers on the compose network: the range is
# SUBNET there (LOCALHOST, which this project uses everywhere else, would keep
# each node alone in its container). The compose network is a private bridge, so
# the multicast stays on it. Shared-memory transport cannot cross containers
# (separate /dev/shm): Fast DDS is limited to UDPv4. Never started on the
# development machines (no Docker engine there).

x-flexarm: &flexarm
  image: flexarm:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    ROS_DOMAIN_ID: "42"
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4
    PYTHONUNBUFFERED: "1"
  networks: [flexarm]
  init: true
  stop_signal: SIGINT

services:
  plant:
    <<: *flexarm
    # Starts when torque_command has a publisher and strain has 2 subscribers (ukf, recorder).
    command:
      - ros2
      - run
      - flexarm_sim
      - plant
      - --ros-args
      - -p
      - autostart:=true
      - -p
      - min_subscribers:=2
      - -p
      - collision_link:=1
      - -p
      - collision_position:=0.15
      - -p
      - collision_time:=1.0
      - -p
      - collision_impulse:=1.0
      - -p
      - command_timeout:=10.0
  ukf:
    <<: *flexarm
    command: [ros2, run, flexarm_estimator, ukf]
  smc:
    <<: *flexarm
    command: [ros2, run, flexarm_controller, smc]
  recorder:
    <<: *flexarm
    command: [python3, -m, flexarm_tools.recorder, --out, /out/run, --namespace, /flexarm]
    volumes:
      - ./out:/out

networks:
  flexarm:
    driver: bridge
