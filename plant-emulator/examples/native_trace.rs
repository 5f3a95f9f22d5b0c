//! The native vehicle stepped with constant commands, printed as CSV with the columns of the
//! exported vehicle FMU's outputs: the reference an FMU importer's run of that FMU must equal.
//!
//! `native_trace ACTUATOR COMMAND_FRONT COMMAND_REAR SPEED_M_PER_S TRACK SEED NOISE_SEED DURATION_S TICKS`

use plant_emulator::boundary::{NativePlant, PlantModel};
use plant_emulator::fmu_export::{outputs, sample_outputs};
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

fn main() -> Result<(), String> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() != 9 {
        return Err(
            "usage: native_trace ACTUATOR FRONT REAR SPEED_M_PER_S TRACK SEED NOISE_SEED DURATION_S TICKS".into()
        );
    }
    let num = |s: &str| s.parse::<f64>().map_err(|e| format!("{s}: {e}"));
    let int = |s: &str| s.parse::<u64>().map_err(|e| format!("{s}: {e}"));
    let actuator = ActuatorKind::parse(&a[0]).ok_or("unknown actuator")?;
    let commands = [num(&a[1])?, num(&a[2])?];
    let mut vehicle = Vehicle::default_vehicle();
    vehicle.operation.speed_m_per_s = num(&a[3])?;
    vehicle.actuator.kind = actuator;
    let lateral = LateralDampers::of_vehicle(&vehicle);
    let mut cfg = PlantConfig::new(vehicle, TrackKind::parse(&a[4])?, int(&a[5])?, num(&a[7])?, lateral);
    cfg.sensor_seed = Some(int(&a[6])?);
    let mut plant = NativePlant::new(cfg);
    let mut out = [0.0; 60];
    let names: Vec<&str> = outputs().map(|v| v.name).collect();
    println!("time,{}", names.join(","));
    let row = |t: f64, out: &[f64; 60]| {
        let values: Vec<String> = outputs().map(|v| format!("{:?}", out[v.vr as usize])).collect();
        println!("{t:?},{}", values.join(","));
    };
    sample_outputs(&mut plant, &mut out);
    row(0.0, &out);
    for k in 1..=int(&a[8])? {
        plant.apply_commands(commands);
        plant.step().map_err(|e| e.to_string())?;
        sample_outputs(&mut plant, &mut out);
        row(k as f64 * 1e-3, &out);
    }
    Ok(())
}
