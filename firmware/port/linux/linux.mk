# The Linux edge: SocketCAN, the serial link to a Kobuki (termios raw 115200 8N1, pty pairs)
# and command-line values, shared by the Linux robot and the host programs.
CAN_LINUX_SRCS := firmware/port/linux/tsc_can_linux.c
SERIAL_SRCS := firmware/port/linux/tsc_serial.c
CLI_SRCS := firmware/port/linux/tsc_cli.c
FW_LINUX_SRCS := $(CAN_LINUX_SRCS) $(SERIAL_SRCS) $(CLI_SRCS)

$(eval $(call unit_test,test_serial,tests/unit/test_serial.c $(SERIAL_SRCS) firmware/sil/tsc_plant.c firmware/kobuki/tsc_kobuki.c))
$(eval $(call unit_test,test_cli,tests/unit/test_cli.c $(CLI_SRCS)))
