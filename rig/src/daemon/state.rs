//! `RigState`: the per-cycle record the daemon publishes on `railrig/state` (iceoryx2) and the
//! logger writes to MCAP. `#[repr(C)]`, fixed size, no pointers (ARCHITECTURE.md contract).

use iceoryx2::prelude::ZeroCopySend;

/// The iceoryx2 service name of the state stream.
pub const STATE_SERVICE: &str = "railrig/state";

/// Layout version of [`RigState`]; bumped on any change (the logger records it).
pub const STATE_VERSION: u32 = 2;

/// Fault bits of [`RigState::faults`], same meaning and order as the RigStatus frame's flags.
pub mod fault {
    /// Sensor frames missing for longer than the sensor timeout.
    pub const SENSOR_TIMEOUT: u16 = 1 << 0;
    /// A sensor frame failed its E2E check.
    pub const E2E: u16 = 1 << 1;
    /// A sensor value was SNA, out of range, or changed faster than physically possible.
    pub const IMPLAUSIBLE: u16 = 1 << 2;
    /// The estimator diverged.
    pub const ESTIMATOR: u16 = 1 << 3;
    /// Cycles overran their deadline repeatedly.
    pub const OVERRUN: u16 = 1 << 4;
    /// The control law produced a non-finite or implausible demand.
    pub const GAIN: u16 = 1 << 5;
    /// The bus reported an error or lost frames.
    pub const BUS: u16 = 1 << 6;
    /// Shutting down.
    pub const SHUTDOWN: u16 = 1 << 7;
    /// Active actuator: the command stayed at its limit while the state did not come back.
    pub const DIVERGENCE: u16 = 1 << 8;
    /// The cycle's command could not be encoded, so none went out (the next one is fail-safe).
    pub const COMMAND: u16 = 1 << 9;
    /// Names, bit by bit.
    pub const NAMES: [&str; 10] = [
        "sensor_timeout",
        "e2e",
        "implausible",
        "estimator",
        "overrun",
        "gain",
        "bus",
        "shutdown",
        "divergence",
        "command",
    ];

    /// Comma-separated names of the set bits ("none" if none), for logs.
    pub fn describe(bits: u16, out: &mut String) {
        out.clear();
        for (k, n) in NAMES.iter().enumerate() {
            if bits & (1 << k) != 0 {
                if !out.is_empty() {
                    out.push(',');
                }
                out.push_str(n);
            }
        }
        if out.is_empty() {
            out.push_str("none");
        }
    }
}

/// One control cycle, SI units. Field order is the MCAP schema's order.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
pub struct RigState {
    /// Cycle number since the daemon started (gaps = cycles a subscriber missed).
    pub cycle: u64,
    /// Receive time of the last sensor frame of the cycle, CLOCK_MONOTONIC ns.
    pub t_sensor_ns: u64,
    /// Time the damper command was handed to the bus, CLOCK_MONOTONIC ns.
    pub t_command_ns: u64,
    /// Car-body lateral acceleration above the front bogie, m/s² (as decoded; held on a bad frame).
    pub body_accel_front_mps2: f64,
    /// Car-body lateral acceleration above the rear bogie, m/s².
    pub body_accel_rear_mps2: f64,
    /// Front bogie lateral acceleration, m/s².
    pub bogie_accel_front_mps2: f64,
    /// Rear bogie lateral acceleration, m/s².
    pub bogie_accel_rear_mps2: f64,
    /// Front lateral stroke, m.
    pub lat_stroke_front_m: f64,
    /// Rear lateral stroke, m.
    pub lat_stroke_rear_m: f64,
    /// Front roll stroke, m.
    pub roll_stroke_front_m: f64,
    /// Car-body roll rate, rad/s.
    pub body_roll_rate_radps: f64,
    /// Estimated yaw state [ẏ_Yc m/s, Δy_Y m].
    pub x_yaw: [f64; 2],
    /// Estimated lateral state [ẏc m/s, Δy_L m, θ̇c rad/s, θc rad].
    pub x_lateral: [f64; 4],
    /// Estimated damper stroke velocities, front and rear, m/s.
    pub stroke_velocity_mps: [f64; 2],
    /// Force the law asked of each damper, N (0 when the law commands a current).
    pub force_demand_n: [f64; 2],
    /// Coil currents commanded, front and rear, A (0 with active actuators).
    pub current_cmd_a: [f64; 2],
    /// Actuator forces commanded on the car body, front and rear, N (0 with MR dampers).
    pub force_cmd_n: [f64; 2],
    /// Last sensor frame in to command out, ns.
    pub latency_ns: u64,
    /// Time spent computing the cycle (estimate, law, realisation, encode), ns.
    pub compute_ns: u64,
    /// Cycles over their deadline since start.
    pub overruns: u64,
    /// Cycles skipped because the loop was behind.
    pub skipped_cycles: u64,
    /// Sensor frames refused by the E2E check since start.
    pub e2e_errors: u64,
    /// Frames lost by the bus receive path since start.
    pub bus_lost_frames: u64,
    /// Entries into fail-safe since start.
    pub failsafe_entries: u32,
    /// Supervision mode (RigMode: 0 startup, 1 passive, 2 active, 3 fail-safe).
    pub mode: u8,
    /// Control law (ControllerKind: 0 passive … 4 nonfragile H∞).
    pub controller_kind: u8,
    /// Fault bits of this cycle ([`fault`]).
    pub faults: u16,
    /// [`STATE_VERSION`].
    pub version: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_fixed_and_padding_free() {
        // 3 u64 + 8 f64 + 14 f64 (arrays: 2 + 4 + 2 + 2 + 2 + 2) + 6 u64 + u32 + u8 u8 u16 + u32 u32
        assert_eq!(std::mem::size_of::<RigState>(), 8 * (3 + 8 + 14 + 6) + 4 + 4 + 4 + 4);
        assert_eq!(std::mem::align_of::<RigState>(), 8);
        let mut s = String::new();
        fault::describe(fault::E2E | fault::SHUTDOWN, &mut s);
        assert_eq!(s, "e2e,shutdown");
    }
}
