# Builds the three packages and runs every test, the rclpy integration tests included, in the
# official ROS 2 Jazzy image (docs/ROS.md, "Tests"). DDS stays on the container's loopback:
# tests/ros/rosutil.py points Cyclone DDS at tests/ros/cyclonedds-loopback.xml.
name: ROS 2 Jazzy

on:
  push:
  pull_request:

jobs:
  colcon:
    runs-on: ubuntu-24.04
    container: ros:jazzy
    env:
      RMW_IMPLEMENTATION: rmw_cyclonedds_cpp
      ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    defaults:
      run:
        shell: bash
    steps:
      - uses: actions/checkout@v4
        with:
          path: src/tbm

      - name: rosdep
        run: |
          apt-get update
          rosdep update --rosdistro jazzy
          rosdep install --from-paths src/tbm/ros2_ws/src --ignore-src -y --rosdistro jazzy
          apt-get install -y python3-pip ros-jazzy-rmw-cyclonedds-cpp

      - name: Python packages without rosdep keys
        # numba comes from apt through rosdep (python3-numba); 'numpy<2' keeps pip from
        # replacing apt's numpy 1, against which the apt message packages are built.
        run: |
          pip install --break-system-packages mcap mcap-ros2-support numba 'numpy<2'

      - name: colcon build
        run: |
          source /opt/ros/jazzy/setup.bash
          colcon build --base-paths src/tbm/ros2_ws/src --event-handlers console_direct+

      - name: colcon test
        run: |
          source /opt/ros/jazzy/setup.bash
          colcon test --base-paths src/tbm/ros2_ws/src --event-handlers console_direct+
          colcon test-result --verbose

      - name: Nodes start with ros2 run
        # each in its own process group: ros2 run leaves Ctrl-C to the group
        run: |
          source install/setup.bash
          for exe in "tbm_thrust_sim plant" "tbm_thrust_sim scenario" \
                     "tbm_thrust_control zone_controller 0" "tbm_thrust_control attitude_controller" \
                     "tbm_thrust_control machine_controllers" "tbm_thrust_sim container plant scenario"; do
            setsid ros2 run $exe > run.log 2>&1 &
            group=$!
            sleep 5
            kill -INT -- -$group
            wait $group || true
            grep -q "\[INFO\]" run.log || { cat run.log; exit 1; }
          done

      - name: Repository tests (rclpy integration included)
        # A venv over the system packages with the two packages installed editable, so that
        # the console script tbm-sim sits next to the interpreter, where the CLI tests look.
        run: |
          apt-get install -y python3-venv
          python3 -m venv --system-site-packages /opt/tbm-venv
          /opt/tbm-venv/bin/pip install --no-deps -e src/tbm/ros2_ws/src/tbm_thrust_control \
            -e src/tbm/ros2_ws/src/tbm_thrust_sim
          source install/setup.bash
          cd src/tbm && /opt/tbm-venv/bin/python -m pytest tests -ra
