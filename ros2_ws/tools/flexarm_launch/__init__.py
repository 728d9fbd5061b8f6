# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The ``flexarm`` command: launcher, scenario files, composition (the project's own ``ros2 launch``)."""
