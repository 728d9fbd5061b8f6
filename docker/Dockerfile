# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
#
# flexarm on the official ROS 2 Kilted image: the four packages built with colcon,
# one image for every node (plant, ukf, smc, recorder; see docker-compose.yml).
# Build from the repository root:  docker build -f docker/Dockerfile -t flexarm:latest .
# (Never built on the development machines: no Docker engine there; linted by hadolint.)
FROM ros:kilted-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# Numerics from Ubuntu: rclpy and the generated message code are built against the
# distribution's numpy, so numpy/scipy/matplotlib must come from apt, not pip.
# Versions follow the base image (ROS apt snapshots roll; the tag fixes the release).
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-numpy \
        python3-scipy \
        python3-matplotlib \
        python3-yaml \
        python3-psutil \
        python3-pip \
    && rm -rf /var/lib/apt/lists/*

# Pure-Python dependencies pinned as in ros2_ws/constraints.txt (numpy/scipy stay apt's).
# Ubuntu marks its Python as externally managed (PEP 668); the image is single-purpose.
RUN pip3 install --no-cache-dir --break-system-packages \
        filterpy==2.0.0 \
        numba==0.68.1 \
        llvmlite==0.50.0 \
        control==0.10.2 \
        quadprog==0.1.14 \
        sympy==1.14.0 \
        mpmath==1.3.0 \
        mcap==1.6.0 \
        mcap-ros2-support==0.6.0 \
        lz4==4.4.5 \
        zstandard==0.26.0 \
        rosbags==0.11.9 \
        ruamel.yaml==0.19.1

WORKDIR /ws
COPY flexarm_msgs src/flexarm_msgs
COPY flexarm_sim src/flexarm_sim
COPY flexarm_estimator src/flexarm_estimator
COPY flexarm_controller src/flexarm_controller
# The recorder, replay and plot tools (python -m flexarm_tools.recorder ...).
COPY ros2_ws/tools /ws/tools

RUN source /opt/ros/kilted/setup.bash \
    && colcon build --event-handlers console_direct- \
        --cmake-args -DBUILD_TESTING=OFF \
    && rm -rf build log

COPY --chmod=0755 docker/entrypoint.sh /entrypoint.sh
# Defaults for a single container; docker-compose.yml sets the graph's domain and range.
ENV PYTHONPATH=/ws/tools \
    PYTHONUNBUFFERED=1 \
    ROS_DOMAIN_ID=42 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "flexarm_sim", "plant"]
