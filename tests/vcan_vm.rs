//! Real SocketCAN: the recorder on vcan interfaces inside a Debian kernel under qemu,
//! checked frame for frame (timestamps included) against can-utils' candump on the same
//! buses. The host kernel here has no CAN, so the VM is the only place real SocketCAN
//! exists; see tests/vm/run.sh and tests/vm/guest_vcan.sh. Needs scripts/setup.sh
//! (qemu, busybox, the kernel).
//! The same VM run checks the simulator's SocketCAN target against candump.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

use std::process::Command;

#[test]
fn records_vcan_traffic_frame_for_frame_like_candump() {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/vm/run.sh");
    let out = Command::new("bash").arg(script).arg(env!("CARGO_BIN_EXE_bellows")).output().expect("bash runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}");
    assert!(out.status.success(), "VM script failed ({}):\n{stderr}", out.status);
    let pass = stdout
        .lines()
        .find(|l| l.contains("BELLOWS-VM: PASS"))
        .unwrap_or_else(|| panic!("no PASS verdict from the VM:\n{stdout}\n{stderr}"));
    let frames: u64 = pass.rsplit("frames=").next().unwrap().trim().parse().unwrap();
    assert_eq!(frames, 3000 + 1000 + 100 + 2 + 150 + 5, "every frame cangen and cansend sent");
}
