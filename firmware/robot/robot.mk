# The robot loop (one tick: node, Kobuki driver, port), linked by every robot target.
FW_ROBOT_SRCS := firmware/robot/tsc_robot.c
