//! The faulty FMU of the FMU-plant tests (`faulty.c`, built with the system C compiler) and its
//! maps; included by the tests of `rig` and of `plant-emulator`, which both play it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, dead_code)] // test code

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

const MD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="faulty" guid="{railrig-faulty-fmu}">
  <CoSimulation modelIdentifier="faulty" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="fault" valueReference="1" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="fault_time_s" valueReference="2" causality="parameter" variability="fixed"><Real start="0.05"/></ScalarVariable>
    <ScalarVariable name="cmd_front" valueReference="10" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="cmd_rear" valueReference="11" causality="input"><Real start="0"/></ScalarVariable>
    SENSORS
  </ModelVariables>
  <ModelStructure><Outputs>OUTPUTS</Outputs></ModelStructure>
</fmiModelDescription>
"#;

/// The FMU, built once per test binary in a folder of its own.
pub fn faulty_fmu() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let dir = std::env::temp_dir().join(format!("railrig-faulty-fmu-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let so = dir.join("faulty.so");
            let src = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("rig/tests/fmu/faulty.c");
            let out = Command::new("cc").args(["-shared", "-fPIC", "-O1", "-o"]).arg(&so).arg(&src).arg("-lm").output().unwrap();
            assert!(out.status.success(), "cc: {}", String::from_utf8_lossy(&out.stderr));
            let mut vars = String::new();
            let mut index = Vec::new();
            for k in 0..8 {
                vars.push_str(&format!(
                    "<ScalarVariable name=\"s{k}\" valueReference=\"{}\" causality=\"output\"><Real/></ScalarVariable>\n",
                    20 + k
                ));
                index.push(5 + k);
            }
            for k in 0..5 {
                vars.push_str(&format!(
                    "<ScalarVariable name=\"t{k}\" valueReference=\"{}\" causality=\"output\"><Real/></ScalarVariable>\n",
                    30 + k
                ));
                index.push(13 + k);
            }
            let outputs: String = index.iter().map(|i| format!("<Unknown index=\"{i}\"/>")).collect();
            let md = MD.replace("SENSORS", &vars).replace("OUTPUTS", &outputs);
            let fmu = dir.join("faulty.fmu");
            let mut z = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
            let o = zip::write::SimpleFileOptions::default();
            z.start_file("modelDescription.xml", o).unwrap();
            z.write_all(md.as_bytes()).unwrap();
            z.start_file("binaries/linux64/faulty.so", o).unwrap();
            z.write_all(&std::fs::read(&so).unwrap()).unwrap();
            z.finish().unwrap();
            fmu
        })
        .clone()
}

/// A map that plays the faulty FMU with fault `fault` at 50 ms (0: none).
pub fn map(fault: i32) -> PathBuf {
    let mut text =
        format!("communication_step_s = 0.001\n[parameters]\nfault = {fault}\nfault_time_s = 0.05\n[sensors]\n");
    for (k, name) in plant_emulator::sensors::CHANNELS.iter().enumerate() {
        text.push_str(&format!("{name} = \"s{k}\"\n"));
    }
    text.push_str("[commands]\ncurrent_front_a = \"cmd_front\"\ncurrent_rear_a = \"cmd_rear\"\n[truth]\n");
    for (k, name) in plant_emulator::fmu_map::TRUTH_KEYS.iter().enumerate() {
        text.push_str(&format!("{name} = \"t{k}\"\n"));
    }
    let path = faulty_fmu().with_file_name(format!("faulty-{fault}.map.toml"));
    std::fs::write(&path, text).unwrap();
    path
}
