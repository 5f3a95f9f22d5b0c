//! `rig busload`: the DBC schedule's worst-case bus load.

/// Print the worst-case bus load of the DBC schedule (stuffed-bit model).
///
/// Example: rig busload --bitrate 500000 --bitrate 1000000
#[derive(Debug, clap::Args)]
pub struct BusloadArgs {
    /// Bitrate in bit/s; repeat for several tables.
    #[arg(long = "bitrate", default_values_t = [500_000u32, 1_000_000])]
    pub bitrates: Vec<u32>,
}

/// `rig busload`.
pub fn busload(a: BusloadArgs) -> anyhow::Result<()> {
    let BusloadArgs { bitrates } = a;
    for (i, b) in bitrates.into_iter().enumerate() {
        anyhow::ensure!(b > 0, "bitrate must be positive");
        if i > 0 {
            println!();
        }
        use dbc::busload::{Schedule, schedule_load};
        println!("semi-active (MR dampers): {}", schedule_load(dbc::MESSAGES, Schedule::SemiActive, b));
        println!("\nactive actuators: {}", schedule_load(dbc::MESSAGES, Schedule::Active, b));
    }
    Ok(())
}
