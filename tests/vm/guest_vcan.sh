# Guest script (run by tests/vm/run.sh inside the VM as /guest.sh): real SocketCAN on
# vcan interfaces. Inside, on vcan0 (classic) and vcan1 (CAN FD), cangen sends known
# traffic while both `bellows record` and `candump -L` listen; every frame bellows
# recorded is compared with candump's, timestamps included (both read the same kernel
# receive time). A third bus reads vcan0 through a kernel ID filter and must hold
# exactly its id-123 frames. `bellows sim --to socketcan:vcan0` sends a simulated ride
# that candump must see, and vcan2 goes down and up under a recorder, which must say
# so and record again. The clock is set back under a recorder: a clock_step event. Prints "BELLOWS-VM: PASS ..." on success.
ip link add dev vcan0 type vcan && ip link set up vcan0
ip link add dev vcan1 type vcan && ip link set vcan1 mtu 72 && ip link set up vcan1
# Room for bursts in every socket, ours and candump's. Under TCG on a busy host the one
# emulated CPU stalls for tens of milliseconds (a CI run took this script 80 s instead
# of 19), and the default 208 KiB holds only about 150 FD frames: both candump and the
# recorder then lost frames to the kernel (counted, on our side) and the frame-for-frame
# comparison had nothing to compare. This proves function, not speed; the tiny bus
# below still sets a 1-byte buffer and must overflow.
echo 4194304 > /proc/sys/net/core/rmem_max
echo 4194304 > /proc/sys/net/core/rmem_default
export BELLOWS_LOG=warn
cat > /tmp/rig.toml <<CFG
[output]
dir = "/rec"
prefix = "vm"
flush_interval_ms = 200
[metadata]
rig = "qemu vcan"
[control]
socket = "/tmp/ctl.sock"
[[bus]]
kind = "socketcan"
interface = "vcan0"
[[bus]]
kind = "socketcan"
interface = "vcan1"
# The same interface again through a kernel filter: only id 123 may arrive.
[[bus]]
kind = "socketcan"
interface = "vcan0"
name = "only123"
filters = ["123:7FF"]
# And again with the smallest receive buffer the kernel allows: the burst below must
# overflow it, and every frame is then either recorded or counted by SO_RXQ_OVFL.
[[bus]]
kind = "socketcan"
interface = "vcan0"
name = "tiny"
receive_buffer_bytes = 1
CFG
bellows record --config /tmp/rig.toml --json > /tmp/summary.json 2>/tmp/record.err &
rec=$!
i=0; while [ ! -S /tmp/ctl.sock ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i+1)); done
candump -L vcan0,0:0,#FFFFFFFF vcan1 > /tmp/ref.log &
dump=$!
sleep 0.5
# Known traffic: incrementing payloads on classic CAN; extended FD frames with BRS and
# random lengths; remote requests.
cangen vcan0 -g 0 -I 123 -L 8 -D i -n 3000 -p 10 &
g0=$!
cangen vcan1 -g 0 -e -f -b -n 1000 -p 10 &
g1=$!
cangen vcan0 -g 1 -R -I 7FF -n 100 -p 10
wait $g0 $g1
# Error frames (a controller-problem and a bus-off class), then a slow tail so the
# kernel reports any overflow that happened after the last queued burst frame.
cansend vcan0 20000004#0004000000000000
cansend vcan0 20000040#0000000000000000
# A burst while the recorder is stopped: the default receive buffers hold 150 frames,
# the tiny one cannot, so the kernel drops frames on that socket only.
kill -STOP $rec
cangen vcan0 -g 0 -I 125 -L 8 -n 150
kill -CONT $rec
cangen vcan0 -g 20 -I 124 -L 2 -n 5
# Stop only once the recorder has taken in everything that was sent (3257 frames on
# vcan0, 1000 on vcan1; on the tiny bus, recorded plus kernel-dropped), or after 30 s:
# a fixed sleep is too short when the emulated CPU is slow.
field() { tr -d ' \n' < /tmp/status.json | sed 's/},{/}\n{/g' | grep "\"name\":\"$1\"" | sed "s/.*\"$2\":\([0-9]*\).*/\1/"; }
for i in $(seq 1 120); do
  bellows ctl --socket /tmp/ctl.sock status --json > /tmp/status.json
  t=$(( $(field tiny frames) + $(field tiny lost_upstream) ))
  [ "$(field vcan0 frames)" = 3257 ] && [ "$(field vcan1 frames)" = 1000 ] && [ "$t" = 3257 ] && break
  sleep 0.25
done
sleep 0.5
bellows ctl --socket /tmp/ctl.sock status --json > /tmp/status.json
bellows ctl --socket /tmp/ctl.sock stop
wait $rec; rc=$?
kill $dump
f=$(ls /rec/*.mcap)
ok=1
for b in vcan0 vcan1; do
  bellows dump --bus $b "$f" > /tmp/got.$b
  grep " $b " /tmp/ref.log > /tmp/want.$b
  if ! cmp -s /tmp/got.$b /tmp/want.$b; then ok=0; echo "BELLOWS-VM: MISMATCH on $b"; diff /tmp/want.$b /tmp/got.$b | head -6 | sed "s/^/BELLOWS-VM: /"; fi
  echo "BELLOWS-VM: $b recorded $(wc -l < /tmp/got.$b) candump saw $(wc -l < /tmp/want.$b), kernel lost $(field $b lost_upstream) on our socket"
done
bellows info "$f" | grep -q 'complete:   yes' || { ok=0; echo "BELLOWS-VM: file not complete"; }
# The filtered bus holds exactly candump's id-123 frames of vcan0.
bellows dump --bus only123 "$f" | sed 's/ only123 / vcan0 /' > /tmp/got.only123
# (error frames pass too: the error mask is independent of the id filters)
grep -E ' vcan0 (123|200000[0-9A-F]{2})#' /tmp/ref.log > /tmp/want.only123
cmp -s /tmp/got.only123 /tmp/want.only123 || { ok=0; echo "BELLOWS-VM: filter mismatch"; }
echo "BELLOWS-VM: only123 recorded $(wc -l < /tmp/got.only123) candump saw $(wc -l < /tmp/want.only123) with id 123 or error frames"
grep -q '"dropped": 0' /tmp/status.json || { ok=0; echo "BELLOWS-VM: drops"; cat /tmp/status.json; }
[ "$rc" = 0 ] || { ok=0; echo "BELLOWS-VM: record exit $rc"; cat /tmp/record.err; }
# Kernel drop accounting on the tiny-buffer bus.
sent0=$(wc -l < /tmp/want.vcan0)
tiny=$(bellows dump --bus tiny "$f" | wc -l)
lost=$(tr -d ' \n' < /tmp/status.json | sed 's/},{/}\n{/g' | grep '"name":"tiny"' | sed 's/.*"lost_upstream":\([0-9]*\).*/\1/')
echo "BELLOWS-VM: tiny recorded $tiny, kernel lost $lost, sent $sent0"
[ $((tiny + lost)) = "$sent0" ] && [ "$lost" -gt 0 ] || { ok=0; echo "BELLOWS-VM: overflow accounting mismatch"; }
errs=$(grep -c ' vcan0 200000' /tmp/got.vcan0)
[ "$errs" = 2 ] || { ok=0; echo "BELLOWS-VM: expected 2 error frames, got $errs"; }
# The simulator's SocketCAN target: one second of a ride test sent to vcan0 in real
# time while candump listens; candump must see exactly the frames the same run writes
# as a log (id and payload, in order).
candump -L vcan0 > /tmp/sim.cd &
cd=$!
sleep 0.3
bellows -q sim ride --seconds 1 --seed 4 --to socketcan:vcan0 > /dev/null 2>/tmp/sim.err || { ok=0; echo "BELLOWS-VM: sim failed"; cat /tmp/sim.err; }
bellows -q sim ride --seconds 1 --seed 4 --to /tmp/sim.log > /dev/null
sleep 0.5
kill $cd
cut -d' ' -f3 /tmp/sim.cd > /tmp/sim.got
cut -d' ' -f3 /tmp/sim.log > /tmp/sim.want
cmp -s /tmp/sim.got /tmp/sim.want || { ok=0; echo "BELLOWS-VM: sim mismatch"; diff /tmp/sim.want /tmp/sim.got | head -4 | sed "s/^/BELLOWS-VM: /"; }
echo "BELLOWS-VM: sim sent to vcan0, candump saw $(wc -l < /tmp/sim.got) of $(wc -l < /tmp/sim.want)"
# An interface that goes down and comes back: the recorder says why the bus stopped
# (ctl status and its log), retries, and records again once the interface is up.
# A recorder of one new vcan, NAME on IFACE: its folder /rec-NAME, control socket
# /tmp/NAME.sock, log /tmp/NAME.err; its pid in $rec. Returns once the bus records:
# the control socket opens before the bus's CAN socket is bound, and frames sent
# before it would be lost to the test, not to the recorder.
recorder() {
  ip link add dev "$2" type vcan && ip link set up "$2"
  mkdir -p "/rec-$1"
  printf '[output]\ndir = "/rec-%s"\nflush_interval_ms = 200\n[control]\nsocket = "/tmp/%s.sock"\n[[bus]]\nkind = "socketcan"\ninterface = "%s"\n' "$1" "$1" "$2" > "/tmp/$1.toml"
  BELLOWS_LOG=info bellows record --config "/tmp/$1.toml" --json > "/tmp/$1.json" 2>"/tmp/$1.err" &
  rec=$!
  i=0; while [ ! -S "/tmp/$1.sock" ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i+1)); done
  for i in $(seq 1 80); do
    bellows ctl --socket "/tmp/$1.sock" status --json | tr -d '\n' | grep -q '"state": *"recording"' && break
    sleep 0.25
  done
}
recorder flap vcan2
frec=$rec
status2() { bellows ctl --socket /tmp/flap.sock status --json | tr -d '\n'; }
frames2() { status2 | sed 's/.*"frames": *\([0-9]*\).*/\1/'; }
cangen vcan2 -g 0 -I 200 -L 8 -n 100 -p 10
for i in $(seq 1 80); do [ "$(frames2)" = 100 ] && break; sleep 0.25; done
ip link set vcan2 down
down=""
for i in $(seq 1 80); do status2 > /tmp/flap.status; grep -q 'lost: .*interface is down' /tmp/flap.status && { down=1; break; }; sleep 0.25; done
[ -n "$down" ] || { ok=0; echo "BELLOWS-VM: interface down not reported"; cat /tmp/flap.status; }
ip link set vcan2 up
sleep 3
cangen vcan2 -g 0 -I 201 -L 8 -n 100 -p 10
for i in $(seq 1 80); do [ "$(frames2)" = 200 ] && break; sleep 0.25; done
status2 > /tmp/flap.status
grep -q '"state": *"recording"' /tmp/flap.status || { ok=0; echo "BELLOWS-VM: bus not recording again"; cat /tmp/flap.status; }
bellows ctl --socket /tmp/flap.sock stop
wait $frec
f2=$(ls /rec-flap/*.mcap)
after=$(bellows dump "$f2" | grep -c ' 201#')
before=$(bellows dump "$f2" | grep -c ' 200#')
grep -q 'source_restored' /tmp/flap.err || { ok=0; echo "BELLOWS-VM: no source_restored event"; }
[ "$before" = 100 ] && [ "$after" = 100 ] || { ok=0; echo "BELLOWS-VM: flap recorded $before before and $after after"; }
echo "BELLOWS-VM: interface down and up: $before frames before, $after after, $(grep -c source_lost /tmp/flap.err) source_lost event(s)"
# The machine's clock set back 30 s under a recorder (as a manual `date -s` or an NTP
# step would): a clock_step event, the kernel's stamps going back are a time_backwards
# event on the bus, and every frame is still in a complete file.
recorder step vcan3
srec=$rec
cangen vcan3 -g 10 -I 300 -L 8 -n 100
date -s "@$(( $(date +%s) - 30 ))" > /dev/null
cangen vcan3 -g 10 -I 301 -L 8 -n 100
sleep 1
bellows ctl --socket /tmp/step.sock stop
wait $srec
f3=$(ls /rec-step/*.mcap)
grep -q 'clock_step' /tmp/step.err || { ok=0; echo "BELLOWS-VM: no clock_step event"; tail -5 /tmp/step.err; }
grep -q 'time_backwards' /tmp/step.err || { ok=0; echo "BELLOWS-VM: no time_backwards event"; }
stepped=$(bellows dump "$f3" | grep -c ' vcan3 30[01]#')
bellows info "$f3" | grep -q 'complete:   yes' || { ok=0; echo "BELLOWS-VM: stepped file not complete"; }
[ "$stepped" = 200 ] || { ok=0; echo "BELLOWS-VM: clock step recorded $stepped of 200 frames"; }
echo "BELLOWS-VM: clock set back 30 s: $stepped of 200 frames, $(grep -o 'stepped back by [0-9.]* s' /tmp/step.err | head -1)"
n=$(cat /tmp/got.vcan0 /tmp/got.vcan1 | wc -l)
if [ $ok = 1 ] && [ "$n" -ge 4257 ]; then echo "BELLOWS-VM: PASS frames=$n"; else echo "BELLOWS-VM: FAIL frames=$n"; cat /tmp/record.err; fi
