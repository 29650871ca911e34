#!/bin/busybox sh
# PID 1 of the vcan-run guest (busybox ash). Loads the modules, creates the vcan buses,
# mounts the host root read-only over 9p, chroots into it and runs the caller's command
# with its stdio relayed over virtio-serial ports (out, err, in, ctl) to tools/vcan-run.
# Its own messages go to the serial console (a log file on the host), never to stdout.
/bin/busybox --install -s /bin
export PATH=/bin
P9="trans=virtio,version=9p2000.L,msize=512000"
ctl_up=0

fail() {
	echo "vcan-init: $*"
	[ "$ctl_up" = 1 ] && echo "$*" >/ctl/error
	reboot -f
}

mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
while read -r m; do
	insmod "/lib/modules/$m.ko" || fail "insmod $m failed"
done </lib/modules/order

mount -t 9p -o "$P9" vcanctl /ctl || fail "cannot mount the run directory"
ctl_up=1
. /ctl/guest.conf || fail "cannot read guest.conf"
[ -n "$GUEST_HOSTNAME" ] && hostname "$GUEST_HOSTNAME"

ip link set lo up
for b in $BUSES; do
	ip link add dev "$b" type vcan || fail "ip link add dev $b type vcan failed"
	echo "$TXQUEUELEN" >"/sys/class/net/$b/tx_queue_len" || fail "txqueuelen $b"
	ip link set "$b" up || fail "ip link set $b up failed"
done

mount -t 9p -o "$P9,ro,$ROOT_CACHE" hostroot /root || fail "cannot mount the host root"
mount -t proc proc /root/proc && mount -t sysfs sys /root/sys &&
	mount -t devtmpfs dev /root/dev || fail "cannot mount proc/sys/dev in the root"
mkdir -p /root/dev/pts /root/dev/shm
mount -t devpts -o ptmxmode=0666 devpts /root/dev/pts &&
	mount -t tmpfs -o mode=1777 shm /root/dev/shm || fail "cannot mount /dev/pts, /dev/shm"
ln -sf /proc/self/fd /root/dev/fd
ln -sf /proc/self/fd/0 /root/dev/stdin
ln -sf /proc/self/fd/1 /root/dev/stdout
ln -sf /proc/self/fd/2 /root/dev/stderr
mount -t tmpfs -o mode=1777 tmp /root/tmp || fail "cannot mount /tmp"
mount -t tmpfs -o mode=755 run /root/run || fail "cannot mount /run"
# --slcan: the first bus also as an SLCAN adapter on ttyS1 (a TCP socket on the host):
# the kernel's slcan line discipline makes it the netdev slcan0, can-gw routes both ways
# (a routed frame is not routed again: can-gw's max_hops is 1).
if [ -n "$SLCAN_TTY" ]; then
	set -- $BUSES
	chroot /root /usr/bin/slcand -o -c -s6 -S 115200 "$SLCAN_TTY" slcan0 || fail "slcand on $SLCAN_TTY failed"
	for _ in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20; do
		[ -e /sys/class/net/slcan0 ] && break
		sleep 0.1
	done
	ip link set slcan0 up || fail "slcan0 did not come up"
	chroot /root /usr/bin/cangw -A -s slcan0 -d "$1" -e && chroot /root /usr/bin/cangw -A -s "$1" -d slcan0 -e ||
		fail "cangw between slcan0 and $1 failed (no can-gw module?)"
fi
# Writable exports, parents first (the host sorts them); mount points under the guest's
# tmpfs (/tmp, /run) do not exist yet.
while read -r tag dir; do
	[ -d "/root$dir" ] || mkdir -p "/root$dir" 2>/dev/null
	mount -t 9p -o "$P9" "$tag" "/root$dir" || fail "cannot mount --rw $dir"
done </ctl/rw.list

for p in /sys/class/virtio-ports/*; do
	read -r name <"$p/name"
	case "$name" in out | err | in | ctl) eval "port_$name=/dev/${p##*/}" ;; esac
done
[ -n "$port_out" ] && [ -n "$port_err" ] && [ -n "$port_ctl" ] || fail "virtio ports missing"

# A virtio port can be opened only once, so the command gets pipes (it may reopen
# /dev/stdout) and cat relays them to the ports.
exec 5>"$port_out" 6>"$port_err" 7<>"$port_ctl"
mkfifo /run/o /run/e /run/i
cat /run/o >&5 6>&- 7>&- &
relay_out=$!
cat /run/e >&6 5>&- 7>&- &
relay_err=$!
stdin=/dev/null
if [ -n "$port_in" ] && [ "$FORWARD_STDIN" = 1 ]; then
	cat <"$port_in" >/run/i 5>&- 6>&- 7>&- &
	stdin=/run/i
fi

echo start >&7
# In a subshell: opening a FIFO blocks until the relay opens its end, and in PID 1 that
# open fails with EINTR when a child (e.g. the stdin relay at EOF) exits meanwhile.
(exec chroot /root /bin/sh /proc/self/fd/3 2>/run/e >/run/o <"$stdin" 3</ctl/cmd.sh 5>&- 6>&- 7>&-)
rc=$?

# What the command left running would hold the pipes open: end it like a shutdown does.
others() {
	read -r self _ </proc/self/stat
	for d in /proc/[0-9]*; do
		p=${d#/proc/}
		case " 1 $self $relay_out $relay_err " in *" $p "*) continue ;; esac
		[ -e "$d/exe" ] && echo "$p" # kernel threads have no exe
	done
}
left=$(others)
if [ -n "$left" ]; then
	kill -TERM $left 2>/dev/null
	for _ in 1 2 3 4 5 6 7 8 9 10; do
		left=$(others)
		[ -z "$left" ] && break
		sleep 0.1
	done
	[ -n "$left" ] && kill -KILL $left 2>/dev/null
fi
# A relay still waiting in open() (the command never opened its FIFO) gets a writer
# that leaves at once, so it sees EOF; O_RDWR opens of a FIFO never block.
: 1<>/run/o 2<>/run/e
wait $relay_out $relay_err

# End markers tell the host it has every byte before the guest goes away.
printf '\000%s' "$NONCE" >&5
printf '\000%s' "$NONCE" >&6
echo "$rc" >/ctl/status
echo "status $rc" >&7
read -r -t 10 ack <&7
reboot -f
