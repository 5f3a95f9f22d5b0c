//! `rig tour`: the bus contract at work, end to end, in one process.
//!
//! Two parties on an in-process bus play the vehicle and the controller. The vehicle side sends
//! one cycle of every message of the DBC, encoded and E2E-protected; the controller side
//! receives the frames, checks them, decodes them and prints them. Then it injects one frame for
//! each EN 50159 threat and shows how the receiver classifies it.

use std::fmt::Write as _;

use dbc::busload::{Schedule, schedule_load};
use dbc::e2e::{E2eRx, E2eStatus, E2eTx};
use dbc::{
    Bus, CanFrame, ClockMode, ControllerKind, DamperCommand, DamperFeedback, EmulatorState, EmulatorStatus, MemBus,
    MemClock, RigMode, RigStatus, RigTiming, SensorFront, SensorRear, TimedFrame, TypedMessage,
};

/// Runs the tour over a fresh in-process bus and returns what it printed.
pub async fn run() -> anyhow::Result<String> {
    let vehicle = MemBus::new(256, MemClock::Monotonic);
    let rig = vehicle.join();
    run_on(dbc::AnyBus::Mem(vehicle), dbc::AnyBus::Mem(rig)).await
}

/// Runs the tour with the two parties on any bus (for example two sockets on `vcan0`).
pub async fn run_on(mut vehicle: dbc::AnyBus, mut rig: dbc::AnyBus) -> anyhow::Result<String> {
    let mut out = String::new();
    for (schedule, name) in [(Schedule::SemiActive, "semi-active (MR dampers)"), (Schedule::Active, "active actuators")]
    {
        for bitrate in [500_000, 1_000_000] {
            writeln!(out, "{name}: {}\n", schedule_load(dbc::MESSAGES, schedule, bitrate))?;
        }
    }

    writeln!(out, "one cycle of every message, vehicle -> rig over {} (candump -l line, decoded):", rig.spec())?;
    let frames = sample_cycle()?;
    for f in &frames {
        vehicle.send(f).await?;
    }
    for _ in &frames {
        let got = rig.recv().await?;
        let spec = dbc::message_by_id(got.frame.id()).ok_or_else(|| anyhow::anyhow!("unknown frame"))?;
        let mut rx = E2eRx::new(spec, 3_000_000).ok_or_else(|| anyhow::anyhow!("{} unprotected", spec.name))?;
        let status = rx.check(&got);
        let mut line = String::new();
        let iface = rig.spec().split_once(':').map_or("mem", |(_, name)| name);
        dbc::candump::format_line(&mut line, dbc::realtime_ns(), iface, &got.frame)?;
        writeln!(out, "  {line}\n    e2e {status:?}: {}", crate::recording::decode::describe(&got.frame)?)?;
    }

    writeln!(out, "\nEN 50159 threats injected into the SensorFront stream:")?;
    for (threat, frame, expect) in threats()? {
        let mut rx = E2eRx::new(SensorFront::spec(), 3_000_000).ok_or_else(|| anyhow::anyhow!("unprotected"))?;
        let stream = clean_stream(3)?;
        for f in &stream {
            rx.check(f);
        }
        let status = rx.check(&frame);
        let verdict = if status == expect { "detected" } else { "NOT DETECTED" };
        writeln!(out, "  {threat:<13} {:<24} -> {status:?} ({verdict})", frame.frame.to_string())?;
        anyhow::ensure!(status == expect, "{threat} was classified {status:?}");
    }
    Ok(out)
}

fn sample_cycle() -> anyhow::Result<Vec<CanFrame>> {
    fn protect<M: TypedMessage>(m: &M) -> anyhow::Result<CanFrame> {
        let mut tx = E2eTx::for_message::<M>();
        Ok(tx.encode(m)?)
    }
    Ok(vec![
        protect(&SensorFront {
            body_accel_front_mps2: 0.125,
            bogie_accel_front_mps2: -1.204,
            lat_stroke_front_m: 0.00422,
            roll_stroke_front_m: -0.0018,
        })?,
        protect(&SensorRear {
            body_accel_rear_mps2: -0.087,
            bogie_accel_rear_mps2: 0.9,
            lat_stroke_rear_m: -0.00314,
            body_roll_rate_radps: 0.01235,
        })?,
        protect(&DamperCommand { rig_mode: RigMode::Active, current_front_a: 0.845, current_rear_a: 1.312 })?,
        protect(&DamperFeedback {
            measured_current_front_a: 0.839,
            measured_current_rear_a: 1.305,
            ..Default::default()
        })?,
        // The active schedule's pair (a vehicle has one kind; the tour shows every message).
        protect(&dbc::ActuatorCommand { rig_mode: RigMode::Active, force_front_n: 1250.0, force_rear_n: -830.0 })?,
        protect(&dbc::ActuatorFeedback {
            measured_force_front_n: 1231.0,
            measured_force_rear_n: -818.0,
            ..Default::default()
        })?,
        protect(&RigStatus {
            rig_mode: RigMode::Active,
            controller_kind: ControllerKind::NonfragileHInf,
            overrun_count: 0,
            failsafe_entries: 1,
            ..Default::default()
        })?,
        protect(&RigTiming { cycle_latency_p50_s: 18e-6, cycle_latency_p99_s: 41e-6, cycle_latency_max_s: 95e-6 })?,
        protect(&EmulatorStatus {
            clock_mode: ClockMode::Lockstep,
            emulator_state: EmulatorState::Running,
            tick: 123_456,
            overrun_count: 0,
        })?,
    ])
}

fn clean_stream(n: usize) -> anyhow::Result<Vec<TimedFrame>> {
    let mut tx = E2eTx::for_message::<SensorFront>();
    (0..n)
        .map(|k| {
            let m = SensorFront { body_accel_front_mps2: 0.01 * k as f64, ..Default::default() };
            Ok(TimedFrame { t_ns: (k as u64 + 1) * 1_000_000, frame: tx.encode(&m)? })
        })
        .collect()
}

/// One faulty frame per threat, each arriving after three clean frames (counters 0, 1, 2).
fn threats() -> anyhow::Result<Vec<(&'static str, TimedFrame, E2eStatus)>> {
    let s = clean_stream(8)?;
    let next_t = s[2].t_ns + 1_000_000;
    let at = |f: TimedFrame| TimedFrame { t_ns: next_t, frame: f.frame };
    let mut corrupted = at(s[3]);
    corrupted.frame.data_mut()[3] ^= 0x10;
    let mut masquerade = at(s[3]);
    let rear = SensorRear::spec();
    let layout = rear.e2e.ok_or_else(|| anyhow::anyhow!("unprotected"))?;
    dbc::e2e::protect(rear, layout, &mut masquerade.frame, 3);
    let mut inserted = at(s[3]);
    inserted.frame.data_mut()[0] = dbc::e2e::crc8_j1850(&inserted.frame.data()[1..]);
    let delayed = TimedFrame { t_ns: s[2].t_ns + 50_000_000, frame: s[3].frame };
    Ok(vec![
        ("repetition", at(s[2]), E2eStatus::Repeated),
        ("deletion", at(s[5]), E2eStatus::Lost { missing: 2 }),
        ("insertion", inserted, E2eStatus::CrcMismatch),
        ("resequencing", at(s[0]), E2eStatus::OutOfOrder),
        ("corruption", corrupted, E2eStatus::CrcMismatch),
        ("delay", delayed, E2eStatus::Late { gap_ns: 50_000_000 }),
        ("masquerade", masquerade, E2eStatus::CrcMismatch),
    ])
}

#[cfg(test)]
mod tests {
    #[tokio::test]
    async fn tour_runs_and_detects_every_threat() {
        let out = super::run().await.unwrap();
        assert!(out.contains("total"), "{out}");
        assert_eq!(out.matches("(detected)").count(), 7, "{out}");
        assert!(out.contains("SensorFront(e2e_crc:"), "{out}");
        assert!(out.contains("rig_mode: Active"), "{out}");
    }
}
