#!/usr/bin/env bash
# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
# Source ROS 2 Kilted and the flexarm workspace, then run the container's command.
set -e
# shellcheck disable=SC1091
source /opt/ros/kilted/setup.bash
# shellcheck disable=SC1091
source /ws/install/setup.bash
exec "$@"
